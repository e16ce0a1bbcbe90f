"""
The robot apart from any simulator.

What a real ARMAR-III / ARMAR-4 driver shares with the simulation.

Modules (each imported on its own; this package loads nothing at import)
-------
* :mod:`.spec` -- robot descriptions (:class:`~.spec.RobotSpec`) from ``config/robot_<name>.yaml``.
* :mod:`.armar3_urdf` -- generates the committed ``models/armar3.urdf`` from ARMAR3.md numbers.
* :mod:`.kinematics` -- FK / damped-least-squares IK with joint limits (Pinocchio), pose helpers.
* :mod:`.reach` -- ARMAR-III base placement in front of a target + arm IK.
* :mod:`.capability` -- builds the reach (capability) map of an arm with that planner.
* :mod:`.skills` -- joint trajectories from poses (Cartesian lines, grasp approach, foot press).
* :mod:`.trajectory` -- :class:`~.trajectory.TrajectoryPoint` and
  :class:`~.trajectory.JointStates`,
  what the executor sends to a driver and reads back.

``affordance_ros.sim`` depends on this package, never the reverse (test/test_package_layers.py).
"""
