"""
Robot models: the ARMAR-III URDF, loading in PyBullet and Pinocchio, forward kinematics.

The ARMAR-III URDF is generated and up to date, both robots load in PyBullet and Pinocchio, and
forward kinematics agree between the two engines within 1 mm.
"""

import math

import numpy as np
import pinocchio as pin
import pytest

from affordance_ros.robot import armar3_urdf
from affordance_ros.robot.kinematics import pose_error
from affordance_ros.robot.spec import load_robot_spec
from affordance_ros.sim.world import SimWorld

N_CONFIGS = 25


@pytest.fixture(scope="module", params=["armar3", "armar4"])
def world(request):
    w = SimWorld(request.param, scene=None)
    yield w
    w.close()


def test_committed_armar3_urdf_matches_generator():
    assert (
        armar3_urdf.DEFAULT_URDF_PATH.read_text(encoding="utf-8") == armar3_urdf.build_urdf()
    ), "run: python -m affordance_ros.robot.armar3_urdf"


def test_armar3_structure_follows_armar3_md():
    spec = load_robot_spec("armar3")
    model = pin.buildModelFromUrdf(str(spec.urdf_path))
    names = list(model.names)[1:]
    assert spec.base_joints == ["base_x_joint", "base_y_joint", "base_yaw_joint"]
    assert model.joints[model.getJointId("base_x_joint")].shortname() == "JointModelPX"
    assert model.joints[model.getJointId("base_y_joint")].shortname() == "JointModelPY"
    assert model.joints[model.getJointId("base_yaw_joint")].shortname() == "JointModelRZ"
    for j in ("hip_pitch_joint", "hip_roll_joint", "hip_yaw_joint"):
        k = model.getJointId(j)
        assert model.lowerPositionLimit[model.joints[k].idx_q] == pytest.approx(-math.radians(45))
        assert model.upperPositionLimit[model.joints[k].idx_q] == pytest.approx(math.radians(45))
    expected = armar3_urdf.Armar3Geometry().arm_limits
    for side in ("r", "l"):  # same limits on both sides (the left arm mirrors the right)
        arm = armar3_urdf.arm_joint_names(side)
        assert len(arm) == 7 and all(a in names for a in arm)
        for joint, key in zip(arm, armar3_urdf.ARM_JOINTS):
            k = model.joints[model.getJointId(joint)].idx_q
            lo, hi = expected[key]
            assert model.lowerPositionLimit[k] == pytest.approx(math.radians(lo))
            assert model.upperPositionLimit[k] == pytest.approx(math.radians(hi))
        assert len(spec.hands["right" if side == "r" else "left"].joints) == 10
    # heights from ARMAR3.md: hip 0.89 m, arms centre 0.485 m above it, shoulders +-0.232 m
    kin = spec.kinematics()
    assert kin.fk("torso_link")[2, 3] == pytest.approx(0.89)
    r = kin.fk("arm_r_shoulder1_link")[:3, 3]
    left = kin.fk("arm_l_shoulder1_link")[:3, 3]
    assert r == pytest.approx([-0.035, -0.232, 1.375])
    assert left == pytest.approx([-0.035, 0.232, 1.375])


def test_armar3_left_arm_mirrors_right_arm():
    """Same joint angles on both arms -> TCP positions mirrored in the x-z plane."""
    spec = load_robot_spec("armar3")
    kin = spec.kinematics()
    rng = np.random.default_rng(3)
    M = np.diag([1.0, -1.0, 1.0])
    for _ in range(10):
        qr = kin.random_configuration(rng, armar3_urdf.arm_joint_names("r"))
        q = dict(qr)
        q.update({j.replace("arm_r_", "arm_l_"): v for j, v in qr.items()})
        pr = kin.fk("hand_r_tcp", q)
        pl = kin.fk("hand_l_tcp", q)
        assert np.allclose(M @ pr[:3, 3], pl[:3, 3], atol=1e-9)
        # rotations mirror as M R M up to the handedness flip of one axis: compare the approach (z)
        # axes
        assert np.allclose(M @ pr[:3, 2], pl[:3, 2], atol=1e-9)


def test_models_load_in_both_engines(world):
    kin = world.kinematics()
    expected = {"armar3": 44, "armar4": 52}[world.spec.name]
    assert len(world.joint_names) == expected
    assert kin.model.nq == expected
    assert set(kin.joint_names) == set(world.joint_names)
    for name, (lo, hi) in world.joint_limits().items():
        klo, khi = kin.joint_limits([name])[name]
        assert lo == pytest.approx(klo) and hi == pytest.approx(khi), name
    for f in (
        [world.spec.camera_frame]
        + [a.tcp for a in world.spec.arms.values()]
        + [leg.sole for leg in world.spec.legs.values()]
    ):
        assert kin.has_frame(f), f


def test_forward_kinematics_agree_within_1mm(world):
    """
    Random in-limit configurations (and random base poses).

    Every link and extra frame within 1 mm / 1 mrad.
    """
    p = world.p
    rng = np.random.default_rng(7)
    frames = [n for n in world.link_index if n != "world"] + list(world.spec.frames)
    worst_pos = worst_rot = 0.0
    for _ in range(N_CONFIGS):
        x, y, yaw = rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(-math.pi, math.pi)
        world.reset_base(x, y, yaw)
        kin = world.kinematics()
        q = kin.random_configuration(rng, world.controlled)
        for name, v in q.items():
            p.resetJointState(
                world.body, world.joints[name].index, v, physicsClientId=world.client
            )
        q.update(world.joint_states().as_dict())
        poses = kin.fk_many(frames, q)
        for f in frames:
            dp, dr = pose_error(world.frame_pose(f), poses[f])
            worst_pos, worst_rot = max(worst_pos, dp), max(worst_rot, dr)
    assert worst_pos < 1e-3, worst_pos
    assert worst_rot < 1e-3, worst_rot
