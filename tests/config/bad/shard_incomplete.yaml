host:
  profile_file: ../../../deploy/profiles/udp_loopback.xml
  shard: { count: 3 }
plugins:
  - plugin: heading
