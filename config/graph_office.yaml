# A real Kinect v1 cloud (test/data/real/office1.pcd) through perception, detection and fusion:
#   python -m affordance_ros.graph.cli config/graph_office.yaml        (from the repository root; Ctrl-C stops it)
# pcd_publisher plays the cloud in the camera's optical frame with the camera pose that makes the office floor
# the world's z = 0 (1.35 m up, rolled and pitched as the floor normal in the camera frame says:
# python -m affordance_ros.perception.real_clouds --level-pose office1.pcd). See docs/perception.md.
nodes:
  - name: pcd_publisher
    executable: pcd_publisher
    parameters: {path: test/data/real/office1.pcd, rate: 0.5, loop: true, camera_position: [0.0, 0.0, 1.35],
                 camera_orientation: [-0.4779, 0.5180, -0.4811, 0.5214]}
  - name: primitive_extractor
    executable: primitive_extractor
    param_files: [config/sensor_kinect_v1.yaml]
    parameters: {max_frames: 1}
  - name: belief_evaluator
    executable: belief_evaluator
    parameters: {affordances: [support, lean], spacing: 0.05, orientations: 8}
  - name: evidence_fusion
    executable: evidence_fusion
    parameters: {map_id: office, affordances: [support, lean]}
