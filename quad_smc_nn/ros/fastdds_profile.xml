<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS profile of the quad_smc_nn graph (loaded through FASTRTPS_DEFAULT_PROFILES_FILE;
  quad_smc_nn.ros.dds.graph_env sets it for every process the project starts).

  Only three timings change; every ROS QoS (reliability, history, depth) still comes from the
  nodes. The defaults make a fresh graph wait for the next 3 s announcement before a new
  participant is matched, and a reliable writer waits for its 3 s heartbeat before a reader
  acknowledges (or repairs a lost sample). Measured with quad_bringup run -duration 5:
  8.9 s wall with the defaults, 3.1-3.6 s with this profile (docs/graph.md).
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="quad_smc_nn_participant" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <!-- A new participant announces itself 10 times, 50 ms apart... -->
          <initialAnnouncements>
            <count>10</count>
            <period><sec>0</sec><nanosec>50000000</nanosec></period>
          </initialAnnouncements>
          <!-- ...and every participant re-announces every 0.1 s (default 3 s), so one
               that was up before a newcomer is found by it within 0.1 s. -->
          <leaseAnnouncement><sec>0</sec><nanosec>100000000</nanosec></leaseAnnouncement>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
  <data_writer profile_name="quad_smc_nn_writer" is_default_profile="true">
    <times>
      <!-- A reliable writer asks for acknowledgements every 50 ms (default 3 s): a lost
           sample is repaired within about 50 ms, and a clean stop's wait for the readers'
           acknowledgements ends within about 50 ms. -->
      <heartbeatPeriod><sec>0</sec><nanosec>50000000</nanosec></heartbeatPeriod>
      <!-- A NACK within 10 ms of a sample's send is ignored (default 0 s). With 0, every
           sample sent to each reliable reader armed a timer that expired at once, waking
           the participant's event thread: in a lockstep flight 28,700 wake-ups a second
           over the four nodes (20,200 in the sim alone, 13 per control cycle); with 10 ms
           the timer of a reader stays armed while samples follow; a sample the reader
           lacks is sent again when it asks in its answer to a later heartbeat. -->
      <nackSupressionDuration><sec>0</sec><nanosec>10000000</nanosec></nackSupressionDuration>
    </times>
  </data_writer>
</profiles>
