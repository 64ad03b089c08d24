# Default ease-of-reach scene (loaded by ease_of_reach.scene.load_default_scene()).
#
# Units: lengths in metres, angles in radians. World frame: z up, the table top is at
# z = table.height; every object (cup, obstacles) stands on the table top, so positions
# are (x, y) only.
#
#   table.height      table top above the floor (> 0)
#   table.footprint   floor rectangle covered by the table: center [x, y], full size [x, y],
#                     yaw; the wheelchair cannot be parked there.  Here x spans
#                     [-0.05, 0.85] and y spans [-0.7, 0.7]: the cup sits 5 cm inside the
#                     table's near edge (x = -0.05) and the arm base approaches from x < 0.
#   target            the cup: position [x, y], radius, height (defaults 0.04 / 0.12)
#   obstacles         list; each stands on the table top and must not overlap the cup or
#                     another obstacle (touching is allowed):
#                       {shape: box, position: [x, y], size: [sx, sy, sz], yaw: rad}
#                         (size = full edge lengths; yaw defaults to 0)
#                       {shape: cylinder, position: [x, y], radius: r, height: h}
#   grid              candidate arm-base positions: cells x cells, spacing apart,
#                     centred on the cup (defaults 20 and 0.1)
#   arm.base_height   arm base above the floor; null means "use table.height"
#
# The three obstacles loosely follow Figure 2 of Abolghasemi et al.: a cube, a can and a
# tall rotated box, 0.25-0.34 m from the cup on the table side.
table:
  height: 0.75
  footprint: {center: [0.4, 0.0], size: [0.9, 1.4], yaw: 0.0}
target: {position: [0.0, 0.0], radius: 0.04, height: 0.12}
obstacles:
  - {shape: box, position: [0.30, 0.12], size: [0.21, 0.21, 0.21], yaw: 0.0}
  - {shape: cylinder, position: [0.12, -0.22], radius: 0.05, height: 0.20}
  - {shape: box, position: [0.10, 0.32], size: [0.12, 0.12, 0.30], yaw: 0.4}
grid: {cells: 20, spacing: 0.1}
arm: {base_height: null}
