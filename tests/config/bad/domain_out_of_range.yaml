host:
  profile_file: ../../../deploy/profiles/udp_loopback.xml
  domain_id: 300
plugins:
  - plugin: heading
