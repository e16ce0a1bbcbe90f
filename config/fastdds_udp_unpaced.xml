<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS profile for nodes on different hosts, WITHOUT pacing: the comparison of docs/across_machines.md
  (a late pilot on a 20 Mbit/s link never completes with it). Use config/fastdds_udp.xml instead.
  UDPv4 only: no shared-memory transport, as between real machines (two namespaces of one
  machine share /dev/shm, so with config/fastdds.xml their participants would still meet in
  shared memory). Discovery stays the default (multicast 239.255.0.1 on the subnet; set
  ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET, or ROS_STATIC_PEERS where multicast does not pass).
  The 50 ms heartbeat of config/fastdds.xml is kept: a lost fragment of a multi-MB belief grid is
  repaired after 50 ms instead of Fast DDS's default 3 s. Socket buffers: 8 MB asked for; the
  kernel caps them at net.core.rmem_max / wmem_max (raise those on a real robot, e.g. 16 MB).
  Use:  FASTRTPS_DEFAULT_PROFILES_FILE=<this file>  (nodes/common.use_dds_profile keeps it).
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>affordance_ros_udp_only</transport_id>
      <type>UDPv4</type>
      <sendBufferSize>8388608</sendBufferSize>
      <receiveBufferSize>8388608</receiveBufferSize>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="affordance_ros_participant_udp" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>affordance_ros_udp_only</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
  <data_writer profile_name="affordance_ros_writer_udp" is_default_profile="true">
    <times>
      <heartbeatPeriod><sec>0</sec><nanosec>50000000</nanosec></heartbeatPeriod>
    </times>
  </data_writer>
</profiles>
