host:
  profile_file: ../../../deploy/profiles/udp_loopback.xml
plugins:
  - plugin: probe
    params:
      nested:
        levle: 3
