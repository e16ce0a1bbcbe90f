# Compact belief grids, layout version 2: the scene's poses once, then masses that refer to them.
# Read and written by affordance_ros/ros_msgs/compact.py: the field lists below ARE the layout.
#
# Why: a belief grid in the version-1 layout (belief_grid.yaml) carries every pose and three
# float64 masses per point, 60-92 bytes; the 15 joint beliefs of one kitchen view were 91 MB and
# moving them between processes took seconds. Here the pose grid of a scene (every sampled pose,
# all primitives) travels once, latched; each affordance's grid is a list of runs over it (a few
# bytes); its masses are two float32 per row (m(X) = 1 - b - d is derived); after an observation
# only the changed rows travel (updates). The version-1 topics stay for display tools (RViz needs
# x, y, z in every point) and are published only while somebody subscribes to them.
#
# Every message is a sensor_msgs/msg/PointCloud2: unorganized (height 1, width = rows), little
# endian, fields packed in the order below without padding, is_dense true. After the last point,
# inside the row padding (row_step = width * point_step + 40; PointCloud2 readers skip row
# padding), a 40-byte trailer identifies the layout and the state:
format: affordance_ros/compact_grid
version: 2
trailer:
  bytes: 40
  struct: "<4sIIIQQQ"      # little endian; python struct notation
  fields:
    - {name: magic, value: AFRC}
    - {name: version, meaning: "layout version: 2. Readers reject any other version, and messages without trailer, with a clear error"}
    - {name: kind, meaning: "which message of this file: 1 pose_grid, 2 pairs, 3 layout, 4 masses, 5 update"}
    - {name: reserved, meaning: "0"}
    - {name: scene, meaning: "id of the pose grid this message belongs to: the first 8 bytes of the BLAKE2b hash of the pose grid's and pairs' data (the same poses give the same id, so an unchanged view does not resend its poses)"}
    - {name: seq, meaning: "state number of masses and updates (wall-clock ns at publication, strictly increasing per publisher and across its restarts); 0 for the other kinds"}
    - {name: base, meaning: "updates: the seq of the state they apply to; 0 for the other kinds"}
header:
  frame_id: "the world frame (the frame of the poses)"
  stamp: "stamp of the /primitives the grids were computed from (all messages of one evaluation share it)"

kinds:
  pose_grid:
    kind: 1
    topic: poses            # (a msg_defs/graph.yaml key) belief_evaluator, reliable + transient local (latched), once per scene
    rows: "every pose sampled in the scene (all primitives, all kinds), in scene order: row = scene pose index"
    fields:
      - {name: x, datatype: float32, meaning: "end-effector position, metres"}
      - {name: y, datatype: float32, meaning: ""}
      - {name: z, datatype: float32, meaning: ""}
      - {name: qx, datatype: float32, meaning: "unit quaternion (x, y, z, w); frame z = approach direction"}
      - {name: qy, datatype: float32, meaning: ""}
      - {name: qz, datatype: float32, meaning: ""}
      - {name: qw, datatype: float32, meaning: ""}
      - {name: primitive_id, datatype: int32, meaning: "primitive the pose was sampled on (/primitives)"}
  pairs:
    kind: 2
    topic: pairs            # belief_evaluator, latched, once per scene
    rows: "the scene's pose pairs for bimanual affordances (Eq. 2)"
    fields:
      - {name: pose_index, datatype: uint32, meaning: "first hand: row of the pose grid"}
      - {name: pose_index2, datatype: uint32, meaning: "second hand: row of the pose grid"}
  layout:
    kind: 3
    topic: layout           # belief_evaluator, latched, with every evaluation
    rows: "runs; the affordance's grid rows are the concatenation of [start, start + count) over the pose grid (unimanual) or over the pairs (bimanual)"
    fields_unimanual:
      - {name: pose_start, datatype: uint32, meaning: "first pose grid row of the run"}
      - {name: pose_count, datatype: uint32, meaning: "rows in the run"}
    fields_bimanual:
      - {name: pair_start, datatype: uint32, meaning: "first pair of the run"}
      - {name: pair_count, datatype: uint32, meaning: "pairs in the run"}
  masses:
    kind: 4
    topics:
      - visual_masses    # (msg_defs/graph.yaml keys) belief_evaluator: visual evidence, latched
      - belief_masses    # evidence_fusion: the joint belief, latched, after every change
    rows: "the affordance's grid rows, in layout order"
    fields:
      - {name: belief, datatype: float32, meaning: "m(a+)"}
      - {name: disbelief, datatype: float32, meaning: "m(a-); m(X) = 1 - belief - disbelief"}
  update:
    kind: 5
    topic: belief_updates   # evidence_fusion: reliable, volatile, keep all
    rows: "the rows that changed from state base to state seq, ascending"
    fields:
      - {name: row, datatype: uint32, meaning: "grid row (layout order)"}
      - {name: belief, datatype: float32, meaning: "new m(a+) of that row"}
      - {name: disbelief, datatype: float32, meaning: "new m(a-)"}

reading:
  # float32 masses: round-to-nearest in [0, 1] errs by at most 2^-25 ~ 3.0e-8 per mass, so
  # belief + disbelief of a valid float64 state can exceed 1 by up to 6e-8 after rounding.
  precision: 3.0e-8          # absolute, per mass (m(X) derived: at most 6e-8)
  sum_tolerance: 1.0e-6      # belief + disbelief <= 1 + this; where it exceeds 1 both are scaled to sum 1, m(X) = 0
  quaternion_tolerance: 1.0e-3   # float32 round trip: norms within this of 1 are renormalized, others rejected
