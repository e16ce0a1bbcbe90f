# The graph's topic and QoS contract: every QoS profile of the package, and every topic and service
# the affordance nodes use between themselves. The driver's own topics (camera, joints, base, commands)
# are in bridge.yaml, with profiles named here.
#
# affordance_ros/ros_msgs/graph.py READS this file: the nodes, the bag tools and the executor take their
# topic names and QoS from it (the code has no copy).
#
# Names are RELATIVE: they resolve in the node's namespace. With the default namespace "/" they are
# /primitives, /affordances/support/belief, ...; `--ros-args -r __ns:=/robot1` (or run_graph's
# --namespace) moves a whole graph to /robot1/primitives, ... so two robots or two graphs share one DDS
# domain without crosstalk. Only /clock is absolute (one simulated time per domain, as in ROS).
# "{affordance}" stands for an affordance name of config/affordances.yaml.
format: affordance_ros/graph
version: 1

# QoS profiles. history is keep_last unless `history: keep_all` (then depth is unused). A RELIABLE
# publisher also serves BEST_EFFORT subscribers; a TRANSIENT_LOCAL publisher also serves VOLATILE ones.
qos_profiles:
  clock:        {reliability: reliable, durability: volatile, depth: 1}          # only the newest time matters; rclpy's own /clock subscription is best effort, depth 1 (compatible)
  state:        {reliability: reliable, durability: volatile, depth: 10}         # joint states, poses, status: the ROS default
  latest:       {reliability: reliable, durability: volatile, depth: 1}          # camera clouds: newest frame only, no queue of stale 1-4 MB frames builds up
  latched:      {reliability: reliable, durability: transient_local, depth: 1}   # state (primitives, grids, camera_info): late joiners get the last one at once
  command:      {reliability: reliable, durability: volatile, depth: 10}         # commands and requests: none is lost in normal operation
  observations: {reliability: reliable, durability: volatile, history: keep_all} # evidence: no queue overwrites a sample (msg_defs/observation.yaml)
  events:       {reliability: reliable, durability: volatile, depth: 100}        # deep queue where every message counts (tests, benchmarks)

topics:
  primitives:        {name: primitives, type: visualization_msgs/msg/MarkerArray, qos: latched,
                      from: [primitive_extractor], to: [belief_evaluator, evidence_fusion, validation_executor, pilot_console]}
  poses:             {name: affordances/poses, type: sensor_msgs/msg/PointCloud2, qos: latched,
                      from: [belief_evaluator], to: [evidence_fusion, BeliefSubscriber]}       # compact_grid.yaml
  pairs:             {name: affordances/pairs, type: sensor_msgs/msg/PointCloud2, qos: latched,
                      from: [belief_evaluator], to: [evidence_fusion, BeliefSubscriber]}
  layout:            {name: "affordances/{affordance}/layout", type: sensor_msgs/msg/PointCloud2, qos: latched,
                      from: [belief_evaluator], to: [evidence_fusion, BeliefSubscriber]}
  visual:            {name: "affordances/{affordance}/visual", type: sensor_msgs/msg/PointCloud2, qos: latched,
                      from: [belief_evaluator], to: [pilot tools]}                             # belief_grid.yaml, while subscribed
  visual_masses:     {name: "affordances/{affordance}/visual_masses", type: sensor_msgs/msg/PointCloud2, qos: latched,
                      from: [belief_evaluator], to: [evidence_fusion, BeliefSubscriber]}
  belief:            {name: "affordances/{affordance}/belief", type: sensor_msgs/msg/PointCloud2, qos: latched,
                      from: [evidence_fusion], to: [validation_executor, pilot_console, render_beliefs]}
  belief_masses:     {name: "affordances/{affordance}/belief_masses", type: sensor_msgs/msg/PointCloud2, qos: latched,
                      from: [evidence_fusion], to: [BeliefSubscriber]}
  belief_updates:    {name: "affordances/{affordance}/belief_updates", type: sensor_msgs/msg/PointCloud2, qos: observations,
                      from: [evidence_fusion], to: [BeliefSubscriber]}
  observation:       {name: "affordances/{affordance}/observation", type: sensor_msgs/msg/PointCloud2, qos: observations,
                      from: [pilot_console, pilots], to: [evidence_fusion]}                     # observation.yaml
  accepted:          {name: "affordances/{affordance}/accepted", type: sensor_msgs/msg/PointCloud2, qos: observations,
                      from: [evidence_fusion], to: [pilot_console, recorders]}
  validate:          {name: "affordances/{affordance}/validate", type: geometry_msgs/msg/PoseStamped, qos: command,
                      from: [pilot_console, pilots], to: [validation_executor]}
  markers:           {name: affordances/markers, type: visualization_msgs/msg/MarkerArray, qos: latched,
                      from: [evidence_fusion], to: [RViz]}
  fusion_status:     {name: affordances/status, type: diagnostic_msgs/msg/DiagnosticArray, qos: state,
                      from: [evidence_fusion], to: [pilots]}
  validation_status: {name: validation/status, type: diagnostic_msgs/msg/DiagnosticArray, qos: state,
                      from: [validation_executor], to: [pilot_console]}

services:
  observe:           {name: affordances/observe, type: rcl_interfaces/srv/SetParameters,
                      server: evidence_fusion, clients: [validation_executor]}                 # observe_service.yaml
