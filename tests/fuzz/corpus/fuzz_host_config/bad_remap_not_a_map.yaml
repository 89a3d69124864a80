host:
  profile_file: ../../../deploy/profiles/udp_loopback.xml
plugins:
  - plugin: heading
    remap: raw/mag
