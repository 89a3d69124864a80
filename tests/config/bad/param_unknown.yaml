host:
  profile_file: ../../../deploy/profiles/udp_loopback.xml
plugins:
  - plugin: heading
    params:
      use_gyro: true
      gravity_tau: 0.5
