host:
  profile_file: ../../../deploy/profiles/udp_loopback.xml
  ownership_strength: 0
plugins:
  - plugin: heading
