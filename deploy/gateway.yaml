# The whole calibration chain on one gateway (docs/architecture.md, docs/topics.md):
#
#   phone/event + phone/state -> unlock_events -> alignment/candidate
#   candidate + raw/mag + raw/imu -> reference_checks -> calibration/reference
#   references (+ health) -> offset_fit -> calibration
#   raw/mag + raw/imu + orientation -> interference_fit -> calibration/interference
#   raw/imu + raw/mag + heading + calibration + references + interference -> drift_monitor -> calibration/health
#   raw/mag + raw/imu + calibration + health + interference -> heading -> heading
#   heading + health -> lr_fusion -> heading/fused
#
# Run: build/bin/earmag run --config deploy/gateway.yaml
# Try: build/bin/earmag demo --config deploy/gateway.yaml --scenario small-angles
# Swap a stage by config alone: `plugin: glance_events` for unlock_events,
# `plugin: paper_fit` for offset_fit (same topics, same types).
host:
  id: gateway
  domain_id: 0
  profile_file: profiles/udp_loopback.xml
  namespace: earmag
  # What this gateway serves at once; every DDS endpoint is sized from it and a
  # device past it is refused by name (docs/configuration.md, "Sizing host.capacity").
  capacity: { devices: 1024, users: 512 }
  # Only these instances' samples are trusted on these topics (docs/configuration.md,
  # "host.authority"): a calibration from any other writer is refused and counted.
  authority: { calibration: offset_fit, calibration/interference: interference_fit }
# Where the users are: the Earth's field the phones must measure (WMM at this site),
# for every stage that declares the site (reference_checks, offset_fit, fixed_heading_fit).
site: { latitude_deg: 52.2, longitude_deg: 0.12 }
plugins:
  - plugin: unlock_events
  - plugin: reference_checks
  - plugin: offset_fit
    # params:
    #   state_dir: /var/lib/earmag/calibrations   # persist committed calibrations here
  - plugin: interference_fit
    # params:
    #   state_dir: /var/lib/earmag/interference   # keep the learnt models across restarts
  - plugin: drift_monitor
  - plugin: heading
  - plugin: lr_fusion
