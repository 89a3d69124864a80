host:
  profile_file: ../../../deploy/profiles/udp_loopback.xml
  capacity:
    devices: 0
plugins:
  - plugin: heading
