<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS profile for nodes on different hosts (issue 17; docs/across_machines.md has the numbers).
  * UDPv4 only: no shared-memory transport, as between real machines (two namespaces of one
    machine share /dev/shm, so with config/fastdds.xml their participants would meet in shared
    memory). Discovery is the default: multicast 239.255.0.1 on the subnet (set
    ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET; ROS_STATIC_PEERS where multicast does not pass).
  * maxMessageSize 1472: one UDP datagram = one Ethernet frame. A lost packet then costs one
    fragment, not a 64 KB datagram of 45 IP fragments (which also fill the kernel's reassembly memory).
  * The 50 ms heartbeat of config/fastdds.xml is kept (a lost fragment is repaired after 50 ms).
    Socket buffers: 8 MB asked for; the kernel caps them at net.core.rmem_max / wmem_max.
  * Writers publish unpaced. The host that publishes the belief grids to a pilot on a slower
    link (the workstation) uses config/fastdds_udp_paced.xml instead.
  Use:  FASTRTPS_DEFAULT_PROFILES_FILE=<this file>  (nodes/common.use_dds_profile keeps a chosen file).
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>affordance_ros_udp_only</transport_id>
      <type>UDPv4</type>
      <sendBufferSize>8388608</sendBufferSize>
      <receiveBufferSize>8388608</receiveBufferSize>
      <maxMessageSize>1472</maxMessageSize>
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
