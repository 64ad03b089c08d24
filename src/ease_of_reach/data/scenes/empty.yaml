# The default scene without obstacles: same table and cup (see default.yaml for the fields).
# Units: lengths in metres, angles in radians; world frame z up.
table:
  height: 0.75
  footprint: {center: [0.4, 0.0], size: [0.9, 1.4], yaw: 0.0}
target: {position: [0.0, 0.0], radius: 0.04, height: 0.12}
obstacles: []
grid: {cells: 20, spacing: 0.1}
arm: {base_height: null}
