"""
Generate the project's ARMAR-III URDF from public kinematic numbers.

No URDF of ARMAR-III is published; this module writes one from the numbers
in ``shared/ARMAR3.md`` (the public Simox model's dimensions, masses and
joint limits) with simple collision shapes (boxes, cylinders). The result is
committed as ``affordance_ros/robot/models/armar3.urdf``; regenerate it with::

    python -m affordance_ros.robot.armar3_urdf            # writes the committed file
    python -m affordance_ros.robot.armar3_urdf --check    # exit 1 if it is out of date

Conventions (see docs/simulation.md):

* z up, x forward, y to the robot's left; all link frames at zero joint
  angles are aligned with the world (identity rotation) except the camera
  optical frame and the two TCP frames.
* Root link ``world`` (massless, fixed in PyBullet with ``useFixedBase``);
  the holonomic platform is three joints ``base_x_joint`` (prismatic x),
  ``base_y_joint`` (prismatic y), ``base_yaw_joint`` (revolute z) ending in
  ``base_link``, whose origin is on the floor under the platform centre.
* Arms hang down at zero; right arm on -y. The left arm is the mirror image
  of the right one in the x-z plane: joints turning about y keep their axis,
  joints turning about x or z have their axis negated, so the same limits
  give mirrored motions.
* Hands: palm faces the body at zero (right palm normal +y), fingers point
  down; every finger joint closes with positive angles (upper limit = closed).
  ``hand_<s>_tcp`` is the power-grasp TCP: its origin is where a grasped
  bar's axis lies, z = approach direction (palm normal), y = bar axis
  direction (parallel to the finger joint axes).

Interpretations of ARMAR3.md that are not unique are recorded as fields of
:class:`Armar3Geometry` with a comment.
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path
from xml.sax.saxutils import quoteattr

DEFAULT_URDF_PATH = Path(__file__).resolve().parent / "models" / "armar3.urdf"

SIDES = ("r", "l")  # right (-y), left (+y)

ARM_JOINTS = ("shoulder1", "shoulder2", "upperarm", "elbow", "underarm", "wrist1", "wrist2")
FINGERS = ("index", "middle", "ring", "pinky")
HAND_JOINTS = ("thumb1", "thumb2") + tuple(f"{f}{k}" for f in FINGERS for k in (1, 2))


def arm_joint_names(side: str) -> list[str]:
    return [f"arm_{side}_{j}_joint" for j in ARM_JOINTS]


@dataclass
class Armar3Geometry:
    """Every number the URDF is built from. Lengths in metres, masses in kg, angles in degrees."""

    # --- platform (holonomic base) ---
    platform_mass: float = 100.0
    platform_size: tuple = (0.68, 0.68)  # footprint x, y
    platform_height: float = 0.732  # top of the platform box; the hip housing goes on to 0.9 m
    platform_clearance: float = (
        0.02  # collision box bottom above the floor (wheels are not modelled)
    )
    base_joint_mass: float = 1.0  # the two massless-in-reality planar joint links
    base_xy_limit: float = 50.0  # prismatic base joints, +- metres
    base_effort: float = 5000.0  # N (x, y) and N m (yaw)
    base_velocity: float = 1.0  # m/s, rad/s

    # --- hip / torso ---
    # ARMAR3.md: hip joints 0.89 m above the floor, "0.158 m offset from the platform centre".
    # Read here as: 0.158 m above the platform box top (0.732 + 0.158 = 0.89).
    hip_height: float = 0.89
    hip_limit: float = 45.0
    hip_pitch_mass: float = 10.0
    hip_roll_mass: float = 10.0
    torso_mass: float = 15.4
    hip_housing_size: tuple = (0.30, 0.34, 0.20)  # box around the hip joints (on hip_pitch_link)
    torso_size: tuple = (0.26, 0.36, 0.42)  # collision box of the upper body above the hip
    hip_effort: float = 600.0
    hip_velocity: float = 1.0

    # "Center of arms" 0.485 m above the hip, 0.035 m towards the back; shoulders +-0.232 m.
    arms_center: tuple = (-0.035, 0.0, 0.485)
    shoulder_offset_y: float = 0.232
    head_mount_height: float = 0.118  # above the arms centre

    # --- head (4 of 7 DOF: neck pitch/roll/yaw + head tilt; eyes replaced by a depth camera) ---
    neck_link_mass: float = 0.5
    head_mass: float = 3.0
    head_size: tuple = (0.18, 0.20, 0.20)
    neck_limits: dict = field(
        default_factory=lambda: {
            "neck_pitch": (-45.0, 45.0),
            "neck_roll": (-30.0, 30.0),
            "neck_yaw": (-90.0, 90.0),
            "head_tilt": (-45.0, 45.0),
        }
    )
    neck_effort: float = 50.0
    neck_velocity: float = 1.0
    camera_xyz: tuple = (
        0.095,
        0.0,
        0.10,
    )  # camera_link origin in head_link (front face, eye height)

    # --- arms (right arm limits; the left arm mirrors them) ---
    arm_limits: dict = field(
        default_factory=lambda: {
            "shoulder1": (-106.94, 80.0),
            "shoulder2": (-13.85, 94.62),
            "upperarm": (-108.11, 73.94),
            "elbow": (-114.58, 55.0),
            "underarm": (-69.65, 108.25),
            "wrist1": (-29.18, 29.88),
            "wrist2": (-30.9, 50.87),
        }
    )
    arm_masses: dict = field(
        default_factory=lambda: {
            "shoulder1": 3.65,
            "shoulder2": 2.5,
            "upperarm": 1.56,
            "elbow": 1.16,
            "underarm": 2.27,
            "wrist1": 1.30,
            "wrist2": 0.2,
        }
    )
    upper_arm_length: float = 0.310
    elbow_offset_x: float = 0.020  # "0.020 m offset at the elbow": elbow axis this far forward
    forearm_length: float = 0.240
    forearm_offset_x: float = -0.0075  # "7.5 mm elbow offset": wrist back onto the shoulder line
    upper_arm_radius: float = 0.045
    forearm_radius: float = 0.038
    arm_effort: float = 80.0  # N m (shoulder, elbow); wrists use wrist_effort
    wrist_effort: float = 20.0
    arm_velocity: float = 1.0  # rad/s, ARMAR3.md

    # --- hands (10 of the 11 DOF: thumb and four fingers with two joints each) ---
    palm_mass: float = 0.35
    palm_size: tuple = (0.085, 0.030, 0.100)  # x (width across fingers), y (thickness), z (length)
    palm_start: float = 0.020  # palm box starts this far below the wrist joint
    finger_x: tuple = (0.030, 0.010, -0.010, -0.030)  # finger bases across the palm (index..pinky)
    finger_width: float = 0.018
    finger_thickness: float = 0.016
    phalanx_lengths: tuple = (0.045, 0.040)  # proximal, distal
    finger_mass: float = 0.04  # per phalanx
    finger_limits: tuple = (0.0, 100.0)  # proximal and distal finger joints, closed = upper
    thumb_base: tuple = (
        0.030,
        0.010,
        -0.080,
    )  # thumb base in the hand frame (thumb side = +x, palm side = +y right)
    thumb_lengths: tuple = (
        0.030,
        0.030,
    )  # short enough to clear a door panel 0.05 m behind a bar when open
    thumb_limits: tuple = (0.0, 110.0)
    finger_effort: float = 1.5  # N m: strong enough to wrap a bar, weak enough to stop on it
    finger_velocity: float = 2.0
    # Power-grasp TCP in the hand (wrist2) frame: where a grasped bar's axis lies, level with the
    # finger bases and 0.036 m in front of the palm centre plane (palm side). Tuned so that closing
    # on a 10..18 mm bar stops the proximal phalanges at about half their range.
    tcp_xyz: tuple = (0.0, 0.036, -0.120)


def _fmt(values) -> str:
    return " ".join(f"{v:.9g}" for v in values)


def _box_inertia(m, sx, sy, sz):
    return (
        m * (sy * sy + sz * sz) / 12.0,
        m * (sx * sx + sz * sz) / 12.0,
        m * (sx * sx + sy * sy) / 12.0,
    )


def _cyl_inertia(m, r, h):
    """Cylinder along z."""
    ixx = m * (3 * r * r + h * h) / 12.0
    return (ixx, ixx, 0.5 * m * r * r)


class _Urdf:
    """Tiny URDF text builder (links and joints in insertion order)."""

    def __init__(self, name: str):
        self.lines = [
            '<?xml version="1.0"?>',
            (
                "<!-- Generated by affordance_ros/robot/armar3_urdf.py from shared/ARMAR3.md; do"
                " not edit by hand. -->"
            ),
            f"<robot name={quoteattr(name)}>",
            '  <material name="body"><color rgba="0.85 0.85 0.88 1"/></material>',
            '  <material name="dark"><color rgba="0.25 0.25 0.3 1"/></material>',
            '  <material name="hand"><color rgba="0.35 0.35 0.4 1"/></material>',
        ]

    def link(self, name, mass=0.0, com=(0, 0, 0), inertia=(0, 0, 0), shapes=(), material="body"):
        """
        Add a link.

        ``shapes``: list of (kind, dims, xyz, rpy) with kind box (dims = size) or cylinder
        (dims = (r, length)).
        """
        out = [f"  <link name={quoteattr(name)}>"]
        if mass > 0:
            ixx, iyy, izz = (max(v, 1e-7) for v in inertia)
            out += [
                "    <inertial>",
                f'      <origin xyz="{_fmt(com)}" rpy="0 0 0"/>',
                f'      <mass value="{mass:.9g}"/>',
                (
                    f'      <inertia ixx="{ixx:.9g}" ixy="0" ixz="0" iyy="{iyy:.9g}" iyz="0"'
                    f' izz="{izz:.9g}"/>'
                ),
                "    </inertial>",
            ]
        for kind, dims, xyz, rpy in shapes:
            geom = (
                f'<box size="{_fmt(dims)}"/>'
                if kind == "box"
                else f'<cylinder radius="{dims[0]:.9g}" length="{dims[1]:.9g}"/>'
            )
            origin = f'<origin xyz="{_fmt(xyz)}" rpy="{_fmt(rpy)}"/>'
            out += [
                (
                    f"    <visual>{origin}<geometry>{geom}</geometry><material"
                    f" name={quoteattr(material)}/></visual>"
                ),
                f"    <collision>{origin}<geometry>{geom}</geometry></collision>",
            ]
        out.append("  </link>")
        self.lines += out

    def joint(
        self,
        name,
        kind,
        parent,
        child,
        xyz=(0, 0, 0),
        rpy=(0, 0, 0),
        axis=(0, 0, 1),
        limits=None,
        effort=0.0,
        velocity=0.0,
        damping=0.0,
    ):
        out = [
            f"  <joint name={quoteattr(name)} type={quoteattr(kind)}>",
            f"    <parent link={quoteattr(parent)}/>",
            f"    <child link={quoteattr(child)}/>",
            f'    <origin xyz="{_fmt(xyz)}" rpy="{_fmt(rpy)}"/>',
        ]
        if kind != "fixed":
            out.append(f'    <axis xyz="{_fmt(axis)}"/>')
            lo, hi = limits
            out.append(
                f'    <limit lower="{lo:.9g}" upper="{hi:.9g}" effort="{effort:.9g}"'
                f' velocity="{velocity:.9g}"/>'
            )
            if damping > 0:
                out.append(f'    <dynamics damping="{damping:.9g}" friction="0"/>')
        out.append("  </joint>")
        self.lines += out

    def frame(self, name, parent, xyz=(0, 0, 0), rpy=(0, 0, 0), mass=1e-3):
        """
        Add a frame link on a fixed joint (camera, TCP).

        A token mass keeps PyBullet from assuming 1 kg.
        """
        self.link(name, mass, (0, 0, 0), (1e-7, 1e-7, 1e-7))
        self.joint(f"{name}_joint", "fixed", parent, name, xyz, rpy)

    def text(self) -> str:
        return "\n".join(self.lines + ["</robot>", ""])


def _rpy_from_columns(x, y, z):
    """
    Return the URDF roll-pitch-yaw of the rotation with columns x, y, z.

    R = Rz(yaw) Ry(pitch) Rx(roll).
    """
    r = [[x[0], y[0], z[0]], [x[1], y[1], z[1]], [x[2], y[2], z[2]]]
    pitch = math.asin(max(-1.0, min(1.0, -r[2][0])))
    if abs(math.cos(pitch)) > 1e-9:
        roll = math.atan2(r[2][1], r[2][2])
        yaw = math.atan2(r[1][0], r[0][0])
    else:  # gimbal lock: put everything into yaw
        roll = 0.0
        yaw = math.atan2(-r[0][1], r[1][1])
    return (roll, pitch, yaw)


def _rad(limits):
    return tuple(math.radians(v) for v in limits)


def _add_arm(u: _Urdf, g: Armar3Geometry, side: str):
    sgn = -1.0 if side == "r" else 1.0  # lateral sign of the side
    mir = 1.0 if side == "r" else -1.0  # axis sign for joints about x or z
    ax_y = (0, 1, 0)
    ax_x = (mir * -1.0, 0, 0)  # shoulder2 (abduction): right arm turns about -x
    ax_z = (0, 0, mir)
    shoulder = (g.arms_center[0], sgn * g.shoulder_offset_y, g.arms_center[2])
    lim = {k: _rad(v) for k, v in g.arm_limits.items()}
    m = g.arm_masses
    p = f"arm_{side}_"
    eff = g.arm_effort
    ua_r, fa_r = g.upper_arm_radius, g.forearm_radius
    L1, L2 = g.upper_arm_length, g.forearm_length

    u.link(
        p + "shoulder1_link",
        m["shoulder1"],
        (0, 0, 0),
        _box_inertia(m["shoulder1"], 0.1, 0.1, 0.1),
        [("box", (0.10, 0.10, 0.10), (0, 0, 0), (0, 0, 0))],
    )
    u.joint(
        p + "shoulder1_joint",
        "revolute",
        "torso_link",
        p + "shoulder1_link",
        shoulder,
        axis=ax_y,
        limits=lim["shoulder1"],
        effort=eff,
        velocity=g.arm_velocity,
    )
    u.link(
        p + "shoulder2_link",
        m["shoulder2"],
        (0, 0, -0.04),
        _box_inertia(m["shoulder2"], 0.08, 0.08, 0.08),
    )
    u.joint(
        p + "shoulder2_joint",
        "revolute",
        p + "shoulder1_link",
        p + "shoulder2_link",
        axis=ax_x,
        limits=lim["shoulder2"],
        effort=eff,
        velocity=g.arm_velocity,
    )
    u.link(
        p + "upperarm_link",
        m["upperarm"],
        (0, 0, -L1 / 2),
        _cyl_inertia(m["upperarm"], ua_r, L1 - 0.1),
        [("cylinder", (ua_r, L1 - 0.10), (0, 0, -L1 / 2), (0, 0, 0))],
    )
    u.joint(
        p + "upperarm_joint",
        "revolute",
        p + "shoulder2_link",
        p + "upperarm_link",
        axis=ax_z,
        limits=lim["upperarm"],
        effort=eff,
        velocity=g.arm_velocity,
    )
    u.link(
        p + "elbow_link",
        m["elbow"],
        (0, 0, 0),
        _box_inertia(m["elbow"], 0.08, 0.08, 0.08),
        [("cylinder", (0.04, 0.08), (0, 0, 0), (math.pi / 2, 0, 0))],
    )
    u.joint(
        p + "elbow_joint",
        "revolute",
        p + "upperarm_link",
        p + "elbow_link",
        (g.elbow_offset_x, 0, -L1),
        axis=ax_y,
        limits=lim["elbow"],
        effort=eff,
        velocity=g.arm_velocity,
    )
    u.link(
        p + "underarm_link",
        m["underarm"],
        (0, 0, -L2 / 2),
        _cyl_inertia(m["underarm"], fa_r, L2 - 0.08),
        [("cylinder", (fa_r, L2 - 0.08), (g.forearm_offset_x / 2, 0, -L2 / 2), (0, 0, 0))],
    )
    u.joint(
        p + "underarm_joint",
        "revolute",
        p + "elbow_link",
        p + "underarm_link",
        axis=ax_z,
        limits=lim["underarm"],
        effort=eff,
        velocity=g.arm_velocity,
    )
    u.link(
        p + "wrist1_link",
        m["wrist1"],
        (0, 0, 0),
        _box_inertia(m["wrist1"], 0.05, 0.05, 0.05),
        [("box", (0.05, 0.05, 0.03), (0, 0, 0), (0, 0, 0))],
        material="dark",
    )
    u.joint(
        p + "wrist1_joint",
        "revolute",
        p + "underarm_link",
        p + "wrist1_link",
        (g.forearm_offset_x, 0, -L2),
        axis=ax_y,
        limits=lim["wrist1"],
        effort=g.wrist_effort,
        velocity=g.arm_velocity,
    )
    u.joint(
        p + "wrist2_joint",
        "revolute",
        p + "wrist1_link",
        p + "wrist2_link",
        axis=(mir, 0, 0),
        limits=lim["wrist2"],
        effort=g.wrist_effort,
        velocity=g.arm_velocity,
    )
    # wrist2_link carries the palm: wrist2 flexes the hand towards the palm side (+y for the right
    # hand).
    px, py, pz = g.palm_size
    palm_c = (0, 0, -(g.palm_start + pz / 2))
    hand_mass = m["wrist2"] + g.palm_mass
    u.link(
        p + "wrist2_link",
        hand_mass,
        palm_c,
        _box_inertia(hand_mass, px, py, pz),
        [("box", (px, py, pz), palm_c, (0, 0, 0))],
        material="hand",
    )
    _add_hand(u, g, side, p + "wrist2_link")


def _add_hand(u: _Urdf, g: Armar3Geometry, side: str, parent: str):
    palm_y = (
        1.0 if side == "r" else -1.0
    )  # palm side is towards the body: +y for right, -y for left
    mir = 1.0 if side == "r" else -1.0
    h = f"hand_{side}_"
    px, py, pz = g.palm_size
    tip_z = -(g.palm_start + pz)
    w, t = g.finger_width, g.finger_thickness
    fm = g.finger_mass
    flim = _rad(g.finger_limits)
    # Fingers point down (-z) and curl towards the palm side: about +x for the right hand.
    for i, finger in enumerate(FINGERS):
        x = g.finger_x[i]  # thumb side is +x (forward) for both hands
        parent_link = parent
        xyz = (x, 0.0, tip_z)
        for k, length in enumerate(g.phalanx_lengths, start=1):
            name = f"{h}{finger}{k}"
            c = (0, 0, -length / 2)
            u.link(
                name + "_link",
                fm,
                c,
                _box_inertia(fm, w, t, length),
                [("box", (w, t, length), c, (0, 0, 0))],
                material="dark",
            )
            u.joint(
                name + "_joint",
                "revolute",
                parent_link,
                name + "_link",
                xyz,
                axis=(mir, 0, 0),
                limits=flim,
                effort=g.finger_effort,
                velocity=g.finger_velocity,
            )
            parent_link = name + "_link"
            xyz = (0, 0, -length)
    # Thumb: sticks out of the palm (pointing to the palm side) when open and closes towards the
    # fingertips.
    tx, ty, tz = g.thumb_base
    tlim = _rad(g.thumb_limits)
    parent_link = parent
    xyz = (tx, palm_y * ty, tz)
    for k, length in enumerate(g.thumb_lengths, start=1):
        name = f"{h}thumb{k}"
        c = (0, palm_y * length / 2, 0)
        u.link(
            name + "_link",
            fm,
            c,
            _box_inertia(fm, w, length, t),
            [("box", (w, length, t), c, (0, 0, 0))],
            material="dark",
        )
        u.joint(
            name + "_joint",
            "revolute",
            parent_link,
            name + "_link",
            xyz,
            axis=(-mir, 0, 0),
            limits=tlim,
            effort=g.finger_effort,
            velocity=g.finger_velocity,
        )
        parent_link = name + "_link"
        xyz = (0, palm_y * length, 0)
    # Power-grasp TCP: z = palm normal (approach), y = bar axis (parallel to the finger joint
    # axes), x = y cross z = towards the fingertips (-z of the hand at zero).
    tcp = (g.tcp_xyz[0], palm_y * g.tcp_xyz[1], g.tcp_xyz[2])
    z_axis = (0.0, palm_y, 0.0)
    y_axis = (-palm_y, 0.0, 0.0)
    x_axis = (0.0, 0.0, -1.0)
    u.frame(f"{h}tcp", parent, tcp, _rpy_from_columns(x_axis, y_axis, z_axis))


def build_urdf(g: Armar3Geometry | None = None) -> str:
    """Return the ARMAR-III URDF text for geometry ``g`` (default: the ARMAR3.md numbers)."""
    g = g or Armar3Geometry()
    u = _Urdf("armar3")
    u.link("world")
    bx = g.base_joint_mass
    u.link("base_x_link", bx, (0, 0, 0), (0.01, 0.01, 0.01))
    u.joint(
        "base_x_joint",
        "prismatic",
        "world",
        "base_x_link",
        axis=(1, 0, 0),
        limits=(-g.base_xy_limit, g.base_xy_limit),
        effort=g.base_effort,
        velocity=g.base_velocity,
    )
    u.link("base_y_link", bx, (0, 0, 0), (0.01, 0.01, 0.01))
    u.joint(
        "base_y_joint",
        "prismatic",
        "base_x_link",
        "base_y_link",
        axis=(0, 1, 0),
        limits=(-g.base_xy_limit, g.base_xy_limit),
        effort=g.base_effort,
        velocity=g.base_velocity,
    )
    sx, sy = g.platform_size
    hz = g.platform_height - g.platform_clearance
    pc = (0, 0, g.platform_clearance + hz / 2)
    u.link(
        "base_link",
        g.platform_mass,
        pc,
        _box_inertia(g.platform_mass, sx, sy, hz),
        [("box", (sx, sy, hz), pc, (0, 0, 0))],
    )
    u.joint(
        "base_yaw_joint",
        "revolute",
        "base_y_link",
        "base_link",
        axis=(0, 0, 1),
        limits=(-4 * math.pi, 4 * math.pi),
        effort=g.base_effort,
        velocity=g.base_velocity,
    )

    hl = _rad((-g.hip_limit, g.hip_limit))
    hx, hy, hz2 = g.hip_housing_size
    u.link(
        "hip_pitch_link",
        g.hip_pitch_mass,
        (0, 0, 0),
        _box_inertia(g.hip_pitch_mass, hx, hy, hz2),
        [("box", (hx, hy, hz2), (0, 0, -0.02), (0, 0, 0))],
        material="dark",
    )
    u.joint(
        "hip_pitch_joint",
        "revolute",
        "base_link",
        "hip_pitch_link",
        (0, 0, g.hip_height),
        axis=(0, 1, 0),
        limits=hl,
        effort=g.hip_effort,
        velocity=g.hip_velocity,
    )
    u.link(
        "hip_roll_link",
        g.hip_roll_mass,
        (0, 0, 0.05),
        _box_inertia(g.hip_roll_mass, 0.2, 0.2, 0.1),
    )
    u.joint(
        "hip_roll_joint",
        "revolute",
        "hip_pitch_link",
        "hip_roll_link",
        axis=(1, 0, 0),
        limits=hl,
        effort=g.hip_effort,
        velocity=g.hip_velocity,
    )
    tx, ty, tz = g.torso_size
    tc = (g.arms_center[0], 0, 0.11 + tz / 2)
    u.link(
        "torso_link",
        g.torso_mass,
        tc,
        _box_inertia(g.torso_mass, tx, ty, tz),
        [("box", (tx, ty, tz), tc, (0, 0, 0))],
    )
    u.joint(
        "hip_yaw_joint",
        "revolute",
        "hip_roll_link",
        "torso_link",
        axis=(0, 0, 1),
        limits=hl,
        effort=g.hip_effort,
        velocity=g.hip_velocity,
    )

    # Head: neck pitch (y), roll (x), yaw (z), head tilt (y).
    nl = {k: _rad(v) for k, v in g.neck_limits.items()}
    mount = (g.arms_center[0], 0, g.arms_center[2] + g.head_mount_height)
    parent = "torso_link"
    xyz = mount
    for name, axis in (
        ("neck_pitch", (0, 1, 0)),
        ("neck_roll", (1, 0, 0)),
        ("neck_yaw", (0, 0, 1)),
    ):
        u.link(
            f"{name}_link",
            g.neck_link_mass,
            (0, 0, 0.02),
            _box_inertia(g.neck_link_mass, 0.06, 0.06, 0.06),
            [("cylinder", (0.03, 0.06), (0, 0, 0.03), (0, 0, 0))] if name == "neck_pitch" else [],
        )
        u.joint(
            f"{name}_joint",
            "revolute",
            parent,
            f"{name}_link",
            xyz,
            axis=axis,
            limits=nl[name],
            effort=g.neck_effort,
            velocity=g.neck_velocity,
        )
        parent, xyz = f"{name}_link", (0, 0, 0)
    hx, hy, hz3 = g.head_size
    hc = (0, 0, 0.06 + hz3 / 2 - 0.04)
    u.link(
        "head_link",
        g.head_mass,
        hc,
        _box_inertia(g.head_mass, hx, hy, hz3),
        [("box", (hx, hy, hz3), hc, (0, 0, 0))],
    )
    u.joint(
        "head_tilt_joint",
        "revolute",
        parent,
        "head_link",
        (0, 0, 0.06),
        axis=(0, 1, 0),
        limits=nl["head_tilt"],
        effort=g.neck_effort,
        velocity=g.neck_velocity,
    )
    u.frame("camera_link", "head_link", g.camera_xyz)
    # ROS optical convention: z forward, x right, y down.
    u.frame("camera_optical_frame", "camera_link", (0, 0, 0), (-math.pi / 2, 0, -math.pi / 2))

    for side in SIDES:
        _add_arm(u, g, side)
    return u.text()


def write_urdf(path: Path | str = DEFAULT_URDF_PATH, g: Armar3Geometry | None = None) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(build_urdf(g), encoding="utf-8")
    return path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    ap.add_argument("--output", default=str(DEFAULT_URDF_PATH))
    ap.add_argument("--check", action="store_true", help="only compare with the existing file")
    args = ap.parse_args(argv)
    text = build_urdf()
    out = Path(args.output)
    if args.check:
        same = out.is_file() and out.read_text(encoding="utf-8") == text
        print(f"{out}: {'up to date' if same else 'OUT OF DATE'}")
        return 0 if same else 1
    write_urdf(out)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
