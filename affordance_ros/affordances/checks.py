"""
Which primitives the hierarchy can evaluate.

Perceived primitives may be degenerate (zero area, negative or NaN radius,
NaN poses); :func:`degenerate` says why, and such primitives are skipped
(the message reader :func:`affordance_ros.ros_msgs.primitives.primitives_from_msg`
logs them).
"""

from __future__ import annotations

import numpy as np

from ..core.primitives import Cylinder, Plane, Sphere


def degenerate(p) -> str | None:
    """Why a primitive cannot be evaluated, or None if it can."""
    if isinstance(p, Plane):
        poly = np.asarray(p.polygon, dtype=np.float64)
        n = np.asarray(p.normal, dtype=np.float64)
        if poly.ndim != 2 or poly.shape[1:] != (3,) or len(poly) < 3:
            return "plane polygon needs at least 3 vertices"
        if not (np.all(np.isfinite(poly)) and np.all(np.isfinite(n)) and np.isfinite(p.offset)):
            return "plane has non-finite values"
        if abs(np.linalg.norm(n) - 1.0) > 1e-3:
            return f"plane normal has length {np.linalg.norm(n):.4g}, not 1"
        if not p.area > 1e-6:
            return f"plane area {p.area:.3g} m^2 is (near) zero"
        return None
    if isinstance(p, Cylinder):
        vals = np.concatenate([np.ravel(p.center), np.ravel(p.axis), [p.radius, p.height]]).astype(
            np.float64
        )
        if not np.all(np.isfinite(vals)):
            return "cylinder has non-finite values"
        if abs(np.linalg.norm(p.axis) - 1.0) > 1e-3:
            return "cylinder axis is not a unit vector"
        if not (p.radius > 0 and p.height > 0):
            return f"cylinder radius {p.radius:.3g} / height {p.height:.3g} must be positive"
        return None
    if isinstance(p, Sphere):
        vals = np.concatenate([np.ravel(p.center), [p.radius]]).astype(np.float64)
        if not np.all(np.isfinite(vals)):
            return "sphere has non-finite values"
        if not p.radius > 0:
            return f"sphere radius {p.radius:.3g} must be positive"
        return None
    return f"unknown primitive type {type(p).__name__}"
