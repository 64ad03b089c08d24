"""Obstacles read from files: triangle meshes and point clouds, and what each layer needs of them.

A scene's ``mesh`` obstacle is a triangle mesh (STL, OBJ or PLY, read by trimesh) placed on the table
top; a ``points`` obstacle is a point cloud (PLY: a binary one read directly, any other by trimesh;
PCD by pypcd4) given in the world frame,
as a depth camera sees it. Each layer reads them as follows (docs/SCENES.md):

* **The exact engine** checks a mesh as its **convex hull** (coal's ``Convex``), inflated by the
  padding face by face (each face plane moved out by the padding, as a box's sides are): exact for a
  convex mesh (a box as a mesh gives the box's map), conservative for a concave one (the hull contains
  the mesh, so a motion clear of the hull is clear of the mesh; a map never above the mesh's own).
  A point cloud becomes voxels of ``resolution`` m (coal's ``OcTree``): every voxel that comes within
  the padding of a point (:func:`inflate`), so the voxels contain every point's padding ball: a map
  never above the one of the surface the points were sampled from (where the samples are denser than
  the voxels), lower by at most the voxels' rounding (one voxel diagonal).
* **The estimate** reads every obstacle as boxes: a mesh as the smallest rectangle around its
  footprint (trimesh's ``oriented_bounds_2D``, written out here on scipy's qhull) times its height, a point cloud as one such box per
  cluster (26-connected components of its dilated voxels, scipy's ``ndimage.label``): what the learned
  terms were trained on (boxes), with their real size, height and yaw.
* **Overlap checks and the wheelchair's footprint** use the same boxes, and for a point cloud against
  the target its points themselves.

Lengths are metres, angles radians; a mesh's own frame is scaled by ``scale`` and lifted so that its
lowest point rests on the table top.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from .memo import cached

__all__ = [
    "MAX_FILE_BYTES",
    "MAX_POINTS",
    "MeshGeometry",
    "PointsGeometry",
    "ShapeFileError",
    "box_proxy",
    "inflated_hull",
    "inflated_pieces",
    "mesh_geometry",
    "points_geometry",
    "polytope_towers",
    "read_points",
    "unique_rows",
    "write_ply_points",
]

#: Files larger than this are refused before they are read (m of memory would follow): 512 MB, about
#: 40 million float32 points.
MAX_FILE_BYTES = 512 * 2**20
#: A cloud with more points than this is voxel-downsampled (to its ``resolution``) with a warning.
MAX_POINTS = 2_000_000
#: The largest box of voxels a cloud may span (its clusters and the engine's distance field are dense
#: grids over it): 20 million voxels, 2.7 m x 2.7 m x 2.7 m at 1 cm.
MAX_GRID_VOXELS = 20_000_000
#: The smallest extent (m) a mesh or cloud must have in each of its three principal directions: thinner
#: is "all on one plane".
MIN_THICKNESS = 1e-4


class ShapeFileError(ValueError):
    """A mesh or point file that cannot be used; the message says why in one line (no path: the scene
    loader adds it with the field)."""


def _check_file(path: str) -> None:
    if not os.path.exists(path):
        raise ShapeFileError(f"no such file: {path}")
    if not os.path.isfile(path):
        raise ShapeFileError(f"not a file: {path}")
    size = os.path.getsize(path)
    if size == 0:
        raise ShapeFileError(f"{path}: the file is empty (0 bytes)")
    if size > MAX_FILE_BYTES:
        raise ShapeFileError(f"{path} is {size / 2**20:.0f} MB; at most {MAX_FILE_BYTES // 2**20} MB "
                             f"(downsample the cloud first, e.g. to 1 cm voxels)")


def _stamp(path: str) -> tuple[str, int, int]:
    st = os.stat(path)
    return os.path.abspath(path), st.st_mtime_ns, st.st_size


@cached("shapes._sha256", 64, "a file's SHA-256 per (path, size, mtime)")
def _sha256(stamp: tuple[str, int, int]) -> str:
    import hashlib

    h = hashlib.sha256()
    with open(stamp[0], "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def file_sha256(path: str | os.PathLike[str]) -> str:
    """The SHA-256 of a file's bytes, computed once per version (path, modification time, size)."""
    return _sha256(_stamp(os.fspath(path)))


def _principal_thickness(points: np.ndarray) -> float:
    """The smallest extent (m) of ``points`` (n, 3) across its best-fit plane."""
    c = points - points.mean(axis=0)
    _, _, vt = np.linalg.svd(c[:: max(1, len(c) // 20000)], full_matrices=False)
    t = c @ vt[-1]
    return float(t.max() - t.min())


# ---------------------------------------------------------------------------------------------
# Meshes.
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class MeshGeometry:
    """A mesh obstacle in its own frame (m): scaled, lowest point on z = 0 (the table top)."""

    vertices: np.ndarray  # (n, 3)
    faces: np.ndarray  # (f, 3) int
    hull: np.ndarray  # (h, 3) vertices of its convex hull

    @property
    def height(self) -> float:
        """Height above the table top (m)."""
        return float(self.vertices[:, 2].max())


def _load_trimesh(path: str):
    import trimesh

    try:
        loaded = trimesh.load(path, force="mesh", process=True)
    except Exception as exc:  # trimesh raises many types on unreadable files
        raise ShapeFileError(f"cannot read {path} as a mesh ({type(exc).__name__}: {exc})".splitlines()[0]) from None
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
        raise ShapeFileError(f"{path} has no triangles (an STL, OBJ or PLY triangle mesh is expected)")
    return loaded


@cached("shapes._mesh_geometry", 64, "a mesh file's geometry (hull, faces) per file stamp and scale")
def _mesh_geometry(stamp: tuple[str, int, int], scale: float) -> MeshGeometry:
    from scipy.spatial import ConvexHull, QhullError

    path = stamp[0]
    mesh = _load_trimesh(path)
    V = np.asarray(mesh.vertices, dtype=float) * scale
    F = np.asarray(mesh.faces, dtype=np.int64)
    if not np.isfinite(V).all():
        raise ShapeFileError(f"{path} has vertices that are not finite numbers")
    _, counts = np.unique(np.asarray(mesh.edges_sorted), axis=0, return_counts=True)
    if np.any(counts > 2):
        raise ShapeFileError(f"{path} is not manifold: {int(np.sum(counts > 2))} edges are shared by more "
                             f"than two triangles")
    if _principal_thickness(V) < MIN_THICKNESS:
        raise ShapeFileError(f"{path} is flat (all its vertices lie on one plane): it has no volume")
    V = V - np.array([0.0, 0.0, V[:, 2].min()])
    try:
        hull = ConvexHull(V)
    except QhullError as exc:  # pragma: no cover - flat meshes are caught above
        raise ShapeFileError(f"{path}: no convex hull ({str(exc).splitlines()[0]})") from None
    return MeshGeometry(V, F, V[hull.vertices])


def mesh_geometry(path: str | os.PathLike[str], scale: float = 1.0) -> MeshGeometry:
    """The mesh in ``path`` (STL/OBJ/PLY) scaled by ``scale`` and lifted onto z = 0; read once per file
    version (its path, modification time and size). Raises :class:`ShapeFileError`."""
    path = os.fspath(path)
    _check_file(path)
    return _mesh_geometry(_stamp(path), float(scale))


def mesh_towers(path: str | os.PathLike[str], scale: float, position, yaw: float) -> tuple[dict, ...]:
    """:func:`hull_towers` of the mesh in ``path`` scaled by ``scale`` at world ``position`` (m), ``yaw``
    (rad): box and cylinder obstacles' fields. The towers are found once per file version and scale in
    the mesh's own frame (a hull of thousands of vertices: tens of ms) and only moved to each pose (the
    viewer's drag of a mesh: every frame a new pose)."""
    path = os.fspath(path)
    _check_file(path)
    c, s = math.cos(yaw), math.sin(yaw)
    out = []
    for t in _mesh_towers(_stamp(path), float(scale)):
        x, y = t["position"]
        at = (float(position[0] + c * x - s * y), float(position[1] + s * x + c * y))
        if t["shape"] == "cylinder":
            out.append({**t, "position": at})
        else:
            turned = float(math.remainder(t["yaw"] + yaw, 2.0 * math.pi))
            _, size, turned = _quarter(np.zeros(2), np.asarray(t["size"][:2], dtype=float), turned)
            out.append({**t, "position": at, "size": (float(size[0]), float(size[1]), t["size"][2]), "yaw": turned})
    return tuple(out)


@cached("shapes._mesh_towers", 64, "a mesh's towers in its own frame (a few obstacles' fields) per file stamp and scale")
def _mesh_towers(stamp: tuple[str, int, int], scale: float) -> tuple[dict, ...]:
    return tuple(hull_towers(_mesh_geometry(stamp, scale).hull, (0.0, 0.0), 0.0))


def inflated_pieces(path: str | os.PathLike[str], scale: float, collision: str,
                    padding: float) -> tuple[tuple[np.ndarray, np.ndarray], ...]:
    """:func:`inflated_hull` of each of :func:`mesh_pieces` (vertices, face planes; the mesh's own frame,
    m), found once per file version, scale, collision and padding: the exact engine and the estimate
    read a mesh's inflated pieces again for every place and yaw it takes (read-only arrays)."""
    return _inflated_pieces(_stamp(os.fspath(path)), float(scale), str(collision), float(padding))


@cached("shapes._inflated_pieces", 64,
        "a mesh's inflated convex pieces (vertices, planes) in its own frame per file stamp, scale, collision and padding")
def _inflated_pieces(stamp: tuple[str, int, int], scale: float, collision: str,
                     padding: float) -> tuple[tuple[np.ndarray, np.ndarray], ...]:
    out = []
    for piece in mesh_pieces(stamp[0], scale, collision):
        V, planes = inflated_hull(piece, padding)
        V.setflags(write=False)
        planes.setflags(write=False)
        out.append((V, planes))
    return tuple(out)


#: CoACD's concavity threshold for ``collision: decomposed`` (its default; relative to the mesh's size).
DECOMPOSITION_THRESHOLD = 0.05


def mesh_pieces(path: str | os.PathLike[str], scale: float = 1.0, collision: str = "hull") -> list[np.ndarray]:
    """The convex pieces (each its vertices (k, 3), the mesh's own frame, m) the exact engine checks
    for a mesh: ``"hull"``, its convex hull (one piece: contains the mesh); ``"decomposed"``, CoACD's
    approximate convex decomposition (the pieces follow a concave mesh, within CoACD's concavity
    threshold, so they may leave out slivers of it: not a proof of clearance the way the hull is).
    A decomposition takes seconds: it is kept on disk (the empty-map cache folder, ``mesh-<hash>.npz``,
    keyed by the file's bytes, the scale, the threshold and CoACD's version)."""
    g = mesh_geometry(path, scale)
    if collision == "hull":
        return [g.hull]
    if collision != "decomposed":
        raise ValueError(f"collision must be 'hull' or 'decomposed', not {collision!r}")
    return list(_decomposed(_stamp(os.fspath(path)), float(scale)))


@cached("shapes._decomposed", 32, "a mesh's convex pieces per file stamp and scale")
def _decomposed(stamp: tuple[str, int, int], scale: float) -> tuple[np.ndarray, ...]:
    import hashlib
    from importlib.metadata import version

    from .fileio import default_cache_dir
    from .fileio import load_checked_npz, save_checked_npz

    path = stamp[0]
    g = _mesh_geometry(stamp, scale)
    key = hashlib.sha256(Path(path).read_bytes()).hexdigest()[:16]
    key = hashlib.sha256(f"{key}|{scale!r}|{DECOMPOSITION_THRESHOLD!r}|{version('coacd')}".encode()).hexdigest()[:20]
    cached = default_cache_dir() / f"mesh-{key}.npz"
    z = load_checked_npz(cached)  # checksummed; a damaged file: decomposed again
    if z is not None and {"vertices", "counts"} <= set(z):
        V, counts = z["vertices"], z["counts"]
        if V.ndim == 2 and V.shape[1:] == (3,) and counts.ndim == 1 and np.all(counts >= 4) and counts.sum() == len(V):
            return tuple(np.split(V, np.cumsum(counts)[:-1]))
    import coacd

    coacd.set_log_level("error")
    try:
        parts = coacd.run_coacd(coacd.Mesh(g.vertices, g.faces), threshold=DECOMPOSITION_THRESHOLD, seed=0)
    except Exception as exc:  # CoACD's own failures (e.g. a mesh it cannot repair)
        raise ShapeFileError(f"{path}: CoACD cannot decompose it ({type(exc).__name__}: {exc})".splitlines()[0]) from None
    pieces = tuple(np.asarray(v, dtype=float) for v, _ in parts if len(v) >= 4)
    if not pieces:
        return (g.hull,)
    try:
        cached.parent.mkdir(parents=True, exist_ok=True)
        save_checked_npz(cached, False, vertices=np.vstack(pieces), counts=np.array([len(p) for p in pieces]))
    except OSError:
        pass  # a read-only cache: decompose again next time
    return pieces


def inflated_hull(vertices: np.ndarray, padding: float) -> tuple[np.ndarray, np.ndarray]:
    """The convex hull of ``vertices`` (n, 3) with each face plane moved out by ``padding`` m.

    Returns the inflated hull's vertices (k, 3) and its face planes (F, 4), ``n·x + d <= 0`` inside
    (unit normals, coplanar triangles merged). For a box this is the box with ``padding`` added on each
    side, exactly as the engine pads a box obstacle.
    """
    from scipy.spatial import ConvexHull, HalfspaceIntersection

    hull = ConvexHull(np.asarray(vertices, dtype=float))
    eq = np.unique(np.round(hull.equations, 12), axis=0)
    eq[:, 3] -= padding
    inside = np.asarray(vertices, dtype=float)[hull.vertices].mean(axis=0)
    pts = HalfspaceIntersection(eq, inside).intersections
    return pts, eq


def _oriented_rect(xy: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """The smallest-area rectangle around points ``xy`` (n, 2): centre (2,), full sizes (2,), yaw (rad).

    trimesh's ``bounds.oriented_bounds_2D`` (its steps and arithmetic, on the same qhull hull), written
    here so that a scan's commands need not import trimesh."""
    xy = np.asarray(xy, dtype=float)
    if len(xy) < 3 or np.ptp(xy, axis=0).min() < 1e-9:
        lo, hi = xy.min(axis=0), xy.max(axis=0)
        return 0.5 * (lo + hi), np.maximum(hi - lo, 1e-3), 0.0
    try:
        T, extents = _oriented_bounds_2d(xy)
    except Exception:  # collinear points (qhull cannot hull them): a thin rectangle along their line
        c = xy.mean(axis=0)
        _, _, vt = np.linalg.svd(xy - c, full_matrices=False)
        t = (xy - c) @ vt.T
        lo, hi = t.min(axis=0), t.max(axis=0)
        yaw = float(math.atan2(vt[0, 1], vt[0, 0]))
        centre = c + (0.5 * (lo + hi)) @ vt
        return _quarter(centre, np.maximum(hi - lo, 1e-3), yaw)
    inv = np.linalg.inv(T)
    centre = inv[:2, 2]
    yaw = float(math.atan2(inv[1, 0], inv[0, 0]))
    return _quarter(centre, np.maximum(np.asarray(extents, dtype=float), 1e-3), yaw)


def _planar_matrix(offset=(0.0, 0.0), theta: float = 0.0) -> np.ndarray:
    """trimesh's ``transformations.planar_matrix``: the 3 x 3 transform rotating by ``theta`` (rad) and
    then moving by ``offset`` (m)."""
    T = np.eye(3, dtype=np.float64)
    s, c = np.sin(float(theta)), np.cos(float(theta))
    T[0, :2] = [c, s]
    T[1, :2] = [-s, c]
    T[:2, 2] = np.asarray(offset, dtype=np.float64)
    return T


def _oriented_bounds_2d(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """trimesh 5.2's ``bounds.oriented_bounds_2D(points)`` (qhull options ``QbB``): the transform that
    centres the smallest-area rectangle around ``points`` (n, 2) on the origin, and its sides."""
    from scipy.spatial import ConvexHull

    convex = ConvexHull(points, qhull_options="QbB")
    hull_edges = convex.points[convex.simplices]
    hull_points = convex.points[convex.vertices]
    edge_vectors = hull_edges[:, 1] - hull_edges[:, 0]
    edge_norm = np.sqrt(np.dot(edge_vectors**2, [1, 1]))
    edge_nonzero = edge_norm > 1e-10
    edge_vectors = edge_vectors[edge_nonzero] / edge_norm[edge_nonzero].reshape((-1, 1))
    perp_vectors = np.fliplr(edge_vectors) * [-1.0, 1.0]
    x = np.dot(edge_vectors, hull_points.T)
    y = np.dot(perp_vectors, hull_points.T)
    bounds = np.column_stack((x.min(axis=1), y.min(axis=1), x.max(axis=1), y.max(axis=1)))
    extents = np.diff(bounds.reshape((-1, 2, 2)), axis=1).reshape((-1, 2))
    area = np.prod(extents, axis=1)
    area_min = area.argmin()
    rectangle = extents[area_min]
    offset = -bounds[area_min][:2] - (rectangle * 0.5)
    theta = np.arctan2(*edge_vectors[area_min][::-1])
    transform = _planar_matrix(offset, theta)
    if rectangle[1] > rectangle[0]:
        transform = np.dot(_planar_matrix(theta=np.pi / 2), transform)
        rectangle = rectangle[::-1]
    return transform, rectangle


def _quarter(centre: np.ndarray, size: np.ndarray, yaw: float) -> tuple[np.ndarray, np.ndarray, float]:
    """The same rectangle with its yaw in [-π/4, π/4] (sides swapped by each quarter turn)."""
    quarter = int(np.round(yaw / (np.pi / 2)))
    yaw -= quarter * np.pi / 2
    if quarter % 2:
        size = size[::-1].copy()
    return centre, size, yaw


def box_proxy(xy: np.ndarray, height: float) -> dict:
    """A box obstacle's fields (a dict for :class:`~ease_of_reach.scene.BoxObstacle`) around the world
    footprint points ``xy`` (n, 2), m, of the given height above the table top (m)."""
    centre, size, yaw = _oriented_rect(xy)
    return {"shape": "box", "position": (float(centre[0]), float(centre[1])),
            "size": (float(size[0]), float(size[1]), max(float(height), 1e-3)), "yaw": yaw}


#: How many slabs of its height a mesh's convex hull is cut into for the estimate (:func:`hull_towers`):
#: a fixed choice, not fitted to any scene family (docs/SCENES.md, "Meshes").
TOWER_SLABS = 4


def hull_towers(hull: np.ndarray, position, yaw: float, slabs: int = TOWER_SLABS) -> list[dict]:
    """Box and upright cylinder obstacles' fields (dicts for :class:`~ease_of_reach.scene.BoxObstacle`,
    :class:`~ease_of_reach.scene.CylinderObstacle`) whose union holds a mesh's convex hull (its vertices
    ``hull`` (h, 3) in its own frame, m, lowest point on z = 0, the table top), standing at world
    ``position`` (m) turned by ``yaw`` (rad). The hull is cut at ``slabs`` equal heights; each slab's part
    (its polytope: the hull's vertices in it and its edges' crossings of the two cuts) gets the smaller
    of the smallest rectangle and the smallest circle around its footprint, standing from the table top
    to the slab's top: a tower. A tower that the next (taller) tower holds adds nothing and is left out
    (a prism is one tower). Every point of the hull lies in its slab's tower, so the towers are a
    conservative reading of the hull, as the one bounding box is, with much less to spare where the
    mesh narrows upwards or is round (a cone's box is 3.8 times its hull, its four cylinders 1.4 times)."""
    from scipy.spatial import ConvexHull

    V = np.asarray(hull, dtype=float)
    H = float(V[:, 2].max())
    c, s = math.cos(yaw), math.sin(yaw)

    def world(xy):
        return np.column_stack([position[0] + c * xy[:, 0] - s * xy[:, 1], position[1] + s * xy[:, 0] + c * xy[:, 1]])

    try:
        tri = ConvexHull(V).simplices
    except Exception:  # a flat hull (qhull cannot hull it): its bounding box
        return [box_proxy(world(V[:, :2]), H)]
    E = np.unique(np.sort(np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [0, 2]]]), axis=1), axis=0)
    a, b = V[E[:, 0]], V[E[:, 1]]
    cuts = H * np.arange(slabs + 1) / slabs
    cuts[-1] = H
    parts = []
    for j in range(slabs):
        lo, hi = cuts[j], cuts[j + 1]
        pts = [V[(V[:, 2] >= lo) & (V[:, 2] <= hi), :2]]
        for z in (lo, hi):
            cross = (np.minimum(a[:, 2], b[:, 2]) < z) & (np.maximum(a[:, 2], b[:, 2]) > z)
            t = (z - a[cross, 2]) / (b[cross, 2] - a[cross, 2])
            pts.append(a[cross, :2] + t[:, None] * (b[cross, :2] - a[cross, :2]))
        xy = world(np.concatenate(pts))
        if not len(xy):
            continue
        box = box_proxy(xy, hi)
        centre, radius = enclosing_circle(xy)
        if math.pi * radius * radius < box["size"][0] * box["size"][1]:
            parts.append({"shape": "cylinder", "position": (float(centre[0]), float(centre[1])),
                          "radius": max(float(radius), 1e-3), "height": max(float(hi), 1e-3)})
        else:
            parts.append(box)
    return [t for j, t in enumerate(parts) if not (j + 1 < len(parts) and _footprint_holds(parts[j + 1], t))]


def polytope_towers(V: np.ndarray, slabs: int | None = None) -> tuple[list, list]:
    """``(boxes, cylinders)`` whose union holds the convex polytope of vertices ``V`` (k, 3), m, in the same
    frame: the towers (:func:`~ease_of_reach.shapes.hull_towers`) of the polytope itself, each from its
    lowest point up to its slab's top; a box ``(R (3, 3), centre (3,), half sizes (3,))``, a cylinder
    about z ``(centre (3,), radius, half height)``. For the compiled pass's sphere test of a kind-2 probe
    (a sphere that misses them misses the polytope)."""
    V = np.asarray(V, dtype=float)
    z0 = float(V[:, 2].min())
    boxes, cylinders = [], []
    for t in hull_towers(V - [0.0, 0.0, z0], (0.0, 0.0), 0.0, TOWER_SLABS if slabs is None else slabs):
        h = float(t["height"] if t["shape"] == "cylinder" else t["size"][2])
        x, y = map(float, t["position"])
        if t["shape"] == "cylinder":
            cylinders.append((np.array([x, y, z0 + 0.5 * h]), float(t["radius"]), 0.5 * h))
        else:
            c, s = np.cos(t["yaw"]), np.sin(t["yaw"])
            boxes.append((np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]), np.array([x, y, z0 + 0.5 * h]),
                          np.array([0.5 * float(t["size"][0]), 0.5 * float(t["size"][1]), 0.5 * h])))
    return boxes, cylinders


def enclosing_circle(xy: np.ndarray) -> tuple[np.ndarray, float]:
    """The smallest circle around points ``xy`` (n, 2), m: centre (2,) and radius (m), its radius raised by
    1e-9 m so that rounding leaves no point outside (Welzl's algorithm, iterative, points in a fixed
    pseudo-random order: the same circle every time)."""
    P = np.asarray(xy, dtype=float)[np.random.default_rng(0).permutation(len(xy))]

    def circle2(p, q):
        return 0.5 * (p + q), 0.5 * float(np.hypot(*(p - q)))

    def circle3(p, q, r):
        ax, ay = q - p
        bx, by = r - p
        d = 2.0 * (ax * by - ay * bx)
        if abs(d) < 1e-18:  # (nearly) on one line: the widest pair's circle
            return max((circle2(p, q), circle2(p, r), circle2(q, r)), key=lambda cr: cr[1])
        ux = (by * (ax * ax + ay * ay) - ay * (bx * bx + by * by)) / d
        uy = (ax * (bx * bx + by * by) - bx * (ax * ax + ay * ay)) / d
        return p + np.array([ux, uy]), float(np.hypot(ux, uy))

    def inside(cr, p):
        return np.hypot(*(p - cr[0])) <= cr[1] * (1.0 + 1e-12) + 1e-12

    cr = (P[0], 0.0)
    for i in range(1, len(P)):
        if inside(cr, P[i]):
            continue
        cr = (P[i], 0.0)
        for j in range(i):
            if inside(cr, P[j]):
                continue
            cr = circle2(P[i], P[j])
            for k in range(j):
                if not inside(cr, P[k]):
                    cr = circle3(P[i], P[j], P[k])
    centre, radius = cr
    radius = max(radius, float(np.hypot(*(P - centre).T).max()))  # every point, after the rounding
    return np.asarray(centre, dtype=float), radius + 1e-9


def _footprint_holds(outer: dict, inner: dict, tol: float = 1e-9) -> bool:
    """Whether obstacle ``outer``'s footprint (a box's rectangle or a cylinder's circle; fields as
    :func:`hull_towers` gives them) holds ``inner``'s."""
    def corners(box):
        (x, y), (w, d), t = box["position"], box["size"][:2], box["yaw"]
        u = np.array([[1, 1], [1, -1], [-1, 1], [-1, -1]]) * 0.5 * np.array([w, d])
        ct, st = math.cos(t), math.sin(t)
        return np.column_stack([x + ct * u[:, 0] - st * u[:, 1], y + st * u[:, 0] + ct * u[:, 1]])

    if outer["shape"] == "cylinder":
        o = np.asarray(outer["position"], dtype=float)
        if inner["shape"] == "cylinder":
            return float(np.hypot(*(np.asarray(inner["position"]) - o))) + inner["radius"] <= outer["radius"] + tol
        return bool(np.all(np.hypot(*(corners(inner) - o).T) <= outer["radius"] + tol))
    (x, y), (w, d), t = outer["position"], outer["size"][:2], outer["yaw"]
    ct, st = math.cos(t), math.sin(t)
    if inner["shape"] == "cylinder":
        px, py = inner["position"][0] - x, inner["position"][1] - y
        r = inner["radius"]
        return abs(ct * px + st * py) + r <= 0.5 * w + tol and abs(-st * px + ct * py) + r <= 0.5 * d + tol
    p = corners(inner) - (x, y)
    lx, ly = ct * p[:, 0] + st * p[:, 1], -st * p[:, 0] + ct * p[:, 1]
    return bool(np.all(np.abs(lx) <= 0.5 * w + tol) and np.all(np.abs(ly) <= 0.5 * d + tol))


# ---------------------------------------------------------------------------------------------
# Point clouds.
# ---------------------------------------------------------------------------------------------


def _pcd_header(path: str) -> tuple[dict[str, list[str]], int]:
    """The PCD header's fields ({"POINTS": ["1000"], ...}) and the byte offset of its data."""
    with open(path, "rb") as f:
        head = f.read(65536)
    fields: dict[str, list[str]] = {}
    offset = 0
    for raw in head.split(b"\n"):
        offset += len(raw) + 1
        line = raw.decode("ascii", "replace").strip()
        if not line or line.startswith("#"):
            continue
        key, *values = line.split()
        fields[key.upper()] = values
        if key.upper() == "DATA":
            return fields, offset
    raise ShapeFileError(f"{path}: not a PCD file (no DATA line in its header)")


def _ply_vertex_count(path: str) -> int | None:
    """The vertex count a PLY header states (``element vertex N``), or None where it states none readable."""
    try:
        with open(path, "rb") as f:
            for _ in range(256):
                line = f.readline(1024)
                if not line:
                    return None
                words = line.split()
                if words[:2] == [b"element", b"vertex"] and len(words) == 3:
                    return int(words[2])
                if words[:1] == [b"end_header"]:
                    return None
    except (OSError, ValueError):
        return None
    return None


def _pcd_points(path: str) -> int:
    """How many points the PCD header counts (``POINTS``, else ``WIDTH`` x ``HEIGHT``); a binary file must
    hold all their bytes (the PCD reader takes fewer points from a cut-short file, or none, silently)."""
    fields, offset = _pcd_header(path)
    try:
        n = int(fields["POINTS"][0]) if "POINTS" in fields else int(fields["WIDTH"][0]) * int(fields["HEIGHT"][0])
        data = fields["DATA"][0].lower()
        held = n
        if data == "binary":
            counts = fields.get("COUNT", ["1"] * len(fields["SIZE"]))
            step = sum(int(a) * int(c) for a, c in zip(fields["SIZE"], counts))
            held = (os.path.getsize(path) - offset) // step if step > 0 else n
    except (KeyError, IndexError, TypeError, ValueError):
        raise ShapeFileError(f"{path}: not a valid PCD header (POINTS, WIDTH, HEIGHT, SIZE or DATA missing or "
                             "not a number)") from None
    if n < 0:
        raise ShapeFileError(f"{path}: not a valid PCD header (POINTS {n})")
    if held < n:
        raise ShapeFileError(f"{path}: cut short: its header counts {n:,} points (POINTS), its data holds {held:,}")
    return n


def read_points(path: str | os.PathLike[str]) -> np.ndarray:
    """The points (n, 3), float64, m, of a PLY (trimesh: a cloud, or a mesh's vertices) or PCD
    (pypcd4: its x, y, z fields) file. Raises :class:`ShapeFileError`."""
    path = os.fspath(path)
    _check_file(path)
    suffix = os.path.splitext(path)[1].lower()
    if suffix == ".pcd":
        try:
            from pypcd4 import PointCloud

            n_header = _pcd_points(path)
            pc = PointCloud.from_path(path)
            fields = tuple(pc.fields)
            if not {"x", "y", "z"} <= set(fields):
                raise ShapeFileError(f"{path} has no x, y, z fields (fields: {', '.join(fields)})")
            arr = np.asarray(pc.numpy(("x", "y", "z")), dtype=float)
        except ShapeFileError:
            raise
        except Exception as exc:
            raise ShapeFileError(" ".join(f"cannot read {path} as a PCD file ({type(exc).__name__}: {exc})".split())) from None
        if len(arr.reshape(-1, 3)) != n_header:
            raise ShapeFileError(f"{path}: its header counts {n_header:,} points (POINTS), its data holds "
                                 f"{len(arr.reshape(-1, 3)):,}: cut short or damaged")
    elif suffix == ".ply":
        arr = _binary_ply_vertices(path)
        if arr is None:  # ASCII, or a layout the direct reader does not take: trimesh
            import trimesh

            try:
                loaded = trimesh.load(path, process=False)
            except Exception as exc:
                raise ShapeFileError(f"cannot read {path} as a PLY file ({type(exc).__name__}: {exc})".splitlines()[0]) from None
            verts = getattr(loaded, "vertices", None)
            if verts is None:
                raise ShapeFileError(f"{path} has no vertices")
            arr = np.asarray(verts, dtype=float)
            counted = _ply_vertex_count(path)
            if counted is not None and len(arr.reshape(-1, 3)) < counted:  # trimesh reads what there is, silently
                raise ShapeFileError(f"{path}: cut short: its header counts {counted:,} vertices (element vertex), "
                                     f"its data holds {len(arr.reshape(-1, 3)):,}")
    else:
        raise ShapeFileError(f"{path}: a point cloud must be a .ply or .pcd file (got {suffix or 'no suffix'!r})")
    arr = arr.reshape(-1, 3)
    if len(arr) == 0:
        raise ShapeFileError(f"{path} has no points")
    finite = np.isfinite(arr).all(axis=1)
    if not finite.any():
        raise ShapeFileError(f"{path} has no finite points")
    return arr[finite]  # a depth camera's invalid returns (NaN) are dropped


def unique_rows(rows: np.ndarray, return_inverse: bool = False):
    """``np.unique(rows, axis=0)`` (and its ``return_inverse``) of integer rows (n, d): the same sorted
    rows, each row packed into one int64 and sorted as such (tens of times faster than NumPy's
    ``unique`` along an axis, or its hash table for many distinct values); NumPy's own where the rows'
    span does not fit an int64."""
    a = np.asarray(rows)
    if a.ndim != 2 or a.dtype.kind != "i" or len(a) == 0 or a.shape[1] == 0:
        return np.unique(a, axis=0, return_inverse=return_inverse)
    a = a.astype(np.int64, copy=False)
    lo, hi = a.min(axis=0), a.max(axis=0)
    if float(np.prod(hi.astype(float) - lo.astype(float) + 1.0)) >= 2.0**62:
        return np.unique(a, axis=0, return_inverse=return_inverse)
    span = hi - lo + 1
    key = a[:, 0] - lo[0]
    for j in range(1, a.shape[1]):
        key = key * span[j] + (a[:, j] - lo[j])
    if return_inverse:
        order = np.argsort(key, kind="stable")
        key = key[order]
    else:
        key = np.sort(key)
    first = np.empty(len(key), dtype=bool)
    first[0] = True
    np.not_equal(key[1:], key[:-1], out=first[1:])
    u = key[first]
    out = np.empty((len(u), a.shape[1]), dtype=np.int64)
    for j in range(a.shape[1] - 1, 0, -1):
        u, out[:, j] = np.divmod(u, span[j])
        out[:, j] += lo[j]
    out[:, 0] = u + lo[0]
    if not return_inverse:
        return out
    inverse = np.empty(len(a), dtype=np.intp)
    inverse[order] = np.cumsum(first) - 1
    return out, inverse


#: PLY's scalar types, as NumPy's (without the byte order).
_PLY_TYPES = {"char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1", "short": "i2", "int16": "i2",
              "ushort": "u2", "uint16": "u2", "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
              "float": "f4", "float32": "f4", "double": "f8", "float64": "f8"}


def _binary_ply_vertices(path: str) -> np.ndarray | None:
    """The x, y, z (n, 3) float64 of a binary PLY whose first element is its vertices with scalar
    properties only (a depth camera's cloud, or what :func:`write_ply_points` writes), read directly
    (trimesh's import costs a process a tenth of a second); None for any other file, which trimesh
    reads (and names what is wrong with it)."""
    with open(path, "rb") as f:
        head = f.read(65536)
        end = head.find(b"end_header")
        if not head.startswith(b"ply") or end < 0:
            return None
        nl = head.find(b"\n", end)
        if nl < 0:
            return None
        lines = head[:end].decode("ascii", "replace").splitlines()
        order, fields, count, element = None, [], None, None
        for line in lines[1:]:
            words = line.split()
            if not words or words[0] in ("comment", "obj_info"):
                continue
            if words[0] == "format" and len(words) >= 2:
                order = {"binary_little_endian": "<", "binary_big_endian": ">"}.get(words[1])
            elif words[0] == "element" and len(words) == 3:
                if element is not None:
                    break  # the vertices come first; what follows them (faces) is not read
                element = words[1]
                try:
                    count = int(words[2])
                except ValueError:
                    return None
            elif words[0] == "property" and element == "vertex":
                if len(words) != 3 or words[1] not in _PLY_TYPES:
                    return None  # a list property, or a type this reader does not know
                fields.append((words[2], order + _PLY_TYPES[words[1]] if order else ""))
        names = [n for n, _ in fields]
        if (order is None or element != "vertex" or not count or count < 0 or len(set(names)) != len(names)
                or not {"x", "y", "z"} <= set(names)):
            return None
        dtype = np.dtype(fields)
        f.seek(nl + 1)
        data = f.read(count * dtype.itemsize)
    if len(data) < count * dtype.itemsize:
        return None  # cut short: trimesh says so
    v = np.frombuffer(data, dtype=dtype, count=count)
    return np.column_stack([v["x"], v["y"], v["z"]]).astype(float)


def write_ply_points(path: str | os.PathLike[str], points: np.ndarray) -> None:
    """Write ``points`` (n, 3), m, to ``path`` as a binary little-endian PLY of float32 x, y, z (the
    layout trimesh writes for a cloud, read back by :func:`read_points`). The caller makes it atomic."""
    pts = np.ascontiguousarray(np.asarray(points, dtype=float).reshape(-1, 3), dtype="<f4")
    header = (f"ply\nformat binary_little_endian 1.0\ncomment ease_of_reach\nelement vertex {len(pts)}\n"
              "property float x\nproperty float y\nproperty float z\nend_header\n")
    with open(path, "wb") as f:
        f.write(header.encode("ascii"))
        f.write(pts.tobytes())


def voxel_keys(points: np.ndarray, resolution: float) -> np.ndarray:
    """The distinct voxels (k, 3) int64 of size ``resolution`` m holding ``points`` (n, 3)."""
    return unique_rows(np.floor(points / resolution).astype(np.int64))


def dilate(keys: np.ndarray, k: int) -> np.ndarray:
    """Voxels ``keys`` (n, 3) and every voxel within ``k`` of one of them along each axis."""
    if k <= 0:
        return keys
    r = np.arange(-k, k + 1)
    offs = np.stack(np.meshgrid(r, r, r, indexing="ij"), axis=-1).reshape(-1, 3)
    return unique_rows((keys[:, None, :] + offs[None, :, :]).reshape(-1, 3))


def inflate(points: np.ndarray, keys: np.ndarray, resolution: float, padding: float) -> np.ndarray:
    """The voxels (int64 (k, 3), side ``resolution`` m) that come within ``padding`` m of a point of
    ``points`` (n, 3), m; ``keys`` are the points' own voxels (:func:`voxel_keys`).

    A voxel is kept when its cube's distance to some point is at most ``padding``: the union of the
    points' padding balls is inside the kept voxels, and a kept voxel reaches at most one voxel
    diagonal beyond it (against two voxels along each axis for a plain dilation of the voxels).
    An offset from a point's own voxel whose cube is within the padding of every place in that voxel
    is taken for each occupied voxel at once; one beyond the padding from every place is never taken;
    only those between are tested point by point.
    """
    if padding <= 0:
        return keys
    k = int(math.ceil(padding / resolution - 1e-9))
    r = np.arange(-k, k + 1)
    offs = np.stack(np.meshgrid(r, r, r, indexing="ij"), axis=-1).reshape(-1, 3)
    # per axis, a point of its own voxel is 0 .. |o| voxels from the cube at offset o (|o| - 1 .. |o|
    # for o != 0); the margin keeps the two sure classes clear of the test's rounding
    far = (np.abs(offs) * resolution) ** 2
    near_ = (np.maximum(np.abs(offs) - 1, 0) * resolution) ** 2
    pad2 = padding * padding
    sure = far.sum(axis=1) <= pad2 * (1.0 - 1e-9)
    test = ~sure & (near_.sum(axis=1) <= pad2 * (1.0 + 1e-9))
    pk = np.floor(points / resolution).astype(np.int64)
    own = unique_rows(pk)
    out = [keys, (own[:, None, :] + offs[sure][None, :, :]).reshape(-1, 3)]
    # the offsets between: each point against each of their cubes (in chunks of about 4 million
    # candidates: bounded memory at any resolution)
    offs = offs[test]
    if len(offs):
        chunk = max(1, 4_000_000 // len(offs))
        for a in range(0, len(points), chunk):
            p, base = points[a:a + chunk], pk[a:a + chunk]
            cand = base[:, None, :] + offs[None, :, :]  # (n, m, 3)
            lo = cand * resolution
            gap = np.maximum(np.maximum(lo - p[:, None, :], p[:, None, :] - (lo + resolution)), 0.0)
            near = (gap * gap).sum(axis=2) <= pad2
            out.append(cand[near])
    return unique_rows(np.concatenate(out))


@dataclass(frozen=True, eq=False)
class PointsGeometry:
    """A point-cloud obstacle (world frame, m): its points above the table top and their voxels."""

    points: np.ndarray  # (n, 3) the points kept (above the table top), voxel-downsampled if many
    resolution: float  # voxel side (m)
    keys: np.ndarray  # (k, 3) int64 occupied voxels (undilated)
    clusters: tuple[np.ndarray, ...]  # per cluster, the indices into points
    table_height: float
    #: how far (m) a point of the file may be from the points kept (half a voxel diagonal when the
    #: cloud was downsampled to voxel centres, else 0): added to the padding
    spread: float = 0.0

    def voxel_centres(self, padding: float) -> np.ndarray:
        """Centres (m, (k, 3)) of the voxels that meet some point's ball of radius ``padding`` m: the
        cloud inflated as the engine inflates every obstacle, rounded up to whole voxels."""
        return (inflate(self.points, self.keys, self.resolution, padding + self.spread) + 0.5) * self.resolution

    def proxies(self) -> list[dict]:
        """One box per cluster (:func:`box_proxy`) around its points, computed once: what the wheelchair's
        footprint must not overlap and what the plots draw."""
        if "_proxies" not in self.__dict__:
            boxes = []
            for idx in self.clusters:
                p = self.points[idx]
                boxes.append(box_proxy(p[:, :2], float(p[:, 2].max()) - self.table_height))
            object.__setattr__(self, "_proxies", tuple(boxes))
        return [dict(b) for b in self.__dict__["_proxies"]]

    def estimate_proxies(self, padding: float = 0.01, keep_out: tuple = ()) -> list[dict]:
        """Boxes and upright cylinders that, padded as the estimate pads them (sides and radius moved out by
        ``padding`` m, the exact engine's default and the shipped models': another padding is not what they
        were built for), hold the exact engine's voxels of the cloud (:meth:`voxel_centres` at that padding),
        m, rad: what the default estimate reads (its body check and blocking). Per cluster, the least in volume
        (each shape more counted :data:`CLOUD_CUT_GAIN` of it) of four readings: its :meth:`proxies` box grown
        to the voxels' reach along its sides and its top; one cylinder around the voxel columns
        (:func:`column_cylinder`); the columns' height map cut into at most :data:`CLOUD_BOXES` boxes along
        the world axes (:func:`column_boxes`), each as high as its highest column (two objects closer than
        two voxels are one cluster, and one box around both stood as high as the taller over the gap and the
        lower one: a scan of Table 1's scene 2, its two boxes 18 and 33 cm high were one 62 x 37 x 34 cm box);
        the towers of the columns' hull (:func:`column_towers`). The
        box around the points alone left the voxels' last part out (up to a voxel side), and with it the
        collisions an arm's home makes there (a base 6 cm from a cloud estimated 0.80 where the engine
        finds every direction in collision). ``keep_out``: discs ``(x, y, radius)``, m (the scene's
        targets): a reading whose shapes cover one is taken only where every reading does, after the
        columns were cut (up to :data:`CLOUD_KEEP_OUT_BOXES` boxes) until none does, if they can be (a
        cluster of several objects beside the cup read as one box over the cup made every grasp lost)."""
        keep_out = tuple(tuple(float(v) for v in d) for d in keep_out)
        key = f"_estimate_proxies_{float(padding)!r}_{keep_out!r}"
        if key not in self.__dict__:
            r = self.resolution
            boxes = []
            for ci, (idx, b) in enumerate(zip(self.clusters, self.proxies())):
                k0, H = self._columns(ci, padding)
                c, s = math.cos(b["yaw"]), math.sin(b["yaw"])
                xy = column_outline(k0, H, r)
                pu, pv = xy @ [c, s], xy @ [-s, c]  # the columns' reach along the box's sides (plus 1e-9 m)
                hi_u, lo_u, hi_v, lo_v = pu.max() + 1e-9, pu.min() - 1e-9, pv.max() + 1e-9, pv.min() - 1e-9
                top = float(H.max()) - self.table_height - padding  # the highest column's top
                uc, vc = 0.5 * (hi_u + lo_u), 0.5 * (hi_v + lo_v)
                one = {**b, "position": (float(c * uc - s * vc), float(s * uc + c * vc)),
                       "size": (max(hi_u - lo_u - 2 * padding, 1e-3), max(hi_v - lo_v - 2 * padding, 1e-3),
                                max(top + 1e-9, 1e-3))}
                options = [[one], [column_cylinder(k0, H, r, padding, self.table_height)],
                           column_boxes(k0, H, r, padding, self.table_height),
                           column_towers(k0, H, r, padding, self.table_height)]
                clear = [o for o in options if not _covers(o, keep_out)]
                if not clear:
                    cut = column_boxes(k0, H, r, padding, self.table_height, CLOUD_KEEP_OUT_BOXES, 0.0, keep_out)
                    clear = [cut] if not _covers(cut, keep_out) else options
                # the least volume, each shape more counted CLOUD_CUT_GAIN of it (a new scene's estimate pays
                # per shape)
                boxes.extend(min(clear, key=lambda o: _volume(o) * (1.0 + CLOUD_CUT_GAIN * (len(o) - 1))))
            object.__setattr__(self, key, tuple(boxes))
        return [dict(b) for b in self.__dict__[key]]

    def _columns(self, cluster: int, padding: float) -> tuple[np.ndarray, np.ndarray]:
        """:func:`cloud_columns` of cluster ``cluster`` at ``padding`` m (plus :attr:`spread`), computed once (a
        target moved in the viewer reads the same columns)."""
        key = f"_columns_{cluster}_{float(padding)!r}"
        if key not in self.__dict__:
            object.__setattr__(self, key, cloud_columns(self.points[self.clusters[cluster]], self.resolution,
                                                        padding + self.spread))
        return self.__dict__[key]


#: At most this many boxes a cluster of a cloud for the estimates (:func:`column_boxes`): a fixed choice
#: (each box is one obstacle more for a new scene's estimate, 1-2 ms), not fitted to any scene family.
CLOUD_BOXES = 4
#: A cut of the columns' height map is kept where it lowers the boxes' volume by at least this fraction.
CLOUD_CUT_GAIN = 0.15


#: The most boxes the columns of a cluster are cut into to keep its shapes off a target (``keep_out``).
CLOUD_KEEP_OUT_BOXES = 16


def _covers(shapes_: list[dict], discs: tuple) -> bool:
    """Whether a standing box or cylinder of ``shapes_`` reaches into a disc ``(x, y, radius)``, m, of ``discs``."""
    for x, y, rad in discs:
        for b in shapes_:
            dx, dy = x - b["position"][0], y - b["position"][1]
            if b["shape"] == "cylinder":
                if math.hypot(dx, dy) < b["radius"] + rad:
                    return True
                continue
            c, s = math.cos(b["yaw"]), math.sin(b["yaw"])
            u, v = abs(c * dx + s * dy) - 0.5 * b["size"][0], abs(-s * dx + c * dy) - 0.5 * b["size"][1]
            if math.hypot(max(u, 0.0), max(v, 0.0)) < rad:
                return True
    return False


def _volume(shapes_: list[dict], step: float = 0.005) -> float:
    """The volume (m^3) of the union of standing boxes and cylinders (fields as :func:`box_proxy` gives
    them, each from the table top up), each grown by nothing: the tallest at each point of a ``step`` m
    grid over their footprints, summed (towers stand one inside the other: their own volumes overlap)."""
    ext = []
    for b in shapes_:
        R = b["radius"] if b["shape"] == "cylinder" else 0.5 * math.hypot(b["size"][0], b["size"][1])
        ext.append((b["position"][0] - R, b["position"][0] + R, b["position"][1] - R, b["position"][1] + R))
    ext = np.array(ext)
    xs = np.arange(ext[:, 0].min(), ext[:, 1].max() + step, step) + 0.5 * step
    ys = np.arange(ext[:, 2].min(), ext[:, 3].max() + step, step) + 0.5 * step
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    top = np.zeros(X.shape)
    for b in shapes_:
        dx, dy = X - b["position"][0], Y - b["position"][1]
        if b["shape"] == "cylinder":
            inside, h = dx * dx + dy * dy <= b["radius"] ** 2, b["height"]
        else:
            c, s = math.cos(b["yaw"]), math.sin(b["yaw"])
            inside = (np.abs(c * dx + s * dy) <= 0.5 * b["size"][0]) & (np.abs(-s * dx + c * dy) <= 0.5 * b["size"][1])
            h = b["size"][2]
        top = np.where(inside, np.maximum(top, h), top)
    return float(top.sum() * step * step)


def cloud_columns(points: np.ndarray, resolution: float, reach: float) -> tuple[np.ndarray, np.ndarray]:
    """The voxel columns of the cubes (side ``resolution`` m, on the world grid) within ``reach`` m of
    ``points`` (n, 3), m (:func:`inflate`'s rule): ``(k0, H)``, ``H[i, j]`` the top (m, world) of column
    ``k0 + (i, j)`` (its highest such cube's top), 0 where it has none."""
    r = resolution
    m = int(math.ceil(reach / r - 1e-9))
    o = np.arange(-m, m + 1)
    offs = np.stack(np.meshgrid(o, o, indexing="ij"), axis=-1).reshape(-1, 2)
    keys, tops = [], []
    chunk = max(1, 2_000_000 // len(offs))
    for a in range(0, len(points), chunk):
        p = points[a:a + chunk]
        k = np.floor(p[:, :2] / r).astype(np.int64)[:, None, :] + offs[None]  # (n, w, 2) columns
        lo = k * r
        gap = np.maximum(np.maximum(lo - p[:, None, :2], p[:, None, :2] - (lo + r)), 0.0)
        g2 = (gap * gap).sum(axis=2)
        kept = g2 <= reach * reach * (1.0 + 1e-9)
        # the highest cube of the column within reach of the point: its z gap at most sqrt(reach^2 - g2)
        dz = np.sqrt(np.maximum(reach * reach * (1.0 + 1e-9) - g2, 0.0))
        top = (np.floor((p[:, None, 2] + dz) / r) + 1) * r
        keys.append(k[kept])
        tops.append(top[kept])
    keys, tops = np.concatenate(keys), np.concatenate(tops)
    k0 = keys.min(axis=0)
    H = np.zeros(tuple(keys.max(axis=0) - k0 + 1))
    np.maximum.at(H, tuple((keys - k0).T), tops)
    return k0, H


def _column_corners(k0: np.ndarray, ij: np.ndarray, resolution: float) -> np.ndarray:
    """(4n, 2): the corners (m, world xy) of the squares of columns ``k0 + ij`` (ij (n, 2))."""
    sq = np.array([[0, 0], [0, 1], [1, 0], [1, 1]])
    return ((k0[None, None, :] + ij[:, None, :] + sq[None]) * resolution).reshape(-1, 2)


def column_outline(k0: np.ndarray, H: np.ndarray, resolution: float, rect: tuple | None = None) -> np.ndarray:
    """The corners (k, 2), m, of the convex hull of the squares of the columns ``(k0, H)`` (:func:`cloud_columns`)
    that have a cube, those within ``rect`` ``(a, b, c, d)`` (``H[a:b, c:d]``) alone if given: what holds
    them (every corner where qhull cannot hull them)."""
    from scipy.spatial import ConvexHull

    a, b, c, d = rect if rect is not None else (0, H.shape[0], 0, H.shape[1])
    xy = _column_corners(k0, np.argwhere(H[a:b, c:d] > 0) + [a, c], resolution)
    try:
        return xy[ConvexHull(xy).vertices]
    except Exception:  # (collinear corners)
        return xy


def column_cylinder(k0: np.ndarray, H: np.ndarray, resolution: float, padding: float, table_height: float) -> dict:
    """One upright cylinder that, padded by ``padding`` m, holds the columns ``(k0, H)`` (:func:`cloud_columns`)
    standing on the table top at ``table_height`` m: the smallest circle around their squares, as high as
    the highest, less the padding."""
    centre, radius = enclosing_circle(column_outline(k0, H, resolution))  # the hull's corners hold the circle
    return {"shape": "cylinder", "position": (float(centre[0]), float(centre[1])),
            "radius": max(float(radius) - padding, 1e-3),
            "height": max(float(H.max()) - table_height - padding + 1e-9, 1e-3)}


def column_towers(k0: np.ndarray, H: np.ndarray, resolution: float, padding: float, table_height: float) -> list[dict]:
    """:func:`hull_towers` of the convex hull of the columns ``(k0, H)`` (:func:`cloud_columns`; each a prism
    from the table top at ``table_height`` m to its top), each tower less ``padding`` m on every side and
    on its top (the estimate pads it back): towers that, padded, hold the columns."""
    from scipy.spatial import ConvexHull

    ij = np.argwhere(H > 0)
    xy = _column_corners(k0, ij, resolution)
    top = np.repeat(H[ij[:, 0], ij[:, 1]] - table_height, 4)
    V = np.vstack([np.column_stack([xy, top]), np.column_stack([xy, np.zeros(len(xy))])])
    V = V[ConvexHull(V).vertices]  # the same hull and towers, from its corners alone
    out = []
    for t in hull_towers(V, (0.0, 0.0), 0.0):
        if t["shape"] == "cylinder":
            out.append({**t, "radius": max(float(t["radius"]) - padding, 1e-3),
                        "height": max(float(t["height"]) - padding + 1e-9, 1e-3)})
        else:
            sx, sy, sz = t["size"]
            out.append({**t, "size": (max(float(sx) - 2 * padding, 1e-3), max(float(sy) - 2 * padding, 1e-3),
                                      max(float(sz) - padding + 1e-9, 1e-3))})
    return out


def column_boxes(k0: np.ndarray, H: np.ndarray, resolution: float, padding: float, table_height: float,
                 most: int | None = None, gain: float | None = None, keep_out: tuple = ()) -> list[dict]:
    """Boxes along the world axes (yaw 0) that, each grown by ``padding`` m on every side, hold the columns
    ``(k0, H)`` (:func:`cloud_columns`) standing on the table top at ``table_height`` m: the columns'
    height map, whose rectangle is cut in two where that lowers the boxes' summed volume (area x highest
    column) by at least ``gain`` (:data:`CLOUD_CUT_GAIN`), the best cut first, until ``most``
    (:data:`CLOUD_BOXES`) boxes. Each piece is the least in footprint of its columns' rectangle along the
    axes, their smallest turned rectangle and their smallest circle (less the padding), as high as the
    highest of them (less the padding). With ``keep_out`` (discs ``(x, y, radius)``, m), only the boxes that
    reach into one are cut, the cut that lowers the volume most, until none does or ``most``."""
    most = CLOUD_BOXES if most is None else most
    gain = CLOUD_CUT_GAIN if gain is None else gain
    r = resolution
    shape = H.shape

    def fit(x0, x1, y0, y1):  # the occupied bounds of H[x0:x1, y0:y1] and their cost (area x top)
        sub = H[x0:x1, y0:y1]
        xs, ys = np.flatnonzero(sub.any(axis=1)), np.flatnonzero(sub.any(axis=0))
        if not len(xs):
            return None
        a, b, c, d = x0 + xs[0], x0 + xs[-1] + 1, y0 + ys[0], y0 + ys[-1] + 1
        top = float(H[a:b, c:d].max())
        return (a, b, c, d, top, (b - a) * (d - c) * r * r * (top - table_height))

    def best_cut(leaf):  # the children of the cut that lowers the cost most, and by how much
        a, b, c, d, _, cost = leaf
        best = None
        for axis, (lo_, hi_) in ((0, (a, b)), (1, (c, d))):
            for t in range(lo_ + 1, hi_):
                kids = [fit(a, t, c, d), fit(t, b, c, d)] if axis == 0 else [fit(a, b, c, t), fit(a, b, t, d)]
                kids = [q for q in kids if q is not None]
                saved = cost - sum(q[5] for q in kids)
                if len(kids) == 2 and (best is None or saved > best[0]):
                    best = (saved, kids)
        return best

    def box(leaf):
        a, b, c, d, top, _ = leaf
        x0, x1, y0, y1 = (k0[0] + a) * r, (k0[0] + b) * r, (k0[1] + c) * r, (k0[1] + d) * r
        return {"shape": "box", "position": (float(0.5 * (x0 + x1)), float(0.5 * (y0 + y1))),
                "size": (max(float(x1 - x0) - 2 * padding, 1e-3), max(float(y1 - y0) - 2 * padding, 1e-3),
                         max(top - table_height - padding + 1e-9, 1e-3)), "yaw": 0.0}

    def shape_of(leaf):  # the leaf's columns in the least footprint: its rectangle, turned rectangle or circle
        a, b, c, d, top, _ = leaf
        xy = column_outline(k0, H, r, (a, b, c, d))
        h = max(top - table_height - padding + 1e-9, 1e-3)
        options = [box(leaf)]
        centre, size, yaw = _oriented_rect(xy)
        options.append({"shape": "box", "position": (float(centre[0]), float(centre[1])),
                        "size": (max(float(size[0]) + 2e-9 - 2 * padding, 1e-3),
                                 max(float(size[1]) + 2e-9 - 2 * padding, 1e-3), h), "yaw": float(yaw)})
        centre, radius = enclosing_circle(xy)
        options.append({"shape": "cylinder", "position": (float(centre[0]), float(centre[1])),
                        "radius": max(float(radius) - padding, 1e-3), "height": h})
        area = [(o["size"][0] + 2 * padding) * (o["size"][1] + 2 * padding) if o["shape"] == "box"
                else math.pi * (o["radius"] + padding) ** 2 for o in options]
        return options[int(np.argmin(area))]

    leaves = [fit(0, shape[0], 0, shape[1])]
    while len(leaves) < most:
        live = [i for i, q in enumerate(leaves) if not keep_out or _covers([box(q)], keep_out)]
        cuts = [(best_cut(leaves[i]), i) for i in live]
        cuts = [(cut, i) for cut, i in cuts if cut is not None and cut[0] >= gain * leaves[i][5]]
        if not cuts:
            break
        (saved, kids), i = max(cuts, key=lambda t: t[0][0])
        leaves[i:i + 1] = kids
    return [shape_of(q) for q in leaves]


@cached("shapes._points_geometry", 32, "a point-cloud file's voxels and clusters per file stamp, resolution and table")
def _points_geometry(stamp: tuple[str, int, int], resolution: float, table_height: float) -> PointsGeometry:
    import warnings

    from scipy import ndimage

    path = stamp[0]
    pts = read_points(path)
    above = pts[:, 2] > table_height + 0.5 * resolution  # the table top's own points are the table
    pts = pts[above]
    if len(pts) == 0:
        raise ShapeFileError(f"{path} has no point above the table top (z > {table_height:g} m)")
    keys = voxel_keys(pts, resolution)
    spread = 0.0
    if len(pts) > MAX_POINTS:
        warnings.warn(f"{path}: {len(pts)} points, downsampled to {len(keys)} voxel centres of "
                      f"{resolution:g} m", stacklevel=2)
        pts = (keys + 0.5) * resolution
        spread = 0.5 * math.sqrt(3.0) * resolution  # a file's point may be a half diagonal from its centre
    if len(pts) < 4 or _principal_thickness(pts) < MIN_THICKNESS:
        raise ShapeFileError(f"{path}: its points above the table all lie on one plane (no volume)")
    # Clusters: 26-connected components of the voxels dilated by one (gaps under 2 voxels join).
    lo = keys.min(axis=0) - 1
    shape = tuple(keys.max(axis=0) + 1 - lo + 1)
    if int(np.prod(shape)) > MAX_GRID_VOXELS:
        span = ", ".join(f"{v:.2f}" for v in np.array(shape) * resolution)
        raise ShapeFileError(f"{path} spans {span} m at {resolution:g} m voxels: too large a region "
                             f"(crop the cloud to the table, or a coarser resolution)")
    grown = dilate(keys, 1)
    grid = np.zeros(shape, dtype=bool)
    grid[tuple((grown - lo).T)] = True
    labels, _ = ndimage.label(grid, structure=np.ones((3, 3, 3), dtype=bool))
    own = labels[tuple((np.floor(pts / resolution).astype(np.int64) - lo).T)]
    order = np.argsort(own, kind="stable")
    bounds = np.flatnonzero(np.diff(own[order])) + 1
    clusters = tuple(np.split(order, bounds))
    return PointsGeometry(pts, float(resolution), keys, clusters, float(table_height), spread)


def points_geometry(path: str | os.PathLike[str], resolution: float, table_height: float) -> PointsGeometry:
    """The cloud in ``path`` above a table top at ``table_height`` m, as voxels of ``resolution`` m and
    clusters; read once per file version. Raises :class:`ShapeFileError`."""
    path = os.fspath(path)
    _check_file(path)
    return _points_geometry(_stamp(path), float(resolution), float(table_height))
