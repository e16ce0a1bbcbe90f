# Layout of selective observations (validation results, pilot statements) inside a
# sensor_msgs/msg/PointCloud2 on /affordances/<name>/observation. Each point is one
# observation at one reference pose (or pose pair), before spatial generalization
# (Eq. 8). Read by affordance_ros/ros_msgs/observation.py.
format: affordance_ros/observation
version: 1
message: sensor_msgs/msg/PointCloud2
topics:
  - /affordances/<name>/observation   # into evidence_fusion
  - /affordances/<name>/accepted      # out of evidence_fusion: every accepted observation message, by either path
# QoS contract (no evidence lost): reliable, volatile, history KEEP_ALL on publishers AND subscribers
# (nodes/common.observations_qos). No queue overwrites a sample; a reader that falls behind holds the
# writer back (publish blocks) instead of dropping. A KEEP_LAST publisher still matches but may lose
# samples in a burst from its own history. evidence_fusion journals and fuses every message exactly
# once; senders that must know it arrived use the service of observe_service.yaml.
header:
  frame_id: frame of the reference poses (the world frame)
  stamp: time of the experiment or statement
shape: unorganized, height = 1, width = number of observations (>= 1)
fields:
  required:
    - {name: x, datatype: float64, meaning: "reference position, metres"}
    - {name: y, datatype: float64, meaning: ""}
    - {name: z, datatype: float64, meaning: ""}
    - {name: qx, datatype: float64, meaning: "reference orientation, unit quaternion (x, y, z, w)"}
    - {name: qy, datatype: float64, meaning: ""}
    - {name: qz, datatype: float64, meaning: ""}
    - {name: qw, datatype: float64, meaning: ""}
    - {name: belief, datatype: float64, meaning: "w(a+) at the reference pose (1 for a grasp that held)"}
    - {name: disbelief, datatype: float64, meaning: "w(a-) (1 for a grasp that closed on air)"}
    - {name: uncertainty, datatype: float64, meaning: "w(X); belief + disbelief + uncertainty = 1"}
    - {name: eta, datatype: float64, meaning: "certainty of the source in [0, 1] (Eq. 8)"}
  optional:
    - {name: sigma_pos, datatype: float64, meaning: "overrides the node's sigma_pos for this observation (metres, > 0)"}
    - {name: sigma_rot, datatype: float64, meaning: "overrides the node's sigma_rot (radians, in (0, 2 pi))"}
    - {name: primitive_id, datatype: int32, meaning: "the primitive (/primitives id) the observation was made on; -1 or absent: not known. With evidence_fusion's kernel primitive_frame the observation is spread in that primitive's frame and onto no other primitive (core/shape_kernel.py); without it, Eq. 8. Fusion rejects an id that is not in the current scene. Added in layout version 1 without a version change: messages without the field read as before"}
  second_hand:   # bimanual affordances: the second reference pose
    - {name: x2, datatype: float64, meaning: ""}
    - {name: y2, datatype: float64, meaning: ""}
    - {name: z2, datatype: float64, meaning: ""}
    - {name: qx2, datatype: float64, meaning: ""}
    - {name: qy2, datatype: float64, meaning: ""}
    - {name: qz2, datatype: float64, meaning: ""}
    - {name: qw2, datatype: float64, meaning: ""}
reading:
  quaternion_policy: reject   # quaternions must be unit within 1e-6; others are rejected, not normalized
  sum_tolerance: 1.0e-6
