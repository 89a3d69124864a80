host:
  profile_file: ../../../deploy/profiles/udp_loopback.xml
  remap: { heading: "/" }
plugins:
  - plugin: heading
