# val02 with the 'bottle' target/mount (benchmarks/target_families.py); 0 obstacle(s) left out that the target would overlap
table:
  height: 0.75
  footprint:
    center:
    - 0.6
    - 0.0
    size:
    - 1.4
    - 1.6
    yaw: 0.0
target:
  position:
  - 0.0
  - 0.0
  radius: 0.03
  height: 0.18
obstacles:
- shape: box
  position:
  - 0.213
  - 0.187
  size:
  - 0.13
  - 0.13
  - 0.143
  yaw: 0.623
- shape: box
  position:
  - -0.02
  - 0.395
  size:
  - 0.107
  - 0.107
  - 0.202
  yaw: 0.517
- shape: box
  position:
  - 0.408
  - -0.564
  size:
  - 0.253
  - 0.253
  - 0.243
  yaw: 0.069
