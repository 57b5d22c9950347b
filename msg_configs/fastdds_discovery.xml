<?xml version="1.0" encoding="UTF-8"?>
<!--
  The Fast DDS participant defaults of mr_halfcar_ros's processes (nodes/process.py,
  discovery_profile_default; docs/ros_platform.md "Discovery"): applied only when no profile
  file is named already (FASTRTPS_DEFAULT_PROFILES_FILE / FASTDDS_DEFAULT_PROFILES_FILE unset)
  and the RMW is Fast DDS. A DEFAULT_FASTRTPS_PROFILES.xml in the working directory is still
  read after this file, and its default participant profile wins. Everything not named here
  keeps Fast DDS's default, and ROS_AUTOMATIC_DISCOVERY_RANGE still applies on top of it.

  leaseAnnouncement: the period of a participant's own announcement (SPDP DATA(p)), Fast DDS's
  default 3 s. A participant that joins a running graph here often misses the running
  participants' reply to its first announcement and only learns of them at their next periodic
  one: a controller started beside a running plant then waited 0.3-2.5 s more for its first
  sample in 4 of 8 starts. At 0.5 s that wait is at most half a second. The lease (how long a
  silent participant is kept, 20 s) is unchanged.
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <participant profile_name="mr_halfcar_ros" is_default_profile="true">
      <rtps>
        <builtin>
          <discovery_config>
            <leaseAnnouncement>
              <sec>0</sec>
              <nanosec>500000000</nanosec>
            </leaseAnnouncement>
          </discovery_config>
        </builtin>
      </rtps>
    </participant>
  </profiles>
</dds>
