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
plugins:
  - plugin: unlock_events
  - plugin: reference_checks
    params:
      # The compass's orientation is its 0.5 s gravity estimate: references keep
      # the accelerometer span of window_gravity.h, as before the filter existed.
      use_orientation: false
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
  - plugin: compass_heading
  - plugin: lr_fusion
