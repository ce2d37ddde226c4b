<?xml version="1.0" encoding="UTF-8"?>
<!-- The project's Fast DDS profile (utm_auv_common/dds.py applies it to every process of
     ours unless FASTRTPS_DEFAULT_PROFILES_FILE / FASTDDS_DEFAULT_PROFILES_FILE is already
     set). Only timing: ROS QoS (history, reliability, durability) still comes from the
     code (RMW_FASTRTPS_USE_QOS_FROM_XML unset).
     A RELIABLE writer announces what it has every 100 ms (Fast DDS default: 3 s), and
     readers and writers answer a heartbeat or a NACK within 5 ms: a sample lost on the
     way (a full socket or shared-memory queue on a loaded machine, a lossy link) is
     repaired in about 0.1 s instead of about 3 s, during which a reliable reader holds
     back every later sample of that topic (benchmarks/bench_link.py: 20 % packet loss,
     p99 latency 0.52 s instead of 8.2 s). -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <data_writer profile_name="utm_auv_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod><sec>0</sec><nanosec>100000000</nanosec></heartbeatPeriod>
      <nackResponseDelay><sec>0</sec><nanosec>5000000</nanosec></nackResponseDelay>
    </times>
  </data_writer>
  <data_reader profile_name="utm_auv_reader" is_default_profile="true">
    <times>
      <heartbeatResponseDelay><sec>0</sec><nanosec>5000000</nanosec></heartbeatResponseDelay>
    </times>
  </data_reader>
</profiles>
