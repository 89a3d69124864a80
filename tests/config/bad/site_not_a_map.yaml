host:
  profile_file: ../../../deploy/profiles/udp_loopback.xml
site: cambridge
plugins:
  - plugin: heading
