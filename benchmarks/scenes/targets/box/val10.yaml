# val10 with the 'box' target/mount (benchmarks/target_families.py); 0 obstacle(s) left out that the target would overlap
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
  - 0.317
  - 0.104
  size:
  - 0.164
  - 0.164
  - 0.314
  yaw: -0.003
- shape: box
  position:
  - 0.12
  - 0.601
  size:
  - 0.139
  - 0.139
  - 0.192
  yaw: -0.483
- shape: box
  position:
  - 0.096
  - 0.317
  size:
  - 0.12
  - 0.12
  - 0.308
  yaw: -0.193
- shape: cylinder
  position:
  - 0.247
  - -0.472
  radius: 0.08
  height: 0.308
- shape: box
  position:
  - 0.595
  - -0.082
  size:
  - 0.204
  - 0.204
  - 0.269
  yaw: 0.64
