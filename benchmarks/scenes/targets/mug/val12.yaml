# val12 with the 'mug' target/mount (benchmarks/target_families.py); 0 obstacle(s) left out that the target would overlap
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
  radius: 0.05
  height: 0.1
obstacles:
- shape: box
  position:
  - -0.009
  - -0.331
  size:
  - 0.171
  - 0.171
  - 0.31
  yaw: 0.46
- shape: box
  position:
  - 0.4
  - -0.104
  size:
  - 0.113
  - 0.113
  - 0.162
  yaw: -0.267
- shape: box
  position:
  - 0.123
  - 0.504
  size:
  - 0.21
  - 0.21
  - 0.309
  yaw: -0.75
- shape: box
  position:
  - 0.131
  - 0.166
  size:
  - 0.216
  - 0.216
  - 0.245
  yaw: 0.768
- shape: box
  position:
  - 0.249
  - -0.187
  size:
  - 0.112
  - 0.112
  - 0.166
  yaw: -0.066
- shape: cylinder
  position:
  - -0.009
  - 0.363
  radius: 0.07
  height: 0.288
- shape: box
  position:
  - 0.068
  - 0.722
  size:
  - 0.148
  - 0.148
  - 0.321
  yaw: 0.381
- shape: box
  position:
  - 0.278
  - -0.577
  size:
  - 0.269
  - 0.269
  - 0.199
  yaw: 0.374
