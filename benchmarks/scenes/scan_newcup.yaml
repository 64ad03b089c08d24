# Table 1's scene 2 with a cup the package never saw (r 3.5 cm, h 14 cm): bench_scan.py --timing of a new object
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
  thickness: 0.04
target:
  position:
  - 0.0
  - 0.0
  radius: 0.035
  height: 0.14
obstacles:
- shape: box
  position:
  - 0.352
  - -0.209
  size:
  - 0.25
  - 0.25
  - 0.184
  yaw: 0.086
- shape: box
  position:
  - 0.045
  - -0.3
  size:
  - 0.268
  - 0.268
  - 0.332
  yaw: -0.239
- shape: cylinder
  position:
  - 0.627
  - 0.055
  radius: 0.076
  height: 0.298
grid:
  cells: 20
  spacing: 0.1
arm:
  base_height: null
  name: null
wheelchair:
  size:
  - 1.1
  - 0.66
  arm_offset:
  - 0.2
  - -0.3
