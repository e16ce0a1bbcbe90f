"""
Subjective-logic operators on binary frames (Eq. 11, after Josang [25]).

For opinions (b1, d1, u1) and (b2, d2, u2) on two different affordances or
properties, the composed opinion lives on a new binary frame:

    AND:  b = b1 b2,            d = d1 + d2 - d1 d2
    OR:   b = b1 + b2 - b1 b2,  d = d1 d2
    NOT:  b = d1,               d = b1

and in every case u = 1 - b - d (non-negative for valid inputs; :func:`and_into`
and :func:`or_into` write the same into given arrays). All
operators broadcast, so a pose-grid belief (N,) combines with a scalar or
with a per-primitive belief looked up per pose (Eq. 12, see
:func:`per_primitive`).
"""

from __future__ import annotations

from functools import reduce

import numpy as np

from .belief import BeliefGrid, Masses, as_masses, vacuous
from .errors import BeliefError


def _remainder(b, d) -> Masses:
    u = 1.0 - b - d
    # Rounding can leave u at -1e-17; masses must stay in [0, 1].
    return Masses(b, d, np.maximum(u, 0.0))


def and_(m1, m2) -> Masses:
    """Subjective-logic conjunction."""
    b1, d1, _ = as_masses(m1)
    b2, d2, _ = as_masses(m2)
    return _remainder(b1 * b2, d1 + d2 - d1 * d2)


def or_(m1, m2) -> Masses:
    """Subjective-logic disjunction."""
    b1, d1, _ = as_masses(m1)
    b2, d2, _ = as_masses(m2)
    return _remainder(b1 + b2 - b1 * b2, d1 * d2)


# In-place forms: the same operations as and_ / or_, written into given arrays (b, d, u), for
# callers that fill one block of a larger result at a time (affordances/target.py).


def remainder_into(b, d, u):
    """Write u = max(1 - b - d, 0) into u, as :func:`and_` and :func:`or_` compute it."""
    np.subtract(1.0, b, out=u)
    np.subtract(u, d, out=u)
    np.maximum(u, 0.0, out=u)


def and_into(b1, d1, b2, d2, b, d, u):
    """:func:`and_` written into (b, d, u): the same operations (d = (d1 + d2) - d1 d2)."""
    np.multiply(b1, b2, out=b)
    np.add(d1, d2, out=u)
    np.multiply(d1, d2, out=d)
    np.subtract(u, d, out=d)
    remainder_into(b, d, u)


def or_into(b1, d1, b2, d2, b, d, u):
    """:func:`or_` written into (b, d, u): b = (b1 + b2) - b1 b2, d = d1 d2."""
    np.add(b1, b2, out=u)
    np.multiply(b1, b2, out=b)
    np.subtract(u, b, out=b)
    np.multiply(d1, d2, out=d)
    remainder_into(b, d, u)


INTO = {and_: and_into, or_: or_into}
"""
The in-place kernel of each binary operator.

For callers that write results into given arrays.
"""


def not_(m) -> Masses:
    """Subjective-logic negation: belief and disbelief swap, uncertainty stays."""
    b, d, u = as_masses(m)
    return Masses(d, b, u)


def and_all(*ms) -> Masses:
    if not ms:
        raise BeliefError("and_all: need at least one operand")
    return reduce(and_, (as_masses(m) for m in ms))


def or_all(*ms) -> Masses:
    if not ms:
        raise BeliefError("or_all: need at least one operand")
    return reduce(or_, (as_masses(m) for m in ms))


def certain(value: bool, shape=()) -> Masses:
    """Certain truth (1, 0, 0) or certain falsehood (0, 1, 0)."""
    one, zero = np.ones(shape), np.zeros(shape)
    return Masses(one, zero, zero.copy()) if value else Masses(zero, one, zero.copy())


def per_primitive(values: Masses, primitive_ids, id_order) -> Masses:
    """
    Expand per-primitive opinions to per-pose opinions.

    ``values`` holds one opinion per primitive in the order of ``id_order``
    (an array of primitive ids); ``primitive_ids`` are the pose grid's ids.
    Poses whose primitive is not listed get the vacuous opinion.
    """
    ids = np.asarray(id_order)
    pose_ids = np.asarray(primitive_ids)
    if ids.size == 0:
        return vacuous(pose_ids.shape)
    order = np.argsort(ids, kind="stable")
    sorted_ids = ids[order]
    pos = np.clip(np.searchsorted(sorted_ids, pose_ids), 0, len(ids) - 1)
    found = sorted_ids[pos] == pose_ids
    src = order[pos]
    b = np.where(found, np.asarray(values.belief)[src], 0.0)
    d = np.where(found, np.asarray(values.disbelief)[src], 0.0)
    return Masses(b, d, 1.0 - b - d)


def grid_op(op, a: BeliefGrid, *others) -> BeliefGrid:
    """Apply a logic operator to a grid and grids / opinions over the same poses."""
    m = op(a.masses, *[o.masses if isinstance(o, BeliefGrid) else o for o in others])
    b, d, u = (np.broadcast_to(x, (len(a),)).copy() for x in m)
    return BeliefGrid(a.poses, b, d, u, validate=False)
