# val05 with the 'below20' target/mount (benchmarks/target_families.py); 0 obstacle(s) left out that the target would overlap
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
- shape: cylinder
  position:
  - 0.594
  - -0.036
  radius: 0.131
  height: 0.104
- shape: cylinder
  position:
  - 0.427
  - 0.161
  radius: 0.116
  height: 0.268
- shape: box
  position:
  - 0.257
  - -0.121
  size:
  - 0.213
  - 0.213
  - 0.27
  yaw: 0.333
- shape: box
  position:
  - 0.062
  - -0.542
  size:
  - 0.121
  - 0.121
  - 0.332
  yaw: 0.591
- shape: box
  position:
  - 0.106
  - -0.315
  size:
  - 0.184
  - 0.184
  - 0.34
  yaw: -0.624
- shape: cylinder
  position:
  - 0.605
  - -0.325
  radius: 0.118
  height: 0.261
arm:
  base_height: 0.55
