<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS profile of the affordance_ros nodes (issue 14; docs/graph.md).
  nodes/common.run() points FASTRTPS_DEFAULT_PROFILES_FILE here unless it is already set.
  Why: a belief grid is several MB, sent as hundreds of fragments. With the defaults (0.5 MB
  shared-memory segment per participant, heartbeat every 3 s) fragments that do not fit the
  receiver's segment are lost and repaired only at the writer's next heartbeat, so 18.7 MB of
  compact grids arrived 3.1 s after a 27 ms publish (measured, one publisher, one subscriber).
  A 64 MB segment (memory of /dev/shm, mapped on use) keeps them; a 50 ms heartbeat bounds the
  repair time for readers that still use the default segment (e.g. a pilot without this file).
  Measured with both: 45-76 ms for the same 18.7 MB. ROS QoS (reliability, durability, history)
  still comes from the code; this file sets only transports and writer timing.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>affordance_ros_shm</transport_id>
      <type>SHM</type>
      <segment_size>67108864</segment_size>
    </transport_descriptor>
    <transport_descriptor>
      <transport_id>affordance_ros_udp</transport_id>
      <type>UDPv4</type>
      <sendBufferSize>8388608</sendBufferSize>
      <receiveBufferSize>8388608</receiveBufferSize>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="affordance_ros_participant" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>affordance_ros_shm</transport_id>
        <transport_id>affordance_ros_udp</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
  <data_writer profile_name="affordance_ros_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod><sec>0</sec><nanosec>50000000</nanosec></heartbeatPeriod>
    </times>
  </data_writer>
</profiles>
