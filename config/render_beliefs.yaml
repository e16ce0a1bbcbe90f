# Parameters of the render_beliefs command (ros2 run affordance_ros render_beliefs --ros-args --params-file config/render_beliefs.yaml).
# Descriptions: `ros2 run affordance_ros render_beliefs --help`. Defaults match the code (a test checks).
render_beliefs:
  ros__parameters:
    affordances: ['']                         # affordances to render; [''] = every unimanual affordance of the hierarchy
    hierarchy_file: ''                        # affordance hierarchy YAML; empty = the package's config/affordances.yaml
    source: belief                            # which grids: belief (joint, from evidence_fusion) or visual (from belief_evaluator)
    output_dir: results/beliefs               # where the PNG files go (created if missing)
    prefix: ''                                # file name prefix, e.g. a step label
    timeout: 15.0                             # seconds to wait for the grids
    context_topic: camera/points             # a PointCloud2 drawn in grey behind the beliefs; empty = none
    max_points: 30000                         # points drawn per image (subsampled)
