host:
  profile_file: ../../../deploy/profiles/udp_loopback.xml
plugins:
  - plugin: heading
    params:
      estimate_mag_latency: true
      gravity_tau: 0.5
