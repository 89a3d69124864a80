# deploy/broad.yaml with compass_heading, the per-sample compass baseline, in the heading slot
# (docs/accuracy.md compares it with the orientation filter of `heading`).
host:
  id: broad
  domain_id: 0
  profile_file: ../profiles/udp_loopback.xml
  namespace: earmag
plugins:
  - plugin: unlock_events
  - plugin: reference_checks
    params:
      # The compass's orientation is its 0.5 s gravity estimate: references keep
      # the accelerometer span of window_gravity.h, as before the filter existed.
      use_orientation: false
      latitude_deg: 52.51
      longitude_deg: 13.32
  - plugin: offset_fit
    params:
      latitude_deg: 52.51
      longitude_deg: 13.32
  - plugin: drift_monitor
  - plugin: compass_heading
  - plugin: lr_fusion
