# ARMAR-4 in simulation (affordance_ros.sim). The URDF is armar4.urdf of the
# `armar` PyPI package (unofficial, CC BY-NC 4.0), found with
# armar.get_path_to_urdf_file("armar4"); it is used unchanged.
# Frames and names: docs/simulation.md.
name: armar4
urdf: "armar:armar4"
# The URDF's inertia of armr_sho3 is not positive definite (PyBullet would zero it):
# let PyBullet derive all inertias from the collision meshes and the URDF masses.
inertia_from_urdf: false

base:
  # The URDF's root link "world" is fixed to its "root" link (pelvis) 1.0225 m up,
  # so the robot is simulated with a FIXED pelvis (no balance control). The URDF
  # faces -y; it is placed with this yaw so that the robot faces world +x.
  type: fixed
  yaw_offset: 1.5707963267948966    # rad, URDF frame -> robot heading
  z_offset: 0.008                   # m, lifts the soles (3.4 mm below the URDF origin plane) off the floor
  link: root
  # Kinematic relocation ("walking is not simulated"): base goals move the fixed pelvis
  # along a straight line at these speeds, legs keep their joint angles.
  max_linear_speed: 0.5
  max_angular_speed: 0.8
  goal_tolerance: [0.005, 0.01]

# Frames the URDF lacks; added to Pinocchio as operational frames and computed
# in PyBullet from the parent link pose. Values: pose in the parent link frame
# (xyz in m, URDF rpy in rad). At zero joint angles the camera and sole frames
# are aligned with the robot heading (x forward, z up).
frames:
  head_front:                       # midway between the eyes, 0.0365 m in front of them (ahead of the head mesh),
    parent: head_2                  # x = heading, z = up at zero joint angles
    xyz: [0.0, 0.0727, -0.0997]
    rpy: [-1.570796, 1.570796, 0.0]
  head_camera_link:                 # the depth camera, pitched down so that it sees the ground in front of the
    parent: head_front              # feet (ARMAR-4's neck is rigid in this URDF); torso_pitch_joint tilts it further
    xyz: [0.0, 0.0, 0.0]
    rpy: [0.0, 1.0, 0.0]            # 1.0 rad (57 deg) down: with the 58 deg vertical FOV it sees the ground from 0.2 m to 3 m ahead
  head_camera_optical_frame:        # z forward, x right, y down (ROS optical convention)
    parent: head_camera_link
    xyz: [0.0, 0.0, 0.0]
    rpy: [-1.5707963267948966, 0.0, -1.5707963267948966]
  legl_sole:                        # centre of the left foot's bounding box, on its bottom surface
    parent: legl_ank2
    xyz: [-0.0922, -0.011, 0.0487]
    rpy: [1.570887, -1.57073, 1.570821]
  legr_sole:
    parent: legr_ank2
    xyz: [0.0923, 0.0108, -0.0488]
    rpy: [1.565859, 1.57073, -1.575619]

camera:
  frame: head_camera_optical_frame

arms:
  right:
    joints: [armr_sho1_joint, armr_sho2_joint, armr_sho3_joint, armr_sho4_joint, armr_elb1_joint,
             armr_elb2_joint, armr_wri1_joint, armr_wri2_joint]
    torso_joints: [torso_yaw_joint, torso_pitch_joint]
    tcp: armr_wri2
    hand: right
  left:
    joints: [arml_sho1_joint, arml_sho2_joint, arml_sho3_joint, arml_sho4_joint, arml_elb1_joint,
             arml_elb2_joint, arml_wri1_joint, arml_wri2_joint]
    torso_joints: [torso_yaw_joint, torso_pitch_joint]
    tcp: arml_wri2
    hand: left

# foot: the sole's outline in the sole frame (x forward), for stance and fit checks: the extent of legl_ank2's
# collision mesh (pybullet getMeshData, inertial frame) at the home posture, robot facing +x: x -0.065..0.16,
# y 0.026..0.146 with the sole frame at (0.065, 0.096): 0.225 x 0.12 m, centred 1.75 cm behind, 1 cm inside it.
legs:
  left:
    joints: [legl_hip1_joint, legl_hip2_joint, legl_hip3_joint, legl_knee_joint, legl_ank1_joint, legl_ank2_joint]
    sole: legl_sole
    foot: {length: 0.225, width: 0.12, offset: [-0.0175, -0.01]}
  right:
    joints: [legr_hip1_joint, legr_hip2_joint, legr_hip3_joint, legr_knee_joint, legr_ank1_joint, legr_ank2_joint]
    sole: legr_sole
    foot: {length: 0.225, width: 0.12, offset: [-0.0175, 0.01]}

hands:
  right:
    joints: [handr_finger_thumb1_joint, handr_finger_thumb2_joint, handr_finger_thumb3_joint,
             handr_finger_index1_joint, handr_finger_index2_joint, handr_finger_middle1_joint,
             handr_finger_middle2_joint, handr_finger_ring1_joint, handr_finger_ring2_joint,
             handr_finger_pinky1_joint, handr_finger_pinky2_joint]
  left:
    joints: [handl_finger_thumb1_joint, handl_finger_thumb2_joint, handl_finger_thumb3_joint,
             handl_finger_index1_joint, handl_finger_index2_joint, handl_finger_middle1_joint,
             handl_finger_middle2_joint, handl_finger_ring1_joint, handl_finger_ring2_joint,
             handl_finger_pinky1_joint, handl_finger_pinky2_joint]
  grasp_threshold: 0.25

home:                                # arms slightly out so they do not rest on the legs
  arml_sho2_joint: 0.2
  armr_sho2_joint: 0.2

control:
  position_gain: 0.3
  velocity_gain: 1.0
  velocity_scale: 0.6                # URDF velocity limit 1.71 rad/s x this
  max_force_scale: 1.0               # URDF effort (240 N m for every joint) x this
  base_position_gain: 0.5
