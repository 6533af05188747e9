<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS (2.x, ROS 2 Jazzy's rmw_fastrtps) profile for the graph: reliable writers send a
     heartbeat every 100 ms instead of every 3 s, so a reader that missed samples (a stalled
     process, a late joiner asking for transient-local history) is repaired within a control
     step or so, not after 3 s. `wfc` sets FASTRTPS_DEFAULT_PROFILES_FILE to this file unless
     one is set; the launch file does the same. -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <data_writer profile_name="wfc_ros_writer" is_default_profile="true">
      <times>
        <heartbeatPeriod><sec>0</sec><nanosec>100000000</nanosec></heartbeatPeriod>
      </times>
    </data_writer>
  </profiles>
</dds>
