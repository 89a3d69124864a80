<?xml version="1.0" encoding="UTF-8" ?>
<!--
  earmag discovery-server client profile: the UDP loopback profile, with
  discovery through a Fast DDS discovery server instead of unicast probing.

  Why: with the simple discovery of udp_loopback.xml every participant
  announces itself to every other, which grows with the square of the
  participants (hosts, bridges, apps) and is limited to 32 per domain by
  maxInitialPeersRange. With a discovery server each participant talks to the
  server only; data still flows directly between participants. Start the
  server first (Debian package fastdds-tools):
      fast-discovery-server -i 0 -l 127.0.0.1 -p 11811
  (or `fastdds discovery -i 0 -l 127.0.0.1 -p 11811`), then every earmag process
  with this file: host.profile_file in the config, or the commands' profile option.
  Server 0's GUID prefix is fixed by Fast DDS (44.53.00.5f.45.50.52.4f.53.49.4d.41;
  the third byte is the server id). For another address or port, copy this
  file and change RemoteServer's locator. tests/deploy/discovery_server_test.sh
  runs a gateway, simulated users and a reader through it.

  The UDP loopback profile: every participant on this machine, no multicast.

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
            <discoveryProtocol>CLIENT</discoveryProtocol>
            <discoveryServersList>
              <RemoteServer prefix="44.53.00.5f.45.50.52.4f.53.49.4d.41">
                <metatrafficUnicastLocatorList>
                  <locator>
                    <udpv4>
                      <address>127.0.0.1</address>
                      <port>11811</port>
                    </udpv4>
                  </locator>
                </metatrafficUnicastLocatorList>
              </RemoteServer>
            </discoveryServersList>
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
