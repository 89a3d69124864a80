<?xml version="1.0" encoding="UTF-8" ?>
<!--
  earmag UDP loopback profile: every participant on this machine, no multicast.

  Multicast is not available on the gateways and CI machines earmag runs on, so
  discovery uses unicast initial peers on 127.0.0.1. Fast DDS then probes the
  metatraffic unicast ports of participant ids 0..maxInitialPeersRange-1 on the
  domain (7400 + 250*domain + 10 + 2*id), so up to 32 earmag processes (hosts,
  recorders, echo, tests) find each other per domain. The transport is
  restricted to the loopback interface: nothing leaves the machine.

  Loaded explicitly by `earmag run` (host.profile_file) and the other commands
  (the profile option); earmag never reads an implicit DEFAULT_FASTRTPS_PROFILES.xml.
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>earmag_udp_loopback</transport_id>
        <type>UDPv4</type>
        <interfaceWhiteList>
          <address>127.0.0.1</address>
        </interfaceWhiteList>
        <maxInitialPeersRange>32</maxInitialPeersRange>
        <!-- Batches of many devices: room for bursts. -->
        <sendBufferSize>1048576</sendBufferSize>
        <receiveBufferSize>4194304</receiveBufferSize>
      </transport_descriptor>
    </transport_descriptors>

    <participant profile_name="earmag">
      <rtps>
        <userTransports>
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
          <metatrafficUnicastLocatorList>
            <locator>
              <udpv4>
                <address>127.0.0.1</address>
              </udpv4>
            </locator>
          </metatrafficUnicastLocatorList>
          <initialPeersList>
            <locator>
              <udpv4>
                <address>127.0.0.1</address>
              </udpv4>
            </locator>
          </initialPeersList>
        </builtin>
        <defaultUnicastLocatorList>
          <locator>
            <udpv4>
              <address>127.0.0.1</address>
            </udpv4>
          </locator>
        </defaultUnicastLocatorList>
      </rtps>
    </participant>
  </profiles>
</dds>
