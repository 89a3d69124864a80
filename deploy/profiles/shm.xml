<?xml version="1.0" encoding="UTF-8" ?>
<!--
  earmag shared-memory profile: the fast path between processes on one gateway.

  Data goes through shared memory; discovery still runs over UDP loopback with
  unicast initial peers (no multicast here). The segment and the port queue are
  enlarged because Fast DDS's defaults (512 KiB segment, 512-entry queue) drop
  bursts when a recording is replayed as fast as possible or many devices
  publish batches at once.

  Use with `host.profile_file: profiles/shm.xml` (profile name "earmag").
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>earmag_shm</transport_id>
        <type>SHM</type>
        <segment_size>16777216</segment_size>
        <port_queue_capacity>4096</port_queue_capacity>
        <healthy_check_timeout_ms>1000</healthy_check_timeout_ms>
      </transport_descriptor>
      <transport_descriptor>
        <transport_id>earmag_udp_loopback</transport_id>
        <type>UDPv4</type>
        <interfaceWhiteList>
          <address>127.0.0.1</address>
        </interfaceWhiteList>
        <maxInitialPeersRange>32</maxInitialPeersRange>
      </transport_descriptor>
    </transport_descriptors>

    <participant profile_name="earmag">
      <rtps>
        <userTransports>
          <transport_id>earmag_shm</transport_id>
          <transport_id>earmag_udp_loopback</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
        <builtin>
          <!-- Announce every second (Fast DDS default: 3 s) so a short-lived
               tool such as `earmag status` or `earmag echo` discovers running
               hosts within about a second; a participant that vanishes
               without saying goodbye is dropped after 10 s. -->
          <discovery_config>
            <leaseDuration>
              <sec>10</sec>
            </leaseDuration>
            <leaseAnnouncement>
              <sec>1</sec>
            </leaseAnnouncement>
          </discovery_config>
          <initialPeersList>
            <locator>
              <udpv4>
                <address>127.0.0.1</address>
              </udpv4>
            </locator>
          </initialPeersList>
        </builtin>
      </rtps>
    </participant>
  </profiles>
</dds>
