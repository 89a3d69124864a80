host:
  profile_file: ../../../deploy/profiles/udp_loopback.xml
  domain_id: three
plugins:
  - plugin: heading
