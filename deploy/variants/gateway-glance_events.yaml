# deploy/gateway.yaml with glance_events (phone motion and screen, no unlock event) as the detector.
host:
  id: gateway
  domain_id: 0
  profile_file: ../profiles/udp_loopback.xml
  namespace: earmag
plugins:
  - plugin: glance_events
  - plugin: reference_checks
    params:
      # The gateway's location, for the Earth's field the phone must measure.
      latitude_deg: 52.2
      longitude_deg: 0.12
  - plugin: offset_fit
    params:
      latitude_deg: 52.2
      longitude_deg: 0.12
      # state_dir: /var/lib/earmag/calibrations   # persist committed calibrations here
  - plugin: interference_fit
  - plugin: drift_monitor
  - plugin: heading
  - plugin: lr_fusion
