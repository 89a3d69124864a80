host:
  profile_file: ../../../deploy/profiles/udp_loopback.xml
site:
  latitude_deg: 95
plugins:
  - plugin: reference_checks
