host:
  profile_file: ../../../deploy/profiles/udp_loopback.xml
plugins:
  - plugin: heading
    params:
      estimate_mag_latency: sometimes
