name: "wild-outdoor"
description: "paper V-B outdoor: walking round a block, corners, music on and off"
head:
  initial_heading_deg: [0, 360]
  small_yaw:
    rate_per_min: 6
    amplitude_deg: [2, 8]
    duration_s: [0.3, 0.8]
  large_yaw:
    rate_per_min: 2
    amplitude_deg: [30, 90]
    duration_s: [0.8, 1.6]
  centre_share: 0.3
  max_yaw_deg: 90
  min_hold_s: 0.4
  dips:
    rate_per_min: 1
    depth_deg: [15, 35]
    hold_s: [1, 3]
    move_s: [0.5, 0.9]
  wander:
    pitch_deg: 2
    roll_deg: 1.5
    yaw_deg: 0
  walk:
    walk_s: [60, 180]
    stand_s: [10, 40]
    start_walking: true
    step_hz: 1.8
    step_hz_sigma: 0.1
    vertical_accel_mps2: 2.5
    forward_accel_mps2: 1
    lateral_accel_mps2: 0.5
    bob_pitch_deg: 1
    sway_roll_deg: 1
  corners:
    rate_per_min: 1
    angle_deg: 90
    duration_s: [2, 3]
buds:
  hard_iron_ut: [15, 45]
  scale_tolerance: 0.03
  scale_ratio_max: 0.05
  cross_axis_max: 0.01
  left:
    roll_deg: [-14, -6]
    pitch_deg: [-5, 5]
    yaw_deg: [-5, 5]
    offset_ut: ~
    scale: ~
  right:
    roll_deg: [6, 14]
    pitch_deg: [-5, 5]
    yaw_deg: [-5, 5]
    offset_ut: ~
    scale: ~
  mag_latency_ms: [0, 20]
mag:
  rate_hz: 80
  noise_xy_ut: 0.32
  noise_z_ut: 0.41
  lsb_ut: 0.1
  range_ut: 1000
imu:
  rate_hz: 100
  gyro_noise_density_dps_rthz: 0.007
  accel_noise_density_ug_rthz: 160
  noise_bandwidth_hz: 50
  gyro_bias_dps: 0.5
  gyro_lsb_dps: 0.030487804878048783
  accel_lsb_mg: 0.244140625
radio:
  mag_samples_per_packet: 4
  imu_samples_per_packet: 5
  latency_ms: [8, 25]
  packet_loss: 0.01
vibration:
  episodes_per_hour: [0, 0]
  duration_s: [60, 300]
  rms_mps2: [0.5, 3]
  frequency_hz: [8, 30]
  tones: 3
  noise_share: 0.3
  sway_mps2: [0, 1]
  sway_hz: [0.5, 2]
  gyro_rms_radps: [0.01, 0.05]
interference:
  offset_ut: 10
  build_tau_s: 1.5
  recover_tau_s: 2
  radio_tail_s: 6
  wideband_noise_ut: 0.5
  tone_ut: 2
  tone_volume_threshold: 0.2
  players: 3
  call_own_offset: true
  volume_offset_ut: 3
  volume_exponent: 1
  tau_spread: 0.3
  transient: first-order
audio:
  alternating:
    enabled: true
    first_on_s: 30
    on_s: [60, 120]
    off_s: [30, 90]
    volume: [0.3, 0.9]
    tone_hz: 20
    call_share: 0
  sessions: []
phone:
  state_rate_hz: 20
  latency_ms: [20, 60]
  heading_noise_deg: 1
  heading_accuracy_deg: 5
  field_noise_ut: 0.5
  gravity_noise_mps2: 0.05
  alignment_sigma_deg: 2
  tilt_deg: [20, 50]
  interaction_s: [3, 8]
  screen_lead_s: 0.4
unlocks:
  rate_per_min: 2
  min_spacing_s: 12
  first_s: 5
  times_s: []
  landscape_share: 0
  anomaly_share: 0
  head_turn_share: 0
  anomaly_field_factor: 1.4
  first_kind: as-drawn
  anomaly_heading_deg: [15, 40]
  head_turn_deg: [30, 70]
  head_turn_duration_s: 0.5
  quiet_before_s: 1.5
  quiet_after_s: 1
drift: []
truth:
  rate_hz: 20
