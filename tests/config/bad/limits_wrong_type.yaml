host:
  profile_file: ../../../deploy/profiles/udp_loopback.xml
limits:
  max_clock_skew_s: soon
plugins:
  - plugin: heading
