"""
ROS-free simulation: the kitchen and stepping scenes in PyBullet.

The scenes drive the robot models of :mod:`affordance_ros.robot` (which never imports this
package).

Modules
-------
* :mod:`.scenes` -- procedural kitchen / stepping scenes and their PyBullet construction.
* :mod:`.ground_truth`, :mod:`.truth` -- ground-truth primitives and affordances, serialization,
  distances.
* :mod:`.camera` -- depth camera rendering to an organized world-frame point cloud.
* :mod:`.world` -- :class:`SimWorld`, the simulation the ``pybullet_bridge`` node wraps.

Conventions: docs/simulation.md.
"""

from .camera import CameraConfig, CameraFrame, CameraIntrinsics
from .ground_truth import (
    G_PRISMATIC,
    SUPPORT,
    AffordanceTruth,
    GroundTruth,
    PrimitiveTruth,
    distance_to_primitives,
)
from .scenes import BuiltScene, SceneSpec, generate_scene
from .world import SimWorld

__all__ = [
    "AffordanceTruth",
    "BuiltScene",
    "CameraConfig",
    "CameraFrame",
    "CameraIntrinsics",
    "G_PRISMATIC",
    "GroundTruth",
    "PrimitiveTruth",
    "SUPPORT",
    "SceneSpec",
    "SimWorld",
    "distance_to_primitives",
    "generate_scene",
]
