<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS profile for the host whose nodes publish the belief grids (the workstation: belief_evaluator,
  evidence_fusion) when a reader sits behind a slower link (a pilot on WiFi). config/fastdds_udp.xml plus
  paced writers (issue 17; docs/across_machines.md has the numbers).
  * UDPv4 only: no shared-memory transport, as between real machines (two namespaces of one
    machine share /dev/shm, so with config/fastdds.xml their participants would meet in shared
    memory). Discovery is the default: multicast 239.255.0.1 on the subnet (set
    ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET; ROS_STATIC_PEERS where multicast does not pass).
  * Paced writers: every writer publishes asynchronously through a flow controller of
    18750 bytes per 10 ms (15 Mbit/s per participant). Unpaced, the multi-MB belief grids leave at
    memory speed, overflow the queue of a slower link (a pilot on WiFi), and repairs of fragments
    still in flight multiply the traffic: a late pilot on a 20 Mbit/s link received 117 MB for the
    18.6 MB state, paced 35 MB (docs/across_machines.md, with the commands).
    Pace below the slowest link a reader of the big topics sits on. Only on the workstation: the
    pace is per participant and FIFO; a driver's /joint_states must not wait behind camera clouds.
  * maxMessageSize 1472: one UDP datagram = one Ethernet frame. A lost packet then costs one
    fragment, not a 64 KB datagram of 45 IP fragments (which also fill the kernel's reassembly memory).
  * The 50 ms heartbeat of config/fastdds.xml is kept (a lost fragment is repaired after 50 ms).
    Socket buffers: 8 MB asked for; the kernel caps them at net.core.rmem_max / wmem_max.
  Use:  FASTRTPS_DEFAULT_PROFILES_FILE=<this file> RMW_FASTRTPS_PUBLICATION_MODE=AUTO
  (AUTO: the publish mode comes from this file; nodes/common.use_dds_profile keeps a chosen file).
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
      <flow_controller_descriptor_list>
        <flow_controller_descriptor>
          <name>affordance_ros_link</name>
          <scheduler>FIFO</scheduler>
          <max_bytes_per_period>18750</max_bytes_per_period>
          <period_ms>10</period_ms>
        </flow_controller_descriptor>
      </flow_controller_descriptor_list>
    </rtps>
  </participant>
  <data_writer profile_name="affordance_ros_writer_udp" is_default_profile="true">
    <qos>
      <publishMode>
        <kind>ASYNCHRONOUS</kind>
        <flow_controller_name>affordance_ros_link</flow_controller_name>
      </publishMode>
    </qos>
    <times>
      <heartbeatPeriod><sec>0</sec><nanosec>50000000</nanosec></heartbeatPeriod>
    </times>
  </data_writer>
</profiles>
