<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS defaults for every process of this project (ftc_msgs_py.dds.ensure_local_dds
  points FASTRTPS_DEFAULT_PROFILES_FILE here unless the user set it).

  Two changes from Fast DDS's defaults.

  A participant announces itself every 250 ms instead of every 3 s (leaseAnnouncement;
  the lease itself stays 20 s). A participant that starts learns of those already running
  only from their periodic announcement: a recorder started beside a running launcher
  delivered its first message after 3.47 s with the default and after 0.92-1.35 s with
  500 ms, and each node the launcher starts waited that long (2-3 s per node). The cost
  is about 0.3 % of a core per idle process (0.1 -> 0.5 % at 200 ms, 4 idle nodes,
  2026-12-21).

  A reliable writer announces what it holds every 100 ms instead of every 3 s. A reader acknowledges (or asks for what it missed) only on
  such a heartbeat, so a node that ends, and waits for its readers' acknowledgements
  (ftc_msgs_py.qos.wait_for_acks), waited ~2.9 s for the next one; a starved recorder
  is repaired sooner too. Transports and discovery are not touched here: under
  ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST rmw_fastrtps sets them itself.

  No <thread_settings> either (issue 16): the scheduling of the DDS threads follows each
  node's realtime_priority parameter (0 = normal scheduling), which a fixed profile cannot,
  and the transport reception threads that carry the loop's data (dds.shm.<port>,
  dds.udp.<port>) belong to the transports rmw_fastrtps installs under LOCALHOST, which
  take no XML. ftc_runtime.realtime sets every Fast DDS thread (by name, dds.*, from
  /proc/self/task) to SCHED_FIFO from inside the process once the participant exists, and
  again when the thread count changes (ftc_runtime.runner.run_node).
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <participant profile_name="ftc_participant" is_default_profile="true">
      <rtps>
        <builtin>
          <discovery_config>
            <leaseAnnouncement>
              <sec>0</sec>
              <nanosec>250000000</nanosec>
            </leaseAnnouncement>
          </discovery_config>
        </builtin>
      </rtps>
    </participant>
    <data_writer profile_name="ftc_default_writer" is_default_profile="true">
      <times>
        <heartbeatPeriod>
          <sec>0</sec>
          <nanosec>100000000</nanosec>
        </heartbeatPeriod>
      </times>
    </data_writer>
  </profiles>
</dds>
