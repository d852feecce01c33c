<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS profile of the quad_smc_nn graph (loaded through FASTRTPS_DEFAULT_PROFILES_FILE;
  quad_smc_nn.ros.dds.graph_env sets it for every process the project starts).

  Three timings, the writers' resource limit and their heartbeats (periodic only) change;
  every ROS QoS (reliability, history, depth) still comes from the nodes. The defaults make a fresh graph wait for the next 3 s announcement before a new
  participant is matched, and a reliable writer waits for its 3 s heartbeat before a reader
  acknowledges (or repairs a lost sample). Measured with quad_bringup run -duration 5:
  8.9 s wall with the defaults, 3.1-3.6 s with this profile (docs/graph.md).
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="quad_smc_nn_participant" is_default_profile="true">
    <rtps>
      <!-- User traffic to this participant over UDP on loopback only, never shared memory
           (docs/graph.md, "Observers"): a reader whose process is frozen (SIGSTOP, Ctrl-Z, a
           debugger) made writers that reached it through Fast DDS's shared-memory transport
           hang about 1 s at a time in the port's timed interprocess locks and zombie check
           (a native stack of the sim: SharedMemManager::Port::try_push, Port::is_zombie,
           open_or_create_and_lock_named_mutex), and afterwards the writers pushed into a
           regenerated port the thawed reader never read. Over UDP a frozen reader's socket
           fills, the kernel drops the rest, and the writer never waits. rmw_fastrtps builds
           the shared-memory transport itself under ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST;
           a participant without a shared-memory locator is simply never sent to that way.
           (Discovery traffic goes to the unicast locator rmw sets for LOCALHOST, UDP.) -->
      <defaultUnicastLocatorList>
        <locator>
          <udpv4>
            <address>127.0.0.1</address>
          </udpv4>
        </locator>
      </defaultUnicastLocatorList>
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
    <!-- A keep-all writer holds up to 40,000 samples its readers have not acknowledged
         (default 5,000) before a publish waits and then fails; lockstep's sim lets its readers
         catch up every 10,000 samples (ObserverGate), so no writer of the graph gets there, and
         the gate costs one acknowledgement round (about 40 ms) per 40 s of sim time instead of
         per 10 s. Realtime writers keep the last graph.writer_history seconds (at most 20,000
         samples), under this limit. Measured: 30,000 samples of 700 B through a keep-all
         writer grew its process by 12.6 MB, 6.7 MB with the default limit. -->
    <qos>
      <!-- No heartbeat piggybacked on the data or on its repairs: only the periodic one
           (below). A foreign reader that asks for reliable keep-all and never reads (its
           node never spun) NACKs every sample it could not take; each repair sent it came
           with a heartbeat, which it answered with the same NACK 5 ms later, a repair loop
           of its own (the sim's asynchronous sender thread at 42 % of a core, its publishes
           waiting for the writer's lock). Measured, a realtime 20 s flight beside such a
           reader (benchmarks/bench_observers.py's): the sim's CPU 15.3 s with piggybacking,
           6.2 s without it (6.3 s unobserved), state-to-command latency p99 19.2 ms and
           2.5 ms. A longer periodic heartbeat (0.25 s, 1 s) had changed nothing. -->
      <disable_heartbeat_piggyback>true</disable_heartbeat_piggyback>
    </qos>
    <topic>
      <resourceLimitsQos>
        <max_samples>40000</max_samples>
        <max_instances>1</max_instances>
        <max_samples_per_instance>40000</max_samples_per_instance>
        <allocated_samples>100</allocated_samples>
      </resourceLimitsQos>
    </topic>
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
           lacks is sent again when it asks in its answer to a later heartbeat. Not longer:
           a reliable reader delivers in order, so a sample lost on the way holds back the
           newer ones until it is repaired (with 250 ms a realtime controller frozen for 0.3 s
           left the sim without a command beyond its 0.5 s timeout: test_frozen_nodes.py). -->
      <nackSupressionDuration><sec>0</sec><nanosec>10000000</nanosec></nackSupressionDuration>
    </times>
  </data_writer>
</profiles>
