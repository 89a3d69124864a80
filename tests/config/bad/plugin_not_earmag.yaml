host:
  profile_file: ../../../deploy/profiles/udp_loopback.xml
plugins:
  - plugin: not_a_plugin
