host:
  profile_file: ../../../deploy/profiles/udp_loopback.xml
site: { latitude_deg: -33.9, longitude_deg: 18.4, decimal_year: 2026.5 }
limits: { max_clock_skew_s: 30 }
plugins:
  - plugin: reference_checks
  - plugin: offset_fit
  - plugin: heading
