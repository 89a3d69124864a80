host:
  profile_file: ../../../deploy/profiles/udp_loopback.xml
plugins:
  - plugin: abi_wrong_version
