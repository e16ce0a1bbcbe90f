# Parameters of the lifecycle_manager node (ros2 run affordance_ros lifecycle_manager --ros-args --params-file config/lifecycle_manager.yaml).
# Descriptions: `ros2 run affordance_ros lifecycle_manager --help`. Defaults match the code (a test checks).
# run_graph and the launch file start one with node_names set to the graph's managed nodes.
lifecycle_manager:
  ros__parameters:
    node_names: ['']                          # managed nodes to bring up, upstream first (relative names resolve in this namespace)
    transition_timeout: 180.0                 # seconds a node may take for one transition (configure includes model warm-up)
    service_timeout: 120.0                    # seconds to wait for a node's lifecycle services to appear (process start-up)
    state_poll: 2.0                           # seconds between get_state calls while a transition's answer is missing
