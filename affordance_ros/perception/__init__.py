"""
Perception core (no ROS): point clouds -> geometric primitives (steps S2 and S3 of the paper).

The node calls :class:`PrimitiveExtractor` with parameters from :func:`load_params`;
see docs/perception.md.
"""

from .cloud import PointCloudError, prepare_points, voxelize
from .extraction import STAGES, ExtractionResult, PrimitiveExtractor, extract_primitives
from .fitting import CylinderFit, SphereFit, fit_cylinder, fit_plane, fit_sphere
from .params import (
    ExtractorParams,
    ParameterError,
    ParamSpec,
    load_params,
    param_specs,
    read_param_file,
)
from .tracking import PrimitiveTracker

__all__ = [
    "STAGES",
    "CylinderFit",
    "ExtractionResult",
    "ExtractorParams",
    "ParameterError",
    "PointCloudError",
    "ParamSpec",
    "PrimitiveExtractor",
    "PrimitiveTracker",
    "SphereFit",
    "extract_primitives",
    "fit_cylinder",
    "fit_plane",
    "fit_sphere",
    "load_params",
    "param_specs",
    "prepare_points",
    "read_param_file",
    "voxelize",
]
