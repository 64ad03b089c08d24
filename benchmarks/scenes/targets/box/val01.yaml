# val01 with the 'box' target/mount (benchmarks/target_families.py); 0 obstacle(s) left out that the target would overlap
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
- shape: cylinder
  position:
  - 0.193
  - -0.388
  radius: 0.098
  height: 0.208
- shape: box
  position:
  - 0.299
  - 0.116
  size:
  - 0.298
  - 0.298
  - 0.125
  yaw: 0.022
