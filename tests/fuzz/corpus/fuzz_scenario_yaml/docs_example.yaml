base: small-angles
description: small angles while walking, music from 60 s
head:
  walk: {walk_s: [20, 40], stand_s: 10}
audio:
  sessions:
    - {start_s: 60, duration_s: 45, kind: music, volume: 0.8, tone_hz: 20}
unlocks:
  times_s: [10, 25, 40, 90, 120]
drift:
  - {time_fraction: 0.5, device: right, kind: jump, magnitude_ut: 20}
