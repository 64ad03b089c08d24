# val06 with the 'bottle' target/mount (benchmarks/target_families.py); 0 obstacle(s) left out that the target would overlap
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
  - 0.663
  - 0.149
  size:
  - 0.161
  - 0.161
  - 0.174
  yaw: 0.722
- shape: cylinder
  position:
  - 0.228
  - -0.08
  radius: 0.145
  height: 0.218
- shape: box
  position:
  - 0.08
  - 0.216
  size:
  - 0.281
  - 0.281
  - 0.103
  yaw: 0.632
- shape: box
  position:
  - 0.508
  - -0.167
  size:
  - 0.129
  - 0.129
  - 0.247
  yaw: 0.663
- shape: cylinder
  position:
  - 0.473
  - 0.305
  radius: 0.07
  height: 0.29
- shape: cylinder
  position:
  - 0.407
  - -0.557
  radius: 0.141
  height: 0.241
- shape: box
  position:
  - 0.62
  - -0.041
  size:
  - 0.137
  - 0.137
  - 0.169
  yaw: -0.078
- shape: box
  position:
  - 0.344
  - 0.497
  size:
  - 0.184
  - 0.184
  - 0.313
  yaw: 0.064
