host:
  profile_file: ../../../deploy/profiles/udp_loopback.xml
  lease_s: 0.1
plugins:
  - plugin: heading
