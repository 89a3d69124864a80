host:
  profile_file: ../../../deploy/profiles/udp_loopback.xml
  domain_id: 1
  domain_id: 2
plugins:
  - plugin: heading
