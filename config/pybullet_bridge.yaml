# Parameters of the pybullet_bridge node (ros2 run affordance_ros pybullet_bridge --ros-args --params-file config/pybullet_bridge.yaml).
# Descriptions: `ros2 run affordance_ros pybullet_bridge --help`. Defaults match the code (a test checks).
# Topics, QoS and the cloud layout: msg_defs/bridge.yaml; timing model and bad input: docs/bridge.md.
# All parameters are read-only (set them at start).
pybullet_bridge:
  ros__parameters:
    robot: armar3                             # armar3 | armar4 (or a robot YAML path)
    scene: kitchen                            # kitchen | stepping | empty (floor only) (or a scene YAML path)
    seed: -1                                  # scene seed; -1 = the seed in the scene config
    physics_rate: 240.0                       # physics steps per simulated second
    publish_rate: 60.0                        # control ticks per simulated second: commands applied, /clock, /joint_states, /base_pose published
    real_time_factor: 1.0                     # simulated seconds per wall-clock second; 0 = as fast as possible
    camera_rate: 5.0                          # camera frames per simulated second; 0 = camera off
    camera_width: 320                         # camera image width, pixels
    camera_height: 240                        # camera image height, pixels
    camera_fov_deg: 58.0                      # vertical field of view, degrees (square pixels, centred principal point)
    camera_near: 0.1                          # near clipping plane, metres
    camera_far: 8.0                           # far clipping plane, metres: nothing hit nearer -> NaN
    camera_max_depth: 0.0                     # points deeper than this become NaN, metres; 0 = no cut
    camera_exclude_robot: false               # mask the robot's own body in the cloud (an ideal self filter)
    gui: false                                # PyBullet GUI window (needs a display); false = DIRECT
    frame_id: world                           # frame of every published pose and point (and of accepted base goals)
    max_trajectory_points: 10000              # trajectories with more points are rejected
    warn_period: 5.0                          # repeats of the same warning within this many seconds are suppressed (counted)
    status_period: 10.0                       # seconds (wall clock) between status log lines; 0 = none
