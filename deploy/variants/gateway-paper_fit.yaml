# deploy/gateway.yaml with paper_fit in the fitting slot (docs/accuracy.md compares them).
host:
  id: gateway
  domain_id: 0
  profile_file: ../profiles/udp_loopback.xml
  namespace: earmag
plugins:
  - plugin: unlock_events
  - plugin: reference_checks
    params:
      # The gateway's location, for the Earth's field the phone must measure.
      latitude_deg: 52.2
      longitude_deg: 0.12
  - plugin: paper_fit
  - plugin: interference_fit
  - plugin: drift_monitor
  - plugin: heading
  - plugin: lr_fusion
