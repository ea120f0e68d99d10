<?xml version="1.0" encoding="UTF-8"?>
<!--
  fes_sim's default Fast DDS profile: loopback only.

  Participants talk over shared memory and over UDPv4 on 127.0.0.1 only;
  the built-in transports (UDPv4 on every interface, multicast discovery)
  are off. scripts/env.sh and test/conftest.py point
  FASTRTPS_DEFAULT_PROFILES_FILE here. Reaching other hosts is an explicit
  opt-in: set FASTRTPS_DEFAULT_PROFILES_FILE and ROS_AUTOMATIC_DISCOVERY_RANGE
  yourself before sourcing scripts/env.sh.
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>fes_sim_shm</transport_id>
        <type>SHM</type>
      </transport_descriptor>
      <transport_descriptor>
        <transport_id>fes_sim_udp_loopback</transport_id>
        <type>UDPv4</type>
        <interfaceWhiteList>
          <address>127.0.0.1</address>
        </interfaceWhiteList>
      </transport_descriptor>
    </transport_descriptors>

    <participant profile_name="fes_sim_loopback_only" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>fes_sim_shm</transport_id>
          <transport_id>fes_sim_udp_loopback</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>
    <!--
      Writers whose last messages no lockstep step waits for: a run's nodes
      exit right after them (the muscles' final guard report, the run's final
      state, the last /tf), so these get a 50 ms heartbeat instead of Fast
      DDS's 3 s. A reader then acknowledges, or asks again for, what it
      missed within the participants' end-of-run wait (FLUSH_WAIT_S in
      fes_sim/ros/participant.py). rmw_fastrtps applies the data_writer profile
      named after a publisher's topic; a namespaced run (__ns:=/sim1) keeps
      the default heartbeat. Only these writers: a short heartbeat on every
      writer slows discovery under load.
    -->
    <data_writer profile_name="/diagnostics">
      <times><heartbeatPeriod><sec>0</sec><nanosec>50000000</nanosec></heartbeatPeriod></times>
    </data_writer>
    <data_writer profile_name="/fes/run_state">
      <times><heartbeatPeriod><sec>0</sec><nanosec>50000000</nanosec></heartbeatPeriod></times>
    </data_writer>
    <data_writer profile_name="/tf">
      <times><heartbeatPeriod><sec>0</sec><nanosec>50000000</nanosec></heartbeatPeriod></times>
    </data_writer>
  </profiles>
</dds>
