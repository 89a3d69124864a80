host:
  profile_file: ../../../deploy/profiles/udp_loopback.xml
  namespace: /earmag
plugins:
  - plugin: heading
