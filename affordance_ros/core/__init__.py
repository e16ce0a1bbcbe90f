"""The belief-function core: plain numpy, no ROS. See the module docstrings for the math."""

from .belief import (
    BeliefGrid,
    Masses,
    PoseGrid,
    as_masses,
    bel,
    conflict,
    decision,
    expected,
    pl,
    selection_measure,
    vacuous,
    validate_masses,
)
from .errors import BeliefError
from .fusion import combine, combine_many, dempster, dempster_many, discount, yager
from .generalization import SelectiveObservation, fuse_selective
from .logic import and_, not_, or_

__all__ = [
    "BeliefError",
    "BeliefGrid",
    "Masses",
    "PoseGrid",
    "SelectiveObservation",
    "and_",
    "as_masses",
    "bel",
    "combine",
    "combine_many",
    "conflict",
    "decision",
    "dempster",
    "dempster_many",
    "discount",
    "expected",
    "fuse_selective",
    "not_",
    "or_",
    "pl",
    "selection_measure",
    "vacuous",
    "validate_masses",
    "yager",
]
