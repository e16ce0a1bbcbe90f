"""ROS-free simulation core: ARMAR-III / ARMAR-4 in PyBullet, kinematics on Pinocchio.

Modules
-------
* :mod:`.armar3_urdf` -- generates the committed ``models/armar3.urdf`` from ARMAR3.md numbers.
* :mod:`.robots` -- robot descriptions from ``config/robot_<name>.yaml``.
* :mod:`.kinematics` -- FK / damped-least-squares IK with joint limits (Pinocchio).
* :mod:`.reach` -- ARMAR-III base placement in front of a target + arm IK.
* :mod:`.scenes` -- procedural kitchen / stepping scenes and their PyBullet construction.
* :mod:`.ground_truth`, :mod:`.truth` -- ground-truth primitives and affordances, serialization, distances.
* :mod:`.camera` -- depth camera rendering to an organized world-frame point cloud.
* :mod:`.world` -- :class:`SimWorld`, the simulation the ``pybullet_bridge`` node wraps.
* :mod:`.skills` -- joint trajectories from poses (Cartesian lines, grasp approach, foot press).

Conventions: docs/simulation.md.
"""
from .camera import CameraConfig, CameraFrame, CameraIntrinsics
from .ground_truth import G_PRISMATIC, SUPPORT, AffordanceTruth, GroundTruth, PrimitiveTruth, distance_to_primitives
from .kinematics import BasePlacement, IKResult, Kinematics
from .reach import ReachPlanner, bar_grasp_poses, offset_along_approach
from .robots import RobotSpec, load_robot_spec
from .scenes import BuiltScene, SceneSpec, generate_scene
from .world import JointStates, SimWorld, TrajectoryPoint

__all__ = [
    "AffordanceTruth", "BasePlacement", "BuiltScene", "CameraConfig", "CameraFrame", "CameraIntrinsics",
    "G_PRISMATIC", "GroundTruth", "IKResult", "JointStates", "Kinematics", "PrimitiveTruth", "ReachPlanner",
    "RobotSpec", "SUPPORT", "SceneSpec", "SimWorld", "TrajectoryPoint", "bar_grasp_poses", "distance_to_primitives",
    "generate_scene", "load_robot_spec", "offset_along_approach",
]
