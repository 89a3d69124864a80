# deploy/broad.yaml with paper_fit in the fitting slot (docs/accuracy.md compares them).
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
  - plugin: paper_fit
  - plugin: drift_monitor
  - plugin: heading
  - plugin: lr_fusion
