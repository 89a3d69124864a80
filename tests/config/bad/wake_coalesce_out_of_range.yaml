host:
  profile_file: ../../../deploy/profiles/udp_loopback.xml
  wake_coalesce_us: 200000
plugins:
  - plugin: heading
