host:
  profile_file: ../../../deploy/profiles/udp_loopback.xml
site:
  latitude: 52.2
plugins:
  - plugin: reference_checks
