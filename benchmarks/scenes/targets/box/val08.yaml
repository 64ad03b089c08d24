# val08 with the 'box' target/mount (benchmarks/target_families.py); 0 obstacle(s) left out that the target would overlap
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
  - 0.531
  - 0.444
  size:
  - 0.269
  - 0.269
  - 0.164
  yaw: 0.423
- shape: box
  position:
  - -0.035
  - 0.538
  size:
  - 0.112
  - 0.112
  - 0.321
  yaw: -0.718
- shape: cylinder
  position:
  - 0.068
  - 0.361
  radius: 0.126
  height: 0.235
