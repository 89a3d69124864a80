# Every key, with non-default values.
host:
  id: gateway-7
  domain_id: 42
  profile_file: ../../../deploy/profiles/udp_loopback.xml
  profile: earmag
  namespace: site-a
  diagnostics_period_s: 0.5
  queue_capacity: 128
  wake_coalesce_us: 250
  capacity: { devices: 300, users: 120, diagnostics: 64, idle_timeout_s: 90 }
  plugin_path: [ ../../plugins ]
  shard: { index: 1, count: 3 }
  ownership_strength: 40
  lease_s: 2.5
  remap: { raw/imu: /bridge/raw/imu }
plugins:
  - name: heading-left
    plugin: heading
    params:
      estimate_mag_latency: false
      max_tilt_deg: 60
      max_devices: 16
      tau_acc_s: 2
    remap:
      raw/mag: bridge/raw/mag
      heading: /global/heading
