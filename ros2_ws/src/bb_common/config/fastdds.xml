<?xml version="1.0" encoding="UTF-8"?>
<!--
  balancebot's Fast DDS profile (Fast DDS 2.14, ROS 2 Jazzy's rmw_fastrtps): discovery on one
  machine in a fraction of a second, for the five node processes, the launcher and every ros2
  command. Used by scripts/env.sh, the launcher and the tests through FASTRTPS_DEFAULT_PROFILES_FILE;
  what each setting does, the measured effect and how to switch it off: docs/discovery.md.

  It sets timings only. It does not touch transports, locators or peers: the discovery range
  (ROS_AUTOMATIC_DISCOVERY_RANGE, LOCALHOST by default here) and ROS_STATIC_PEERS keep working as
  rmw_fastrtps applies them on top of this profile. It changes no ROS QoS (history, depth,
  reliability, durability stay the nodes' own, RMW_FASTRTPS_USE_QOS_FROM_XML is not set).
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="balancebot_participant" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <!-- A new participant announces itself 10 times, 50 ms apart (default 5, 100 ms):
               a lost announcement costs 50 ms, not a lease announcement period. -->
          <initialAnnouncements>
            <count>10</count>
            <period><sec>0</sec><nanosec>50000000</nanosec></period>
          </initialAnnouncements>
          <!-- Then every 250 ms (default 3 s): a lost answer to a newcomer is repeated
               within 250 ms instead of 3 s. -->
          <leaseAnnouncement><sec>0</sec><nanosec>250000000</nanosec></leaseAnnouncement>
          <!-- A participant silent for 10 s is gone (default 20 s): 40 announcements. -->
          <leaseDuration><sec>10</sec><nanosec>0</nanosec></leaseDuration>
          <!-- Read only by a client of a discovery server (ROS_DISCOVERY_SERVER, as in
               scripts/bench.py discovery's "server" configuration): ping the server every 20 ms
               until matched (default 450 ms, which delayed a new client's topics by as much). -->
          <clientAnnouncementPeriod><sec>0</sec><nanosec>20000000</nanosec></clientAnnouncementPeriod>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
  <!-- Reliable writers and readers (ros_discovery_info, which carries the node names, and every
       reliable topic): answer at once instead of after 5 to 70 ms, and repair a lost sample
       within 200 ms instead of 3 s. -->
  <data_writer profile_name="balancebot_writer" is_default_profile="true">
    <times>
      <initialHeartbeatDelay><sec>0</sec><nanosec>1000000</nanosec></initialHeartbeatDelay>
      <heartbeatPeriod><sec>0</sec><nanosec>200000000</nanosec></heartbeatPeriod>
      <nackResponseDelay><sec>0</sec><nanosec>1000000</nanosec></nackResponseDelay>
    </times>
  </data_writer>
  <data_reader profile_name="balancebot_reader" is_default_profile="true">
    <times>
      <initialAcknackDelay><sec>0</sec><nanosec>1000000</nanosec></initialAcknackDelay>
      <heartbeatResponseDelay><sec>0</sec><nanosec>1000000</nanosec></heartbeatResponseDelay>
    </times>
  </data_reader>
</profiles>
