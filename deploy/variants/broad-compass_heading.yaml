# deploy/broad.yaml with compass_heading, the per-sample compass baseline, in the heading slot
# (docs/accuracy.md compares it with the orientation filter of `heading`).
host:
  id: broad
  domain_id: 0
  profile_file: ../profiles/udp_loopback.xml
  namespace: earmag
  # Only these instances' samples are trusted on these topics (docs/configuration.md,
  # "host.authority"): a calibration from any other writer is refused and counted.
  authority: { calibration: offset_fit }
# Where the users are: the Earth's field the phones must measure (WMM at this site),
# for every stage that declares the site (reference_checks, offset_fit, fixed_heading_fit).
site: { latitude_deg: 52.51, longitude_deg: 13.32 }
plugins:
  - plugin: unlock_events
  - plugin: reference_checks
    params:
      # The compass's orientation is its 0.5 s gravity estimate: references keep
      # the accelerometer span of window_gravity.h, as before the filter existed.
      use_orientation: false
  - plugin: offset_fit
  - plugin: drift_monitor
  - plugin: compass_heading
  - plugin: lr_fusion
