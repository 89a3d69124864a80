host:
  profile_file: ../../../deploy/profiles/udp_loopback.xml
plugins:
  - plugin: heading
    params: { gravity_time_constant_s: 0.5
