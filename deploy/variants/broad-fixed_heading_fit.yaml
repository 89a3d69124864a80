# deploy/broad.yaml with fixed_heading_fit in the fitting slot (docs/accuracy.md compares them).
host:
  id: broad
  domain_id: 0
  profile_file: ../profiles/udp_loopback.xml
  namespace: earmag
plugins:
  - plugin: unlock_events
  - plugin: reference_checks
    params:
      latitude_deg: 52.51
      longitude_deg: 13.32
  - plugin: fixed_heading_fit
    params:
      latitude_deg: 52.51
      longitude_deg: 13.32
  - plugin: drift_monitor
  - plugin: heading
  - plugin: lr_fusion
