<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS defaults for every process of this project (ftc_msgs_py.dds.ensure_local_dds
  points FASTRTPS_DEFAULT_PROFILES_FILE here unless the user set it).

  One change from Fast DDS's defaults: a reliable writer announces what it holds every
  100 ms instead of every 3 s. A reader acknowledges (or asks for what it missed) only on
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
