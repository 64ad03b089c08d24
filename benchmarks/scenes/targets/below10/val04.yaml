# val04 with the 'below10' target/mount (benchmarks/target_families.py); 0 obstacle(s) left out that the target would overlap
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
  - 0.392
  - -0.389
  size:
  - 0.283
  - 0.283
  - 0.237
  yaw: -0.703
- shape: box
  position:
  - 0.511
  - 0.092
  size:
  - 0.137
  - 0.137
  - 0.255
  yaw: 0.322
- shape: box
  position:
  - 0.689
  - 0.199
  size:
  - 0.113
  - 0.113
  - 0.329
  yaw: -0.583
- shape: cylinder
  position:
  - 0.179
  - -0.181
  radius: 0.098
  height: 0.137
- shape: box
  position:
  - 0.06
  - -0.367
  size:
  - 0.104
  - 0.104
  - 0.129
  yaw: -0.233
arm:
  base_height: 0.65
