<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS profile of the mecanum suite (docs/reliability.md, "Fast DDS profile").

  Only the reliability timing of every DataWriter and DataReader is changed; QoS (reliability,
  history, durability) still comes from the interface contract, mecanum_description/interfaces.py,
  and no participant or transport setting is touched (FASTDDS_BUILTIN_TRANSPORTS still applies).

  Fast DDS's defaults: a writer announces what it has (heartbeat) every 3 s, so a reliable sample
  lost on a lossy link, when no later sample's heartbeat piggy-backs it, waits up to 3 s for its
  resend while every later sample of that writer is held back. Here: a heartbeat every 50 ms,
  and both ends answer at once (5 ms) instead of after their default 5 ms / 70 ms.

  Loaded when FASTRTPS_DEFAULT_PROFILES_FILE names it: the launch files, the runner and every
  console script of the suite set it to this file unless the user set it already.
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <data_writer profile_name="mecanum_default_writer" is_default_profile="true">
      <times>
        <initialHeartbeatDelay><sec>0</sec><nanosec>5000000</nanosec></initialHeartbeatDelay>
        <heartbeatPeriod><sec>0</sec><nanosec>50000000</nanosec></heartbeatPeriod>
        <nackResponseDelay><sec>0</sec><nanosec>5000000</nanosec></nackResponseDelay>
        <nackSupressionDuration><sec>0</sec><nanosec>0</nanosec></nackSupressionDuration>
      </times>
    </data_writer>
    <data_reader profile_name="mecanum_default_reader" is_default_profile="true">
      <times>
        <initialAcknackDelay><sec>0</sec><nanosec>5000000</nanosec></initialAcknackDelay>
        <heartbeatResponseDelay><sec>0</sec><nanosec>5000000</nanosec></heartbeatResponseDelay>
      </times>
    </data_reader>
  </profiles>
</dds>
