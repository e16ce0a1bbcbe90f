"""
Observations spread in the primitive's frame (core/shape_kernel.py).

Along a bar up to its ends, around its axis, across a plane inside its polygon, never onto another
primitive.
"""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from affordance_ros.core import quaternion as quat
from affordance_ros.core.generalization import orientation_kernel, position_kernel
from affordance_ros.core.primitives import Cylinder, Plane, Sphere
from affordance_ros.core.shape_kernel import primitive_frame_kernel

SP, SR = 0.03, 0.3
BAR = Cylinder(
    7, np.array([1.0, 0.0, 1.0]), np.array([0.0, 1.0, 0.0]), 0.015, 0.4
)  # along y, 0.4 m long
Q = quat.from_axis_angle(np.array([0.0, 0.0, 1.0]), 0.3)  # some hand orientation


def eq8(p0, q0, p, q):
    return position_kernel(np.asarray(p0)[None], np.asarray(p)[:, None], SP) * orientation_kernel(
        np.asarray(q0)[None], np.asarray(q)[:, None], SR
    )


def k(prim, p0, q0, p, q, ids=None, **kw):
    p = np.atleast_2d(p)
    q = np.broadcast_to(q, (len(p), 4))
    ids = np.full(len(p), prim.id) if ids is None else ids
    return primitive_frame_kernel(prim, p0, q0, p, q, ids, SP, SR, **kw)


def test_along_a_bar_up_to_its_ends():
    p0 = np.array([0.95, 0.0, 1.0])  # 5 cm in front of the bar's middle
    ys = np.array([-0.25, -0.19, -0.1, 0.0, 0.1, 0.19, 0.25])
    p = np.column_stack([np.full(7, 0.95), ys, np.full(7, 1.0)])
    w = k(BAR, p0, Q, p, Q)
    np.testing.assert_allclose(w[1:-1], 1.0, atol=1e-12)  # the same grasp anywhere along the bar
    assert w[0] == 0.0 and w[-1] == 0.0  # beyond its ends: nothing
    iso = eq8(p0, Q, p, np.broadcast_to(Q, (7, 4)))
    assert iso[2] < 1e-2  # Eq. 8 would have all but forgotten 10 cm away


def test_across_a_bar_as_eq8():
    p0 = np.array([0.95, 0.0, 1.0])
    p = np.array([[0.95 - d, 0.1, 1.0] for d in (0.0, 0.01, 0.03, 0.06)])  # further from the bar
    w = k(BAR, p0, Q, p, Q, around_axis=False)
    np.testing.assert_allclose(
        w, np.exp(-0.5 * (np.array([0.0, 0.01, 0.03, 0.06]) / SP) ** 2), rtol=1e-12
    )


def test_around_the_axis_with_the_hand_turned_along():
    p0 = np.array([0.95, 0.0, 1.0])  # in front of the bar (-x side)
    turn = quat.from_axis_angle(np.array([0.0, 1.0, 0.0]), np.pi / 2)
    p1 = np.array([1.0, 0.1, 1.0 + 0.05])  # the bar rotated a quarter turn: above it ...
    # rotating about +y by +90 deg takes -x to +z: the same relation to the bar
    q1 = quat.multiply(turn, Q)  # ... with the hand turned the same way
    assert np.isclose(k(BAR, p0, Q, p1, q1)[0], 1.0)
    assert k(BAR, p0, Q, p1, Q)[0] < 0.01  # the hand not turned: not the same grasp
    assert k(BAR, p0, Q, p1, q1, around_axis=False)[0] < 0.01


def test_never_onto_another_primitive():
    p0 = np.array([0.95, 0.0, 1.0])
    p = np.array([[0.95, 0.0, 1.0], [0.95, 0.01, 1.0]])
    w = k(BAR, p0, Q, p, Q, ids=np.array([7, 8]))
    assert np.isclose(w[0], 1.0) and w[1] == 0.0


TABLE = Plane(
    3,
    np.array([0.0, 0.0, 1.0]),
    -0.8,
    np.array([[0.0, 0.0, 0.8], [1.0, 0.0, 0.8], [1.0, 0.5, 0.8], [0.0, 0.5, 0.8]]),
)


def test_across_a_plane_inside_its_polygon():
    p0 = np.array([0.2, 0.1, 0.85])
    p = np.array(
        [[0.9, 0.4, 0.85], [0.5, 0.25, 0.85 + 0.03], [1.2, 0.25, 0.85], [0.5, 0.25, 0.85]]
    )
    w = k(TABLE, p0, Q, p, Q)
    assert np.isclose(w[0], 1.0) and np.isclose(
        w[3], 1.0
    )  # anywhere on the table, same height and hand
    assert np.isclose(w[1], np.exp(-0.5))  # one sigma higher: Eq. 8 across the surface
    assert w[2] == 0.0  # beyond its edge
    assert k(TABLE, p0, Q, p[2:3], Q, margin=0.25)[0] > 0.99  # unless the margin reaches it


def test_around_a_sphere():
    knob = Sphere(5, np.array([0.0, 0.0, 1.0]), 0.03)
    p0 = np.array([-0.1, 0.0, 1.0])
    turn = quat.from_axis_angle(np.array([0.0, 0.0, 1.0]), np.pi / 2)
    p1 = knob.center + quat.rotate(turn, p0 - knob.center)
    assert np.isclose(k(knob, p0, Q, p1, quat.multiply(turn, Q))[0], 1.0)
    assert k(knob, p0, Q, p1, Q)[0] < 0.01


@settings(max_examples=40)
@given(
    st.floats(-np.pi, np.pi),
    st.floats(-2, 2),
    st.floats(-2, 2),
    st.floats(0, 2),
    st.integers(0, 2**31 - 1),
)
def test_invariant_under_a_rigid_motion_and_one_at_the_reference(angle, tx, ty, tz, seed):
    rng = np.random.default_rng(seed)
    axis = rng.normal(size=3)
    r = quat.from_axis_angle(axis / np.linalg.norm(axis), angle)
    t = np.array([tx, ty, tz])

    def move(pt):
        return quat.rotate(r, pt) + t

    p0 = np.array([0.95, 0.05, 1.0])
    p = np.column_stack(
        [rng.uniform(0.9, 1.1, 20), rng.uniform(-0.3, 0.3, 20), rng.uniform(0.9, 1.1, 20)]
    )
    q = quat.normalize(rng.normal(size=(20, 4)))
    w = k(BAR, p0, Q, p, q)
    bar2 = Cylinder(7, move(BAR.center), quat.rotate(r, BAR.axis), BAR.radius, BAR.height)
    w2 = k(bar2, move(p0), quat.multiply(r, Q), move(p), quat.multiply(r, q))
    np.testing.assert_allclose(w, w2, atol=1e-9)
    assert np.isclose(
        k(bar2, move(p0), quat.multiply(r, Q), move(p0)[None], quat.multiply(r, Q))[0], 1.0
    )
