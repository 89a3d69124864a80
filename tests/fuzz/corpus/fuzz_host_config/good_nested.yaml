host:
  profile_file: ../../../deploy/profiles/udp_loopback.xml
plugins:
  - plugin: probe
    name: nested_form
    params:
      nested: { level: 3 }
  - plugin: probe
    name: dotted_form
    params:
      nested.level: 4
