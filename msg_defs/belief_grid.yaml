# Layout of an affordance belief grid inside a sensor_msgs/msg/PointCloud2.
# Read by affordance_ros/ros_msgs/belief_grid.py: the field lists below ARE the
# layout the code produces and requires. Fields are packed in this order, without
# padding, little endian (see affordance_ros/ros_msgs/pointcloud.py).
format: affordance_ros/belief_grid
version: 1
message: sensor_msgs/msg/PointCloud2
topics: [visual, belief]        # keys of msg_defs/graph.yaml (names, QoS): the evaluator's visual evidence, fusion's joint belief
header:
  frame_id: frame of the poses (the world frame; there is no tf here)
  stamp: stamp of the primitives message the grid was computed from
shape: unorganized, height = 1, width = number of poses (or pose pairs)
is_dense: true (no NaN anywhere)
fields:
  unimanual:
    - {name: x, datatype: float32, meaning: "end-effector position, metres (the contact point on the surface)"}
    - {name: y, datatype: float32, meaning: ""}
    - {name: z, datatype: float32, meaning: ""}
    - {name: qx, datatype: float32, meaning: "end-effector orientation, unit quaternion; frame z = approach direction"}
    - {name: qy, datatype: float32, meaning: ""}
    - {name: qz, datatype: float32, meaning: ""}
    - {name: qw, datatype: float32, meaning: ""}
    - {name: belief, datatype: float64, meaning: "m(a+): evidence that the affordance exists at this pose"}
    - {name: disbelief, datatype: float64, meaning: "m(a-): evidence that it does not"}
    - {name: uncertainty, datatype: float64, meaning: "m(X): mass on neither; belief + disbelief + uncertainty = 1"}
    - {name: primitive_id, datatype: int32, meaning: "id of the primitive the pose was sampled on (/primitives)"}
    - {name: pose_index, datatype: uint32, meaning: "index of the pose in the evaluator's scene pose grid (all primitives, all kinds)"}
  # Bimanual grids (pairs of poses, Eq. 2): the unimanual fields for the first hand,
  # followed by these for the second hand.
  second_hand:
    - {name: x2, datatype: float32, meaning: "second end effector, as x"}
    - {name: y2, datatype: float32, meaning: ""}
    - {name: z2, datatype: float32, meaning: ""}
    - {name: qx2, datatype: float32, meaning: ""}
    - {name: qy2, datatype: float32, meaning: ""}
    - {name: qz2, datatype: float32, meaning: ""}
    - {name: qw2, datatype: float32, meaning: ""}
    - {name: pose_index2, datatype: uint32, meaning: "scene pose index of the second hand's pose"}
reading:
  quaternion_tolerance: 1.0e-3   # float32 round trip: norms within this of 1 are renormalized, others rejected
  sum_tolerance: 1.0e-6          # masses must sum to one within this
