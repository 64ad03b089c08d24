# val09 with the 'box' target/mount (benchmarks/target_families.py); 0 obstacle(s) left out that the target would overlap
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
  shape: box
  size:
  - 0.06
  - 0.06
  - 0.15
obstacles:
- shape: box
  position:
  - 0.294
  - 0.117
  size:
  - 0.297
  - 0.297
  - 0.184
  yaw: -0.498
- shape: box
  position:
  - 0.413
  - -0.397
  size:
  - 0.245
  - 0.245
  - 0.215
  yaw: -0.402
- shape: cylinder
  position:
  - 0.175
  - 0.502
  radius: 0.136
  height: 0.118
- shape: box
  position:
  - 0.101
  - -0.394
  size:
  - 0.117
  - 0.117
  - 0.262
  yaw: -0.059
