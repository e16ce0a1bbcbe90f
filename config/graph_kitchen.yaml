# The node graph of the main demo: ARMAR-III validating prismatic graspability in the
# simulated kitchen. Read by the graph runner (`ros2 run affordance_ros run_graph
# --ros-args -p graph:=config/graph_kitchen.yaml`, or python -m affordance_ros.graph.cli)
# and by launch/affordance_graph.launch.py. Each entry: name (node name), executable
# (as for ros2 run affordance_ros <executable>), parameters.
nodes:
  - name: pybullet_bridge
    executable: pybullet_bridge
    parameters: {robot: armar3, scene: kitchen, real_time_factor: 0.0, camera_rate: 1.0,
                 camera_width: 640, camera_height: 480}
  - name: primitive_extractor
    executable: primitive_extractor
    parameters: {use_sim_time: true, max_frames: 1}
  - name: belief_evaluator
    executable: belief_evaluator
    parameters: {use_sim_time: true}
  - name: evidence_fusion
    executable: evidence_fusion
    parameters: {map_id: kitchen, use_sim_time: true}
  - name: validation_executor
    executable: validation_executor
    parameters: {use_sim_time: true, affordance: g_prismatic, robot: armar3, max_experiments: 20,
                 max_attempts: 6}
