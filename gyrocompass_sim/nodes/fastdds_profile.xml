<?xml version="1.0" encoding="UTF-8"?>
<!-- Default Fast DDS writer profile of the gyrocompass_sim nodes: a 10 ms heartbeat, so that
     reliable subscribers acknowledge within milliseconds and the node, which waits for those
     acknowledgements when it runs faster than real time, is paced by its subscribers rather
     than by the 3 s default heartbeat. Used only when FASTRTPS_DEFAULT_PROFILES_FILE is unset. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <data_writer profile_name="gyrocompass_sim_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod><sec>0</sec><nanosec>10000000</nanosec></heartbeatPeriod>
    </times>
  </data_writer>
</profiles>
