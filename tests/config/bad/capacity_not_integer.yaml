host:
  profile_file: ../../../deploy/profiles/udp_loopback.xml
  capacity:
    devices: 64
    users: many
plugins:
  - plugin: heading
