# deploy/broad.yaml with sphere_fit in the fitting slot (docs/accuracy.md compares them).
host:
  id: broad
  domain_id: 0
  profile_file: ../profiles/udp_loopback.xml
  namespace: earmag
  # Only these instances' samples are trusted on these topics (docs/configuration.md,
  # "host.authority"): a calibration from any other writer is refused and counted.
  authority: { calibration: sphere_fit }
# Where the users are: the Earth's field the phones must measure (WMM at this site),
# for every stage that declares the site (reference_checks, offset_fit, fixed_heading_fit).
site: { latitude_deg: 52.51, longitude_deg: 13.32 }
plugins:
  - plugin: unlock_events
  - plugin: reference_checks
  - plugin: sphere_fit
  - plugin: drift_monitor
  - plugin: heading
  - plugin: lr_fusion
