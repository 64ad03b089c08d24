# val07 with the 'below10' target/mount (benchmarks/target_families.py); 0 obstacle(s) left out that the target would overlap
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
  radius: 0.04
  height: 0.12
obstacles:
- shape: box
  position:
  - 0.617
  - -0.041
  size:
  - 0.143
  - 0.143
  - 0.173
  yaw: 0.17
- shape: box
  position:
  - 0.046
  - -0.593
  size:
  - 0.235
  - 0.235
  - 0.268
  yaw: -0.487
arm:
  base_height: 0.65
