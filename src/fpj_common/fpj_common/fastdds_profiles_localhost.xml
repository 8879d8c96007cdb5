<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS participant defaults of every fpj process when the user asked for localhost discovery
  (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, no ROS_STATIC_PEERS, no profile file of their own).
  fpj_common.dds.use_fpj_dds_profiles then loads this file and sets the range to SYSTEM_DEFAULT
  for the process: rmw_fastrtps_cpp's own LOCALHOST mode appends an unrestricted UDPv4 transport
  (send sockets on 0.0.0.0 and every interface) that no profile can remove. This profile gives
  what that mode intends, on the loopback interface only (docs/design.md, "DDS on one machine"):

  - transport: UDPv4 restricted to 127.0.0.1 (interfaceWhiteList), able to reach 32
    participants per host by initial peers (rmw_fastrtps' LOCALHOST value); no shared memory:
    a process that restarts after a SIGKILL can match and then receive nothing over Fast DDS's
    shared-memory transport (the dead process's port; Fast DDS issues #5053, #2811, PR #4728;
    seen with a restarted weld_recorder, docs/safety.md), which UDP does not have;
  - discovery: unicast to the initial peer 127.0.0.1 (all participant ports of the domain), a
    unicast metatraffic locator on 127.0.0.1 (so no multicast locator is created);
  - the same 3 s lease as fastdds_profiles.xml (a killed participant leaves within 3 s; Fast DDS
    issue #5469).
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>fpj_udp_loopback</transport_id>
      <type>UDPv4</type>
      <maxInitialPeersRange>32</maxInitialPeersRange>
      <interfaceWhiteList>
        <address>127.0.0.1</address>
      </interfaceWhiteList>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="fpj_participant_localhost" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>fpj_udp_loopback</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
      <builtin>
        <discovery_config>
          <leaseDuration>
            <sec>3</sec>
            <nanosec>0</nanosec>
          </leaseDuration>
          <leaseAnnouncement>
            <sec>0</sec>
            <nanosec>500000000</nanosec>
          </leaseAnnouncement>
        </discovery_config>
        <initialPeersList>
          <locator>
            <udpv4>
              <address>127.0.0.1</address>
            </udpv4>
          </locator>
        </initialPeersList>
        <metatrafficUnicastLocatorList>
          <locator>
            <udpv4>
              <address>127.0.0.1</address>
            </udpv4>
          </locator>
        </metatrafficUnicastLocatorList>
      </builtin>
    </rtps>
  </participant>
</profiles>
