# The interface of the pybullet_bridge node (the simulated ARMAR-III / ARMAR-4 driver): every topic
# and service with its message type, QoS, frame, units and, for /camera/points, the field layout.
#
# affordance_ros/nodes/pybullet_bridge.py READS this file: the default topic and service names,
# the message types (imported from here), the QoS profiles and the /camera/points fields all come
# from here (the code has no copy). Names are defaults: remap them with `--ros-args -r FROM:=TO`.
# A real ARMAR driver that offers the same names, types and QoS can replace the bridge unchanged.
#
# Time: every stamp is SIMULATED time, the time published on /clock; nodes talking to the bridge run
# with use_sim_time:=true. Simulated time never goes backwards (~/reset keeps it running).
# Frames: there is no tf here. Every pose and point is in the world frame (`frame_id` parameter,
# default "world"): z up, metres; quaternions (x, y, z, w), unit, w >= 0.
format: affordance_ros/bridge
version: 1
node: pybullet_bridge

# QoS: each entry names a profile of msg_defs/graph.yaml (the package's one list of profiles). Every
# publisher is reliable (a RELIABLE publisher also serves BEST_EFFORT subscribers); subscriptions are
# reliable, so command publishers must be reliable too (the ROS default).
# Names are relative (they resolve in the node's namespace: `-r __ns:=/robot1` moves them all), except
# /clock, which is global as in ROS.

publishers:
  clock:
    topic: /clock
    type: rosgraph_msgs/msg/Clock
    qos: clock
    rate: every control tick (publish_rate per simulated second)
    frame: null
    units: seconds of simulated time (clock.sec, clock.nanosec); starts at 0, advances by whole physics steps
  joint_states:
    topic: joint_states
    type: sensor_msgs/msg/JointState
    qos: state
    rate: every control tick
    frame: null                       # header.frame_id is empty (joint space)
    units: "position rad (revolute) or m (prismatic); velocity rad/s or m/s; effort N m or N (applied motor effort)"
    content: >-
      every movable joint of the robot in PyBullet order, with position, velocity and effort:
      ARMAR-III 44 (base_x/base_y/base_yaw, hip, head, 2 x 7 arm, 2 x 10 hand joints),
      ARMAR-4 52 (2 x 6 leg, 2 torso, 2 x 8 arm, 2 x 11 hand joints); names: docs/simulation.md
  base_pose:
    topic: base_pose
    type: geometry_msgs/msg/PoseStamped
    qos: state
    rate: every control tick
    frame: world
    units: m, unit quaternion
    content: measured pose of the robot base frame on the floor (x forward, z up; ARMAR-III base_link, ARMAR-4 pelvis projected onto the floor)
  camera_points:
    topic: camera/points
    type: sensor_msgs/msg/PointCloud2
    qos: latest
    rate: camera_rate per simulated second (rendered at the first control tick at or after each camera time)
    frame: world                      # points are transformed to the world frame (no tf here)
    units: m
    content: the head depth camera as an organized cloud; the robot's own body is included unless camera_exclude_robot
    shape: organized            # height = camera_height rows, width = camera_width columns; row 0 = top of the image,
                                # column 0 = left; point (v, u) is pixel (u, v) of /camera/camera_info
    invalid: nan                # a pixel that hits nothing (beyond camera_far) or is cut (camera_max_depth) has x = y = z = NaN
    is_bigendian: false
    is_dense: false if any pixel is invalid
    fields:                     # packed in this order without padding: offsets 0, 4, 8; point_step 12; row_step 12 * width
      - {name: x, datatype: float32, count: 1, meaning: "world x of the surface point seen in this pixel, metres"}
      - {name: y, datatype: float32, count: 1, meaning: "world y, metres"}
      - {name: z, datatype: float32, count: 1, meaning: "world z (up), metres"}
  camera_pose:
    topic: camera/pose
    type: geometry_msgs/msg/PoseStamped
    qos: state
    rate: with every camera frame, same stamp as the cloud
    frame: world
    units: m, unit quaternion
    content: >-
      world_T_optical: pose of the camera's optical frame (z along the view, x right, y down; the frame
      named in camera_info.header.frame_id) when the frame was rendered; the sensor origin for perception
  camera_info:
    topic: camera/camera_info
    type: sensor_msgs/msg/CameraInfo
    qos: latched
    rate: at start and with every camera frame, same stamp as the cloud
    frame: optical                    # header.frame_id = the robot's optical frame (camera_optical_frame / head_camera_optical_frame)
    units: pixels
    content: >-
      width, height; pinhole intrinsics with square pixels, fx = fy = (height / 2) / tan(camera_fov_deg / 2),
      cx = (width - 1) / 2, cy = (height - 1) / 2 (pixel centres at integers); K = [fx 0 cx; 0 fy cy; 0 0 1],
      P = [fx 0 cx 0; 0 fy cy 0; 0 0 1 0], R = identity, distortion_model plumb_bob with D = 0 (an ideal camera)

subscriptions:
  joint_trajectory:
    topic: joint_trajectory
    type: trajectory_msgs/msg/JointTrajectory
    qos: command
    frame: null
    units: positions rad or m; time_from_start s from receipt
    content: >-
      position trajectory for any subset of the arm, hand, torso / hip, head and leg joints (not the base joints:
      use base_goal). Executed by position control in the physics: linear interpolation from the current
      setpoints through the points, at most at the joints' velocity limits. Starts when received (header.stamp
      is not used); a new trajectory takes over only the joints it names. velocities, accelerations and
      effort are ignored.
  base_goal:
    topic: base_goal
    type: geometry_msgs/msg/PoseStamped
    qos: command
    frame: world                      # header.frame_id must be the world frame or empty
    units: m, quaternion (normalized if not unit; only its yaw is used)
    content: >-
      goal pose of the base frame. ARMAR-III drives there holonomically (straight line at 0.5 m/s, heading at
      0.8 rad/s); ARMAR-4 (fixed pelvis, no walking) is relocated kinematically along the same straight line.
      position.z, roll and pitch are ignored; a new goal replaces the previous one.

services:
  reset:
    name: ~/reset                     # /pybullet_bridge/reset unless the node is renamed
    type: std_srvs/srv/Trigger
    content: >-
      back to the start state (robot at its home posture and start pose, scene as built, no motion);
      simulated time keeps running; success false only if the simulation thread did not answer in time
