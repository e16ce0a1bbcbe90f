# ARMAR-4 validating supportability on the stepping scene (see graph_kitchen.yaml for the format).
nodes:
  - name: pybullet_bridge
    executable: pybullet_bridge
    parameters: {robot: armar4, scene: stepping, real_time_factor: 0.0, camera_rate: 2.0,
                 camera_width: 320, camera_height: 240, camera_exclude_robot: true}
  - name: primitive_extractor
    executable: primitive_extractor
    parameters: {use_sim_time: true, max_frames: 1}
  - name: belief_evaluator
    executable: belief_evaluator
    parameters: {use_sim_time: true, affordances: [support]}
  - name: evidence_fusion
    executable: evidence_fusion
    parameters: {map_id: stepping, use_sim_time: true, affordances: [support]}
  - name: validation_executor
    executable: validation_executor
    parameters: {use_sim_time: true, affordance: support, robot: armar4, max_experiments: 12,
                 base_tolerance: [0.004, 0.01]}
