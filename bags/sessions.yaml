# Recorded sessions in bags/ and the node parameters they were recorded with (the CI
# replay test, test/test_bag_replay.py, starts the nodes with these). The commands that
# made them are in bags/README.md.
kitchen_armar3:
  affordance: g_prismatic
  primitive_extractor: {max_frames: 1, start_time: 10.0}
  belief_evaluator: {affordances: [g_prismatic]}
  evidence_fusion: {affordances: [g_prismatic]}
stepping_armar4:
  affordance: support
  primitive_extractor: {max_frames: 1, start_time: 10.0}
  belief_evaluator: {affordances: [support], spacing: 0.05, orientations: 8}
  evidence_fusion: {affordances: [support]}
