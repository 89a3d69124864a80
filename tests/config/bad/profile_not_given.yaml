host:
  id: gw
plugins:
  - plugin: heading
