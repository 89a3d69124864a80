host:
  profile_file: ../../../deploy/profiles/udp_loopback.xml
  shard: { index: 2, count: 2 }
plugins:
  - plugin: heading
