host:
  profile_file: ../../../deploy/profiles/udp_loopback.xml
  capacity:
    device: 200
plugins:
  - plugin: heading
