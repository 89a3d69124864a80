host:
  profile_file: ../../../deploy/profiles/udp_loopback.xml
  capacity: 200
plugins:
  - plugin: heading
