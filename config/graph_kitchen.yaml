# The node graph of the main demo: ARMAR-III validating prismatic graspability in the
# simulated kitchen. Read by the graph runner (`ros2 run affordance_ros run_graph
# --ros-args -p graph:=config/graph_kitchen.yaml`, or python -m affordance_ros.graph.cli)
# and by launch/affordance_graph.launch.py. Each entry: name (node name), executable
# (as for ros2 run affordance_ros <executable>), parameters, and host: the machine it runs on
# across machines (`run_graph --host robot` / `host:=robot` start only that machine's nodes;
# docs/across_machines.md). Without --host every node starts here.
nodes:
  - name: pybullet_bridge
    executable: pybullet_bridge
    host: robot
    parameters: {robot: armar3, scene: kitchen, real_time_factor: 0.0, camera_rate: 1.0,
                 camera_width: 640, camera_height: 480}
  - name: primitive_extractor
    executable: primitive_extractor
    host: robot
    parameters: {use_sim_time: true, max_frames: 1}
  - name: belief_evaluator
    executable: belief_evaluator
    host: workstation
    parameters: {use_sim_time: true}
  - name: evidence_fusion
    executable: evidence_fusion
    host: workstation
    parameters: {map_id: kitchen, use_sim_time: true}
  - name: validation_executor
    executable: validation_executor
    host: robot
    parameters: {use_sim_time: true, affordance: g_prismatic, robot: armar3, max_experiments: 20,
                 max_attempts: 6}
