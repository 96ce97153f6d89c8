<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS timing for the nodes of a flight on one machine; fly points its nodes at this file
  (FASTRTPS_DEFAULT_PROFILES_FILE) unless you chose a profile yourself. Only two timings change;
  transports, QoS and everything else stay what rmw_fastrtps sets (docs/NODES.md#middleware).
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="anfitsmc_participant" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <!-- A participant re-announces itself every 0.25 s instead of 3 s: a node started
               after the others is matched within ~0.3 s, not after up to 3 s, because with
               localhost discovery the others answer its initial announcements only at their
               next periodic one. -->
          <leaseAnnouncement><sec>0</sec><nanosec>250000000</nanosec></leaseAnnouncement>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
  <data_writer profile_name="anfitsmc_writer" is_default_profile="true">
    <times>
      <!-- A reliable writer asks for acknowledgements every 50 ms instead of 3 s, so waiting
           until every reader has a flight's last samples (plant_sim, controller) takes
           ~50 ms, not up to 3 s. -->
      <heartbeatPeriod><sec>0</sec><nanosec>50000000</nanosec></heartbeatPeriod>
    </times>
  </data_writer>
</profiles>
