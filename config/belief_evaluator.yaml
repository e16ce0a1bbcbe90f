# Parameters of the belief_evaluator node (ros2 run affordance_ros belief_evaluator --ros-args --params-file config/belief_evaluator.yaml).
# Descriptions: `ros2 run affordance_ros belief_evaluator --help`. Defaults match the code (a test checks).
belief_evaluator:
  ros__parameters:
    hierarchy_file: ''                        # affordance hierarchy YAML; empty = the package's config/affordances.yaml
    affordances: ['']                         # affordances to publish (their rule operands are added); [''] = all
    spacing: 0.025                            # distance between sampled end-effector positions, metres
    orientations: 16                          # sampled orientations per position (about the approach axis)
    eta: 0.5                                  # certainty of visual evidence in [0, 1]; 1 - eta becomes uncertainty
    frame_id: ''                              # frame of the published grids; empty = the frame of /primitives
    warm_up: true                             # evaluate a small synthetic scene at start, so the first real one runs warm
    reuse_identical: true                     # primitives identical to the previous ones: grids reused, re-published
    autostart: true                           # configure and activate at start; false: wait for lifecycle transitions (run_graph, launch)
