"""What geometry alone decides in an estimate: a base whose arm base link stands in an obstacle is 0.

The exact engine checks every link against every obstacle (padded), the base link too (only the table
it stands on is left out). So where the base link's foot overlaps a padded obstacle, every
configuration collides and the exact map is 0, whatever the learned terms say. The estimators read
this rule from the arm's **base ring**: the convex polygon (base frame, m) of the base link's hull
vertices within ``RING_HEIGHT`` of its lowest point. The ring is inside the hull, and an obstacle
standing on the table covers its height, so an overlap of the ring's footprint with an obstacle's
padded footprint is a collision in 3-D: a sure 0, never a guess. (Only where the padded obstacle
covers the ring's whole height: the ring's widest outline may be at its top, 2 cm up.)

The ring comes with the model file (its provenance's ``arm.base_ring``: ``xy`` vertices and the ring's
``z`` range above the base, m), computed from the arm's hulls at training time
(:func:`base_ring_of`), so that an estimate needs neither the URDF nor pinocchio. Only boxes and
cylinders apply the rule (a mesh's or a cloud's box contains more than the obstacle). A base frame has
the world's axes (the engine never turns the base), so the ring does not turn with the base.

Lengths are metres.
"""

from __future__ import annotations


import numpy as np
from ..memo import cached

#: Height (m) of the base link's ring read from its lowest point.
RING_HEIGHT = 0.02
#: Sides of the polygon inscribed in a padded cylinder's circle (a subset of it: still a sure 0; 16
#: sides lose 2 % of the radius, 1 mm of a 5 cm can).
CIRCLE_SIDES = 16
#: The ring read with at most this many of its vertices (a polygon on a subset of a convex polygon's
#: vertices lies inside it: still a sure 0), for speed.
RING_VERTICES = 16


def base_ring_of(arm_model, height: float = RING_HEIGHT) -> dict:
    """The base ring of a loaded arm (:class:`~ease_of_reach.arm.model.ArmModel`): its convex polygon's
    ``xy`` (k, 2) and its ``z`` range (2,), base frame, m."""
    from scipy.spatial import ConvexHull

    from ..arm.spheres import hull_vertices

    pts = []
    for go in arm_model.collision_model.geometryObjects:
        if go.parentJoint != 0:
            continue
        V = hull_vertices(go.geometry)
        P = go.placement
        pts.append(V @ P.rotation.T + P.translation)
    if not pts:
        raise ValueError("the arm has no geometry on its base link")
    V = np.vstack(pts)
    z0 = float(V[:, 2].min())
    ring = V[V[:, 2] <= z0 + height, :2]
    if len(ring) < 3 or np.ptp(ring, axis=0).min() < 1e-6:
        raise ValueError("the base link's ring has no area")
    xy = ring[ConvexHull(ring).vertices]
    return {"xy": np.round(xy, 6).tolist(), "z": [round(z0, 6), round(z0 + height, 6)]}


def _edge_normals(poly: np.ndarray) -> np.ndarray:
    """Unit normals (k, 2) of a convex polygon's edges (its vertices in order, either sense)."""
    e = np.roll(poly, -1, axis=0) - poly
    n = np.column_stack([e[:, 1], -e[:, 0]])
    length = np.hypot(n[:, 0], n[:, 1])
    return n[length > 1e-12] / length[length > 1e-12, None]


#: The inscribed 16-gon of a unit circle and its edges' normal directions (a normal and its opposite
#: test the same projections, so half of them).
_T = np.arange(CIRCLE_SIDES) * 2 * np.pi / CIRCLE_SIDES
_CIRCLE = np.column_stack([np.cos(_T), np.sin(_T)])
_CIRCLE_AXES = _edge_normals(_CIRCLE)[: CIRCLE_SIDES // 2]


def _obstacle_polygon(o, padding: float) -> tuple[np.ndarray, np.ndarray] | None:
    """An obstacle's footprint grown by ``padding`` (m) as a convex polygon (inscribed for a circle) and
    its edges' normal directions; None for meshes and clouds."""
    if o.shape == "box":
        hx, hy = o.size[0] / 2 + padding, o.size[1] / 2 + padding
        c, s = np.cos(o.yaw), np.sin(o.yaw)
        R = np.array([[c, -s], [s, c]])
        corners = np.array([[hx, hy], [-hx, hy], [-hx, -hy], [hx, -hy]]) @ R.T
        return corners + np.asarray(o.position, dtype=float), R.T  # normals: the box's two axes
    if o.shape == "cylinder":
        return _CIRCLE * (o.radius + padding) + np.asarray(o.position, dtype=float), _CIRCLE_AXES
    return None


@cached("blocking.footprint._ring", 8, "an obstacle ring's vertices, normals and z range per ring")
def _ring(xy: tuple, z: tuple) -> tuple[np.ndarray, np.ndarray, tuple[float, float]]:
    """A ring's vertices (at most :data:`RING_VERTICES`, evenly picked), edge normals and z range."""
    v = np.asarray(xy, dtype=float)
    if len(v) > RING_VERTICES:
        v = v[np.linspace(0, len(v), RING_VERTICES, endpoint=False).astype(int)]
    return v, _edge_normals(v), (float(z[0]), float(z[1]))


def base_regions(scene, ring: dict | None, padding: float) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """The world regions where a base position ``p`` puts the ring of ``ring`` into a padded box or
    cylinder of ``scene`` (for the obstacles whose padded height range meets the ring's): region r is
    ``lo[r] < A[r] p < hi[r]`` (arrays (R, M, 2), (R, M), (R, M); unused rows never bind), inside its
    bounding box ``box[r]`` ((R, 2, 2): low and high corners, m). By the
    separating-axis theorem two convex polygons overlap exactly when their projections overlap on
    every edge normal of both, and the ring's projection moves by ``A p``. None without a ring or such
    an obstacle. NumPy only (an estimate needs no SciPy)."""
    if not ring:
        return None
    return stack_regions(region_rows(scene, ring, padding, scene.obstacles))


def region_rows(scene, ring: dict, padding: float, obstacles) -> list:
    """Each obstacle's region of :func:`base_regions` (None where it has none), one by one: an
    obstacle's depends only on it, the ring, the padding and the scene's base and table heights."""
    xy, ring_axes, z_range = _ring(tuple(map(tuple, ring["xy"])), tuple(ring["z"]))
    z0, z1 = (scene.base_height + v for v in z_range)
    h = scene.table.height
    rows = []
    for o in obstacles:
        got = _obstacle_polygon(o, padding)
        if got is None:
            rows.append(None)
            continue
        top = h + (o.size[2] if o.shape == "box" else o.height) + padding
        if z0 < h - padding or z1 > top:
            rows.append(None)  # the obstacle does not cover the ring's whole height: its outline may be higher up
            continue
        poly, axes = got
        A = np.vstack([ring_axes, axes])
        r, q = xy @ A.T, poly @ A.T  # projections (k, m)
        rows.append((A, q.min(axis=0) - r.max(axis=0), q.max(axis=0) - r.min(axis=0),
                     poly.min(axis=0) - xy.max(axis=0), poly.max(axis=0) - xy.min(axis=0)))
    return rows


def stack_regions(rows: list):
    """The arrays of :func:`base_regions` from :func:`region_rows` (None entries skipped); None if none."""
    rows = [row for row in rows if row is not None]
    if not rows:
        return None
    M = max(len(row[0]) for row in rows)
    A = np.zeros((len(rows), M, 2))
    lo = np.full((len(rows), M), -np.inf)
    hi = np.full((len(rows), M), np.inf)
    for k, (a, l, u, _, _) in enumerate(rows):
        A[k, : len(a)], lo[k, : len(a)], hi[k, : len(a)] = a, l, u
    box = np.array([[row[3], row[4]] for row in rows])  # (R, 2, 2): each region's bounding box
    return A, lo, hi, box


def blocked(regions, p_xy: np.ndarray) -> np.ndarray:
    """(n,) True where a base ``p_xy`` (n, 2), m, lies strictly inside one of ``regions``."""
    p = np.asarray(p_xy, dtype=float).reshape(-1, 2)
    if regions is None:
        return np.zeros(len(p), dtype=bool)
    A, lo, hi, box = regions
    out = np.zeros(len(p), dtype=bool)
    # the bases inside the regions' joint bounding box, then each region's box (a few bases are near an
    # obstacle), then the exact test there
    (x0, y0), (x1, y1) = box[:, 0].min(axis=0), box[:, 1].max(axis=0)
    some = np.flatnonzero((p[:, 0] > x0) & (p[:, 0] < x1) & (p[:, 1] > y0) & (p[:, 1] < y1))
    if not len(some):
        return out
    px, py = p[some, 0, None], p[some, 1, None]
    near = (px > box[:, 0, 0]) & (px < box[:, 1, 0]) & (py > box[:, 0, 1]) & (py < box[:, 1, 1])  # (n', R)
    i, r = np.nonzero(near)
    i = some[i]
    if len(i):
        Ar = A[r]
        t = p[i, 0, None] * Ar[:, :, 0] + p[i, 1, None] * Ar[:, :, 1]
        inside = np.all((t > lo[r] + 1e-6) & (t < hi[r] - 1e-6), axis=1)  # the ring is rounded to 1e-6 m
        out[i[inside]] = True
    return out
