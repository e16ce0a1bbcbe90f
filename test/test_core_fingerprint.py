"""
core.primitives.fingerprint.

Equal for equal primitives, different after any change of any field.
"""

import copy
from dataclasses import fields

import numpy as np
from hypothesis import given, strategies as st

from affordance_ros.core.primitives import Cylinder, Plane, Sphere, fingerprint

PRIMS = [
    Plane(0, np.array([0.0, 0.0, 1.0]), -0.8, np.array([[0, 0, 0.8], [1, 0, 0.8], [1, 1, 0.8]])),
    Cylinder(1, np.array([0.5, 0.2, 1.0]), np.array([0.0, 1.0, 0.0]), 0.015, 0.3, 120, 0.001),
    Sphere(2, np.array([0.1, 0.2, 0.9]), 0.04, 50, 0.002),
]


def test_copies_agree_and_order_matters():
    assert fingerprint(copy.deepcopy(PRIMS)) == fingerprint(PRIMS)
    assert fingerprint(PRIMS[::-1]) != fingerprint(PRIMS)
    assert fingerprint(PRIMS[:2]) != fingerprint(PRIMS)


@given(st.integers(0, 2), st.data())
def test_any_field_changed_by_one_ulp_or_one_changes_the_fingerprint(k, data):
    prims = copy.deepcopy(PRIMS)
    names = [f.name for f in fields(prims[k]) if f.name != "kind"]
    name = data.draw(st.sampled_from(names))
    value = getattr(prims[k], name)
    if isinstance(value, np.ndarray):
        flat = value.reshape(-1)
        i = data.draw(st.integers(0, flat.size - 1))
        flat[i] = np.nextafter(flat[i], np.inf)
    elif isinstance(value, int):
        setattr(prims[k], name, value + 1)
    else:
        setattr(prims[k], name, float(np.nextafter(value, np.inf)))
    assert fingerprint(prims) != fingerprint(PRIMS)
