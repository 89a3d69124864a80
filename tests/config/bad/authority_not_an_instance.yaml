host:
  profile_file: ../../../deploy/profiles/udp_loopback.xml
  authority: { calibration: "offset fit" }
plugins:
  - plugin: heading
