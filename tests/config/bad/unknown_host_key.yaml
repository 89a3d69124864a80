host:
  profile_file: ../../../deploy/profiles/udp_loopback.xml
  domian_id: 3
plugins:
  - plugin: heading
