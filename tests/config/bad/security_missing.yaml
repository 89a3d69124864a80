host:
  profile_file: ../../../deploy/profiles/udp_loopback.xml
  security: no-such-identity
plugins:
  - plugin: heading
