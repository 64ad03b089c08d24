# val03 with the 'below20' target/mount (benchmarks/target_families.py); 0 obstacle(s) left out that the target would overlap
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
  - 0.052
  - 0.358
  radius: 0.115
  height: 0.346
- shape: box
  position:
  - 0.124
  - -0.249
  size:
  - 0.148
  - 0.148
  - 0.278
  yaw: -0.756
- shape: box
  position:
  - 0.229
  - -0.143
  size:
  - 0.139
  - 0.139
  - 0.197
  yaw: -0.761
- shape: cylinder
  position:
  - 0.138
  - 0.538
  radius: 0.061
  height: 0.196
arm:
  base_height: 0.55
