<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS participant defaults of every fpj process (fpj_common.dds.use_fpj_dds_profiles sets
  FASTRTPS_DEFAULT_PROFILES_FILE to this file unless one was chosen). Only discovery timing
  differs from Fast DDS's defaults:

  A participant that dies without saying goodbye (SIGKILL, power loss) stays matched until its
  lease expires, 20 s by default. While it does, reliable writers keep its stale readers, and a
  reader in a restarted process may receive nothing from those writers (seen with a restarted
  weld_recorder: whole topics missing from the next weld's bag; Fast DDS issue #5469). A 3 s
  lease, announced every 0.5 s, bounds that window to 3 s and still tolerates five missed
  announcements of a busy participant. ROS QoS of the topics is unchanged.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="fpj_participant" is_default_profile="true">
    <rtps>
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
      </builtin>
    </rtps>
  </participant>
</profiles>
