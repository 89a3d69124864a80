host:
  profile_file: ../../../deploy/profiles/udp_loopback.xml
  watchdog_s: -1
plugins:
  - plugin: heading
