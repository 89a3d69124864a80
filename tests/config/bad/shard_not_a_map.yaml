host:
  profile_file: ../../../deploy/profiles/udp_loopback.xml
  shard: 2
plugins:
  - plugin: heading
