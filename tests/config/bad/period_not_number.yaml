host:
  profile_file: ../../../deploy/profiles/udp_loopback.xml
  diagnostics_period_s: often
plugins:
  - plugin: heading
