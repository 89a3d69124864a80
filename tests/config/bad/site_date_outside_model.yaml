host:
  profile_file: ../../../deploy/profiles/udp_loopback.xml
site: { latitude_deg: 52.2, longitude_deg: 0.12, decimal_year: 2040 }
plugins:
  - plugin: reference_checks
