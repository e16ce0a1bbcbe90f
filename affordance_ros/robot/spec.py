"""
Robot descriptions: which URDF, which joints form arms, hands and legs, where the camera is.

Read from ``config/robot_<name>.yaml`` (see the comments there). A
:class:`RobotSpec` is plain data; :meth:`RobotSpec.kinematics` gives the
Pinocchio model with the extra frames added.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping

import numpy as np

from affordance_ros.paths import load_named_config

from .kinematics import Kinematics, yaw_pose

ROBOT_DIR = Path(__file__).resolve().parent
ROBOTS = ("armar3", "armar4")


@dataclass
class ArmSpec:
    name: str
    joints: list[str]
    torso_joints: list[str]
    tcp: str
    hand: str | None = None


@dataclass
class HandSpec:
    name: str
    joints: list[str]


@dataclass
class LegSpec:
    name: str
    joints: list[str]
    sole: str


@dataclass
class RobotSpec:
    name: str
    urdf_path: Path
    base_type: str  # "planar_joints" (ARMAR-III) or "fixed" (ARMAR-4)
    base_link: str
    base_joints: list[str]
    camera_frame: str
    arms: dict[str, ArmSpec]
    hands: dict[str, HandSpec]
    legs: dict[str, LegSpec] = field(default_factory=dict)
    frames: dict[str, dict] = field(default_factory=dict)
    home: dict[str, float] = field(default_factory=dict)
    control: dict = field(default_factory=dict)
    reach: dict = field(default_factory=dict)
    footprint: tuple = (0.0, 0.0)
    yaw_offset: float = 0.0
    z_offset: float = 0.0
    max_linear_speed: float = 0.5
    max_angular_speed: float = 0.8
    goal_tolerance: tuple = (0.01, 0.02)
    grasp_threshold: float = 0.25
    squeeze_threshold: float | None = None  # fraction of the hand's closing effort: holding
    inertia_from_urdf: bool = True  # False: PyBullet derives inertias from the collision shapes
    config: dict = field(default_factory=dict, repr=False)

    @property
    def holonomic(self) -> bool:
        return self.base_type == "planar_joints"

    def urdf_root_pose(self, x: float = 0.0, y: float = 0.0, yaw: float = 0.0) -> np.ndarray:
        """
        world_T_(URDF root) for a robot heading ``yaw`` at (x, y).

        For ARMAR-III the root is the fixed ``world`` link (identity: the base
        joints carry x, y, yaw); for ARMAR-4 it is the URDF's ``world`` link,
        rotated by ``yaw_offset`` so that the robot faces ``yaw``.
        """
        if self.holonomic:
            return np.eye(4)
        return yaw_pose(x, y, yaw + self.yaw_offset, self.z_offset)

    def kinematics(self, base_pose: np.ndarray | None = None) -> Kinematics:
        return Kinematics(
            self.urdf_path,
            self.frames,
            base_pose if base_pose is not None else self.urdf_root_pose(),
        )

    def hand_for_arm(self, arm: str) -> HandSpec | None:
        h = self.arms[arm].hand
        return self.hands.get(h) if h else None


def resolve_urdf(ref: str) -> Path:
    """
    ``armar:<robot>`` -> the armar package's URDF.

    relative paths -> under affordance_ros/robot/.
    """
    if ref.startswith("armar:"):
        import armar

        return Path(armar.get_path_to_urdf_file(ref.split(":", 1)[1]))
    p = Path(ref)
    return p if p.is_absolute() else ROBOT_DIR / p


def load_robot_spec(name_or_path: str = "armar3", overrides: Mapping | None = None) -> RobotSpec:
    """Load ``config/robot_<name>.yaml`` (or a YAML path) into a :class:`RobotSpec`."""
    cfg = load_named_config("robot", name_or_path, ROBOTS, overrides)
    base = cfg.get("base", {})
    hands_cfg = dict(cfg.get("hands", {}))
    threshold = float(hands_cfg.pop("grasp_threshold", 0.25))
    squeeze = hands_cfg.pop("squeeze_threshold", None)
    return RobotSpec(
        name=cfg["name"],
        urdf_path=resolve_urdf(cfg["urdf"]),
        base_type=base.get("type", "fixed"),
        base_link=base.get("link", ""),
        base_joints=list(base.get("joints", [])),
        camera_frame=cfg["camera"]["frame"],
        arms={
            k: ArmSpec(
                k, list(v["joints"]), list(v.get("torso_joints", [])), v["tcp"], v.get("hand")
            )
            for k, v in cfg.get("arms", {}).items()
        },
        hands={k: HandSpec(k, list(v["joints"])) for k, v in hands_cfg.items()},
        legs={k: LegSpec(k, list(v["joints"]), v["sole"]) for k, v in cfg.get("legs", {}).items()},
        frames=dict(cfg.get("frames", {})),
        home={k: float(v) for k, v in (cfg.get("home") or {}).items()},
        control=dict(cfg.get("control", {})),
        reach=dict(cfg.get("reach", {})),
        footprint=tuple(base.get("footprint", (0.0, 0.0))),
        yaw_offset=float(base.get("yaw_offset", 0.0)),
        z_offset=float(base.get("z_offset", 0.0)),
        max_linear_speed=float(base.get("max_linear_speed", 0.5)),
        max_angular_speed=float(base.get("max_angular_speed", 0.8)),
        goal_tolerance=tuple(base.get("goal_tolerance", (0.01, 0.02))),
        grasp_threshold=threshold,
        squeeze_threshold=None if squeeze is None else float(squeeze),
        inertia_from_urdf=bool(cfg.get("inertia_from_urdf", True)),
        config=cfg,
    )
