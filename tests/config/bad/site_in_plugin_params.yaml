host:
  profile_file: ../../../deploy/profiles/udp_loopback.xml
site: { latitude_deg: 52.2, longitude_deg: 0.12 }
plugins:
  - plugin: reference_checks
  - plugin: offset_fit
    params:
      latitude_deg: 10   # the site is the host's, not one plugin's
