host:
  profile_file: no/such/profile.xml
plugins:
  - plugin: heading
