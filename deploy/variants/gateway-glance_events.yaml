# deploy/gateway.yaml with glance_events (phone motion and screen, no unlock event) as the detector.
host:
  id: gateway
  domain_id: 0
  profile_file: ../profiles/udp_loopback.xml
  namespace: earmag
  # Only these instances' samples are trusted on these topics (docs/configuration.md,
  # "host.authority"): a calibration from any other writer is refused and counted.
  authority: { calibration: offset_fit, calibration/interference: interference_fit }
# Where the users are: the Earth's field the phones must measure (WMM at this site),
# for every stage that declares the site (reference_checks, offset_fit, fixed_heading_fit).
site: { latitude_deg: 52.2, longitude_deg: 0.12 }
plugins:
  - plugin: glance_events
  - plugin: reference_checks
  - plugin: offset_fit
    # params:
    #   state_dir: /var/lib/earmag/calibrations   # persist committed calibrations here
  - plugin: interference_fit
  - plugin: drift_monitor
  - plugin: heading
  - plugin: lr_fusion
