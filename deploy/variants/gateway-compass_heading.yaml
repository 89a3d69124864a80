# deploy/gateway.yaml with compass_heading, the per-sample compass baseline, in the heading slot
# (docs/accuracy.md compares it with the orientation filter of `heading`).
host:
  id: gateway
  domain_id: 0
  profile_file: ../profiles/udp_loopback.xml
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
    params:
      # The compass's orientation is its 0.5 s gravity estimate: references keep
      # the accelerometer span of window_gravity.h, as before the filter existed.
      use_orientation: false
  - plugin: offset_fit
    # params:
    #   state_dir: /var/lib/earmag/calibrations   # persist committed calibrations here
  - plugin: interference_fit
  - plugin: drift_monitor
  - plugin: compass_heading
  - plugin: lr_fusion
