# val11 with the 'below20' target/mount (benchmarks/target_families.py); 0 obstacle(s) left out that the target would overlap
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
  - 0.366
  - -0.489
  size:
  - 0.237
  - 0.237
  - 0.264
  yaw: -0.179
- shape: box
  position:
  - 0.042
  - 0.58
  size:
  - 0.106
  - 0.106
  - 0.157
  yaw: -0.208
- shape: box
  position:
  - 0.154
  - -0.276
  size:
  - 0.18
  - 0.18
  - 0.247
  yaw: -0.701
- shape: cylinder
  position:
  - 0.439
  - 0.081
  radius: 0.147
  height: 0.219
- shape: box
  position:
  - 0.156
  - 0.2
  size:
  - 0.1
  - 0.1
  - 0.262
  yaw: 0.378
- shape: cylinder
  position:
  - 0.553
  - 0.407
  radius: 0.086
  height: 0.208
arm:
  base_height: 0.55
