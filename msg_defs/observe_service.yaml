# The acknowledged observation path: service affordances/observe of evidence_fusion (name in graph.yaml).
# Read by affordance_ros/ros_msgs/observe.py (client: affordance_ros/nodes/observe_client.py).
format: affordance_ros/observe_service
version: 1
service: observe          # a msg_defs/graph.yaml key (affordances/observe, relative to the namespace)
type: rcl_interfaces/srv/SetParameters
# Why this type: custom .srv files cannot be generated here (no rosidl toolchain), so the carrier is a
# standard service. SetParameters is the only one in the installed interfaces whose request carries an
# arbitrary list of named binary payloads (Parameter.value.byte_array_value) and whose response answers
# each entry separately with success and a reason (SetParametersResult.successful, .reason): one request
# can carry several observation messages and gets one verdict per message. Trigger / SetBool carry no
# data; nav_msgs/SetMap (an OccupancyGrid) has no reason string. This is not a parameter service of the
# node (those are /evidence_fusion/set_parameters); `ros2 param` never calls it.
request:
  parameters:                 # one entry per observation message
    name: "<affordance>/<request id>: the affordance (a topic name token) and an id the sender chooses, unique per message (the executor: <node name>-<random hex>-<counter>)"
    value:
      type: 5                 # PARAMETER_BYTE_ARRAY
      byte_array_value: "the CDR serialization (rclpy.serialization.serialize_message) of a sensor_msgs/msg/PointCloud2 in the layout of observation.yaml, as it would be published on /affordances/<affordance>/observation"
response:
  results:                    # one per request entry, same order
    successful: "true: accepted. The observations are in the journal (written and fsync'ed) when the answer is sent, and are fused with the next batch. Also true, and not fused again, when the request id was accepted before (retries are safe)."
    reason: "accepted: what was stored (journal record number); rejected: why, the same text the node logs (bad name or value type, not a PointCloud2, unknown affordance, bad masses or quaternions, wrong number of hands)"
semantics:
  - "A rejection is final: the same data would be rejected again. No answer (timeout, no service) means unknown: resend the same request id."
  - "Without a journal (journal_path '') accepted means queued in memory."
  - "Accepted observations are echoed on /affordances/<affordance>/accepted (observation.yaml layout; reliable, keep all), whichever path they came by."
