host:
  profile_file: ../../../deploy/profiles/udp_loopback.xml
plugins:
  - plugin: heading
    params:
      [a, b]: 1
