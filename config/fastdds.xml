<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS (2.x, ROS 2 Jazzy's rmw_fastrtps) profile for the graph. `wfc` and every node set
     FASTRTPS_DEFAULT_PROFILES_FILE to this file unless one is set (wfc_ros.ros.dds_env).
     - Participants announce themselves 10 times 20 ms apart at start, then every 0.5 s (not
       5 x 100 ms, then 3 s): a restarted node is discovered, and discovers the graph, in a
       few hundred milliseconds rather than up to about 2 s. A participant not heard of for
       5 s (not 20 s) is dropped: a killed node's writers stop counting (a restarted MPC is
       otherwise a "second writer" on every P_ref topic for 20 s); 5 s, not less, so that a
       process starved of CPU on a loaded machine is not dropped by its peers.
     - Reliable writers send a heartbeat every 100 ms (not 3 s): a reader that missed samples
       (a stalled process, a late joiner asking for transient-local history) is repaired
       within about a control step.
     - Shared memory between the graph's processes, with a port queue of 4096 messages (not
       512) and a port health check of 50 ms (not 1 s); UDPv4 beside it (discovery, other
       hosts). The graph stops and kills its own processes (wfc up's
       restarts, wfc chaos): with the defaults the plant once waited 2.4 s while the MPC was
       SIGSTOPped, and once 3 s after a kill. Suspected: the stopped reader's port fills (10 Hz
       data and every writer's 100 ms heartbeat) and the writer waits on the port's health
       check. UDP alone did not stall, but its copies cost the 150-turbine loop its latency
       goal on two cores (end-to-end p99 25-60 ms against 18-20 ms; docs/performance.md).
     - Fast DDS's own warnings and errors go to stderr (StdoutErrConsumer), not stdout, which
       carries a command's answer (`wfc lifecycle mpc get` prints "active"): a stale
       shared-memory port lock once put an RTPS_TRANSPORT_SHM error before it. -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <log>
    <use_default>FALSE</use_default>
    <consumer>
      <class>StdoutErrConsumer</class>
      <property><name>stderr_threshold</name><value>Log::Kind::Warning</value></property>
    </consumer>
  </log>
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>wfc_shm</transport_id>
        <type>SHM</type>
        <port_queue_capacity>4096</port_queue_capacity>
        <healthy_check_timeout_ms>50</healthy_check_timeout_ms>
      </transport_descriptor>
      <transport_descriptor>
        <transport_id>wfc_udp</transport_id>
        <type>UDPv4</type>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="wfc_ros_participant" is_default_profile="true">
      <rtps>
        <useBuiltinTransports>false</useBuiltinTransports>
        <userTransports><transport_id>wfc_shm</transport_id><transport_id>wfc_udp</transport_id></userTransports>
        <builtin>
          <discovery_config>
            <leaseDuration><sec>5</sec><nanosec>0</nanosec></leaseDuration>
            <leaseAnnouncement><sec>0</sec><nanosec>500000000</nanosec></leaseAnnouncement>
            <initialAnnouncements>
              <count>10</count>
              <period><sec>0</sec><nanosec>20000000</nanosec></period>
            </initialAnnouncements>
          </discovery_config>
        </builtin>
      </rtps>
    </participant>
    <data_writer profile_name="wfc_ros_writer" is_default_profile="true">
      <times>
        <heartbeatPeriod><sec>0</sec><nanosec>100000000</nanosec></heartbeatPeriod>
      </times>
    </data_writer>
  </profiles>
</dds>
