"""A conservative sphere cover of the arm, checked against the scene in NumPy for many configurations.

Each collision geometry (a convex hull of a link mesh) is covered by a few spheres, one about each
convex piece of the hull cut by the Voronoi cells of k-means centres, that together contain the whole
hull (see :func:`_cover_hull` for the proof); so spheres that are clear of an object prove the hull is clear of it. Configurations whose spheres all stay clear of every object
are collision-free without calling coal; the others (the few near contact) go to coal for the exact
hull test. This turns the checking of whole paths (hundreds of configurations) from hundreds of coal
calls into a handful of array operations, and it never changes a verdict: a config is declared free
only when the spheres prove it.

Lengths are metres; configurations radians; positions in the arm base frame unless named ``_world``.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import coal
import numpy as np
import pinocchio as pin

from ..memo import Memo
from .kernels import (Consts, config_spheres_hit, config_spheres_pairs, cover_centres, cover_consts, hull_verdicts,
                      joint_axes_local, joint_placements_np, pairs_apart, pairs_apart_args, pairs_hit, scene_consts, scene_hit,
                      swept_unresolved)

if TYPE_CHECKING:  # annotations only (arm/model.py builds the checkers that use this module)
    from .model import ArmModel


#: How :meth:`SphereCover.from_arm` covers a hull (part of :func:`cover_for_arm`'s key): the most
#: spheres a geometry; the cost of one more sphere, in metres of :func:`_excess`; the directions of the
#: polytope cut into pieces (:func:`_outer_halfspaces`) and of :func:`_excess`; the hull's vertices
#: k-means clusters (spread over them) and the points sampled in its bounding box (those inside it join
#: them: the volume); k-means rounds.
COVER_SETTINGS = (8, 0.0003, 256, 64, 100, 400, 1500, 15)

#: Added to every cover sphere's radius (m): qhull's and the vertices' rounding stays inside it.
COVER_EPS = 1e-6

#: The construction's name in :meth:`SphereCover.from_arm`'s key: a new construction, a new name (so no
#: file of the old one is read).
COVER_METHOD = "voronoi-pieces-1"


def _axial_cover(V: np.ndarray, max_spheres: int) -> np.ndarray:
    """Spheres (m, 4: centre, radius; m) along the principal axis of points ``V`` (n, 3) that contain their
    hull, for a hull of no volume (:func:`_cover_hull`'s fallback). Every point lies in the finite
    cylinder {axial t in [tmin, tmax], distance to the axis <= cross}; that cylinder is convex, so it
    contains the whole hull. Cut it into m slices of length delta: a sphere at a slice's centre of
    radius sqrt(cross^2 + (delta/2)^2) contains the slice. Hence the spheres contain the hull."""
    c0 = V.mean(axis=0)
    _, _, vt = np.linalg.svd(V - c0, full_matrices=False)
    a = vt[0]
    t = (V - c0) @ a
    cross = float(np.linalg.norm((V - c0) - np.outer(t, a), axis=1).max())
    length = float(t.max() - t.min())
    m = int(np.clip(np.ceil(length / max(cross, 1e-3)), 1, max_spheres))
    delta = length / m
    ts = t.min() + delta * (np.arange(m) + 0.5)
    r = float(np.hypot(cross, delta / 2)) + COVER_EPS
    return np.column_stack([c0 + ts[:, None] * a, np.full(m, r)])


def _ball_centre(W: np.ndarray, rounds: int = 32) -> np.ndarray:
    """A point near the centre of the smallest ball containing points ``W`` (n, 3) (Badoiu and
    Clarkson's iteration: step towards the farthest point by 1/(t+1)). Any point will do for the
    proof; this one makes the ball small."""
    c = 0.5 * (W.min(axis=0) + W.max(axis=0))
    for t in range(1, rounds + 1):
        far = W[int(np.argmax(((W - c) ** 2).sum(axis=1)))]
        c = c + (far - c) / (t + 1)
    return c


def _kmeans(P: np.ndarray, k: int, rounds: int) -> np.ndarray:
    """``k`` cluster centres (k', 3), k' <= k, of points ``P`` (n, 3) by Lloyd's rounds from a farthest-point
    start at the point nearest their mean (deterministic); a centre left without points is dropped."""
    first = P[int(np.argmin(((P - P.mean(axis=0)) ** 2).sum(axis=1)))]
    C = [first]
    d = ((P - first) ** 2).sum(axis=1)
    for _ in range(k - 1):
        i = int(np.argmax(d))
        if d[i] <= 0:
            break
        C.append(P[i])
        d = np.minimum(d, ((P - P[i]) ** 2).sum(axis=1))
    C = np.array(C)
    for _ in range(rounds):
        lab = np.argmin(((P[:, None, :] - C[None]) ** 2).sum(axis=2), axis=1)
        n = np.bincount(lab, minlength=len(C))
        C = (np.stack([np.bincount(lab, weights=P[:, a], minlength=len(C)) for a in range(3)], axis=1)[n > 0]
             / n[n > 0, None])
    return C


def _interior_point(hs: np.ndarray, guess: np.ndarray) -> np.ndarray | None:
    """A point strictly inside the half-spaces ``hs`` (m, 4: ``n.x + d <= 0``): ``guess`` if it is, else
    the centre of the largest ball inside them (a linear program); None if they have no inside."""
    norm = np.linalg.norm(hs[:, :3], axis=1)
    if (hs[:, :3] @ guess + hs[:, 3] < -1e-9 * norm).all():
        return guess
    from scipy.optimize import linprog

    res = linprog([0, 0, 0, -1], A_ub=np.column_stack([hs[:, :3], norm]), b_ub=-hs[:, 3],
                  bounds=[(None, None)] * 3 + [(0, None)], method="highs")
    if not res.success or res.x[3] <= 1e-9:
        return None
    return res.x[:3]


def _outer_halfspaces(V: np.ndarray, eq: np.ndarray, n_dirs: int, n_faces: int) -> np.ndarray:
    """Half-spaces (m, 4: ``n.x + d <= 0``, |n| = 1) of a polytope that contains the convex hull of points
    ``V`` (n, 3, m) with facet planes ``eq`` (F, 4): the hull itself if it has at most ``n_dirs +
    n_faces`` facets, else the hull's support planes along ``n_dirs`` directions spread over the sphere
    and along the normals of its ``n_faces`` largest flat faces (qhull's coplanar triangles merged).
    Each plane touches the hull and has it on its inner side, so their intersection contains it;
    with few planes qhull cuts it into pieces in milliseconds (a smooth link's hull has 3,000 facets)."""
    if len(eq) <= n_dirs + n_faces:
        return eq
    from scipy.spatial import ConvexHull

    h = ConvexHull(V)
    tri = V[h.simplices]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    key, inv = np.unique(np.round(h.equations[:, :3], 4), axis=0, return_inverse=True)
    face_area = np.bincount(inv.ravel(), weights=area, minlength=len(key))
    top = np.argsort(-face_area, kind="stable")[:n_faces]
    normals = np.array([h.equations[np.flatnonzero(inv.ravel() == t)[0], :3] for t in top]).reshape(-1, 3)
    D = np.vstack([_directions(n_dirs), normals])
    return np.column_stack([D, -(V @ D.T).max(axis=0)])


def _excess(S: np.ndarray, V: np.ndarray, D: np.ndarray) -> float:
    """How far (m) spheres ``S`` (m, 4) reach beyond the hull of points ``V`` along directions ``D`` (K, 3),
    on average: the mean difference of their supports (half the excess of the union's mean width over
    the hull's; a measure of the cover's looseness, not part of its proof)."""
    return float(((S[:, :3] @ D.T + S[:, 3:4]).max(axis=0) - (V @ D.T).max(axis=0)).mean())


def _pieces_cover(hs: np.ndarray, pieces: list, Vh: np.ndarray) -> np.ndarray | None:
    """One sphere (m, 4) about each piece ``{hs} ∩ {cut}`` of ``pieces`` (:func:`_cover_hull`; each
    ``(cut (c, 4) half-spaces, a guess of a point inside, a mask of the hull's vertices Vh in it)``, the
    pieces together the whole of ``{hs}``), or None if qhull cannot cut one. The vertices in a piece
    join its qhull vertices, against rounding."""
    from scipy.spatial import HalfspaceIntersection, QhullError

    out = []
    for cut, guess, mine in pieces:
        h = np.vstack([hs, cut])
        inside = _interior_point(h, guess)
        if inside is None:  # an empty piece: the others' closed pieces cover the polytope
            continue
        try:
            W = HalfspaceIntersection(h, inside).intersections
        except QhullError:
            return None
        W = np.vstack([W, Vh[mine]])
        s = _ball_centre(W)
        out.append([*s, float(np.linalg.norm(W - s, axis=1).max()) + COVER_EPS])
    return np.array(out, dtype=float).reshape(-1, 4)


def _voronoi_pieces(C: np.ndarray, Vh: np.ndarray) -> list:
    """:func:`_pieces_cover`'s pieces of the Voronoi cells of centres ``C`` (k, 3)."""
    lab = np.argmin(((Vh[:, None, :] - C[None]) ** 2).sum(axis=2), axis=1)
    out = []
    for i in range(len(C)):
        o = np.delete(C, i, axis=0)
        # the bisector of c_i and c_j: (c_j - c_i).x - (|c_j|^2 - |c_i|^2) / 2 <= 0 on c_i's side
        cut = np.column_stack([o - C[i], -0.5 * ((o ** 2).sum(axis=1) - (C[i] ** 2).sum())])
        cut /= np.linalg.norm(cut[:, :3], axis=1, keepdims=True)
        out.append((cut, C[i], lab == i))
    return out


def _cover_hull(V: np.ndarray, max_spheres: int) -> np.ndarray:
    """Spheres (m, 4: centre, radius; m), m <= ``max_spheres``, whose union contains the convex hull of
    points ``V`` (n, 3, m).

    The proof: let Q be a convex polytope containing the hull (:func:`_outer_halfspaces`: the hull
    itself, or the intersection of its support planes along a few hundred directions). Centres ``c_i``
    (k-means of points filling the hull: its vertices and uniform samples inside it) have Voronoi
    cells that split Q into the convex polytopes ``Q ∩ cell_i`` (Q's half-spaces and the bisectors,
    intersected by qhull; :func:`_voronoi_pieces`), which together are Q. The farthest point of a
    polytope from any point is one of its vertices, so a sphere about the smallest-ball centre of a
    piece's vertices whose radius is the largest distance to them (plus :data:`COVER_EPS`) contains
    the piece; so the spheres contain Q and the hull. Of the covers with 1..``max_spheres`` centres,
    and the axial one (:func:`_axial_cover`), the one of least :func:`_excess` plus
    ``COVER_SETTINGS[1]`` a sphere is
    kept. A hull of no volume gets the axial cover."""
    from scipy.spatial import ConvexHull, QhullError

    _, cost, n_dirs, n_faces, n_excess, n_vertices, n_samples, rounds = COVER_SETTINGS
    axial = _axial_cover(V, max_spheres)
    try:
        hull = ConvexHull(V)
    except QhullError:
        return axial
    eq = hull.equations  # n.x + d <= 0 inside, |n| = 1
    Vh = V[hull.vertices]
    hs = _outer_halfspaces(Vh, eq, n_dirs, n_faces)
    rng = np.random.default_rng(0)
    X = rng.uniform(Vh.min(axis=0), Vh.max(axis=0), size=(n_samples, 3))
    X = X[(X @ eq[:, :3].T + eq[:, 3]).max(axis=1) < 0]
    P = np.vstack([_spread(Vh, n_vertices), X])
    D = _directions(n_excess)
    best, score = axial, _excess(axial, Vh, D) + cost * len(axial)
    tries = [_voronoi_pieces(_kmeans(P, k, rounds), Vh) for k in range(1, max_spheres + 1)]
    for pieces in tries:
        S = _pieces_cover(hs, pieces, Vh)
        if S is None or not len(S):
            continue
        sc = _excess(S, Vh, D) + cost * len(S)
        if sc < score - 1e-12:
            best, score = S, sc
    return best


def _cover_kinematics(arm: ArmModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The arm's joint axes (dof, 3) and points on them (dof, 3) in the base frame at q = 0, and its joint
    placements there (dof + 1, 4, 4; index 0 the base): :class:`SphereCover`'s kinematics, m."""
    model = arm.model
    data = model.createData()
    q0 = pin.neutral(model)
    pin.forwardKinematics(model, data, q0)
    pin.computeJointJacobians(model, data, q0)
    oMi0 = np.array([data.oMi[i].homogeneous for i in range(model.njoints)])
    # Each revolute joint's axis in the base frame: the angular part of its Jacobian column (for a
    # joint about its frame's z, exactly the frame's third column).
    axes = np.array([data.J[3:, model.idx_vs[i]] for i in range(1, model.njoints)])
    points = np.array([data.oMi[i].translation for i in range(1, model.njoints)])
    return axes, points, oMi0


def _cover_consistent(joint, centre, radius, geom, parent: np.ndarray) -> bool:
    """Whether a cover read back fits the arm: each geometry (``parent``: their joints) covered, its
    spheres together and on its joint, radii positive and finite (the kernels trust it)."""
    S = len(radius)
    return bool(S and joint.shape == (S,) and centre.shape == (S, 3) and geom.shape == (S,)
                and np.all(np.diff(geom) >= 0) and np.array_equal(np.unique(geom), np.arange(len(parent)))
                and np.array_equal(joint, parent[geom]) and np.isfinite(centre).all()
                and np.isfinite(radius).all() and (radius > 0).all())


#: The covers this process has built or read (:meth:`SphereCover.from_arm`), by their file's name.
_COVERS = Memo({"cover": 8}, name="sphere covers")


@dataclass(frozen=True)
class SphereCover:
    """Spheres covering every collision geometry: parent joint, centre in the joint frame, radius (m)."""

    joint: np.ndarray  # (S,) parent joint index (0 = base, fixed)
    centre: np.ndarray  # (S, 3) in the parent joint frame at q = 0 convention (local)
    radius: np.ndarray  # (S,)
    geom: np.ndarray  # (S,) index of the geometry it covers
    axes: np.ndarray  # (dof, 3) joint axes in the base frame at q = 0
    points: np.ndarray  # (dof, 3) points on the joint axes at q = 0
    oMi0: np.ndarray  # (dof + 1, 4, 4) joint placements at q = 0 (index 0: the base)

    #: the format of the cover's file (:meth:`from_arm`): part of its name
    FORMAT = 1

    @classmethod
    def from_arm(cls, arm: ArmModel, max_spheres: int = COVER_SETTINGS[0]) -> "SphereCover":
        """:meth:`build`, kept: in the process (the last 8 geometries) and in
        ``<cache>/hulls/cover-<digest>-v1.npz`` (no objects; ``<cache>`` as the hulls':
        :mod:`~ease_of_reach.arm.hullcache`), under a digest of every geometry's joint, placement and
        vertices and of the construction (:data:`COVER_METHOD`, :data:`COVER_SETTINGS`, :data:`COVER_EPS`), so that a process
        reads it in milliseconds instead of building it (1–2 s of CPU, and SciPy's qhull to import). The
        shipped arms' files are in the package (:func:`packaged_bounds_dir`, read first, never
        written). A file that is missing, unreadable or of other geometry is built again
        (atomically; a read-only cache: built every time; a damaged one, checksummed, with one line
        of warning). The kinematics (axes, points, placements at q = 0) are read from the arm each time."""
        import hashlib

        from ..fileio import load_checked_npz, save_checked_npz
        from .hullcache import cache_dir

        h = hashlib.sha256(repr((cls.FORMAT, COVER_METHOD, max_spheres, COVER_SETTINGS, COVER_EPS)).encode())
        for go in arm.collision_model.geometryObjects:
            h.update(np.array([go.parentJoint], dtype=np.int64).tobytes())
            h.update(np.ascontiguousarray(go.placement.homogeneous, dtype=np.float64).tobytes())
            h.update(np.ascontiguousarray(hull_vertices(go.geometry), dtype=np.float64).tobytes())
        name = f"cover-{h.hexdigest()[:32]}-v{cls.FORMAT}.npz"
        kin = _cover_kinematics(arm)
        got = _COVERS.peek("cover", name)
        if got is not None:
            return cls(*got, *kin)
        parent = np.array([go.parentJoint for go in arm.collision_model.geometryObjects], dtype=np.int64)
        for folder in (packaged_bounds_dir(), cache_dir()):
            z = load_checked_npz(folder / name, legacy_ok=False)
            try:
                if z is not None:
                    arrays = (np.asarray(z["joint"], dtype=np.int64), np.asarray(z["centre"], dtype=float),
                              np.asarray(z["radius"], dtype=float), np.asarray(z["geom"], dtype=np.int64))
                    if _cover_consistent(*arrays, parent):
                        _COVERS.put("cover", name, arrays)
                        return cls(*arrays, *kin)
            except (KeyError, ValueError, TypeError):
                pass
        built = cls.build(arm, max_spheres)
        arrays = (built.joint, built.centre, built.radius, built.geom)
        _COVERS.put("cover", name, arrays)
        try:
            save_checked_npz(cache_dir() / name, False, joint=built.joint, centre=built.centre,
                             radius=built.radius, geom=built.geom)
        except OSError:
            pass
        return built

    @classmethod
    def build(cls, arm: ArmModel, max_spheres: int = COVER_SETTINGS[0]) -> "SphereCover":
        """Cover each geometry with up to ``max_spheres`` spheres that together contain its convex hull
        (:func:`_cover_hull`: the hull cut into convex pieces, one sphere about each; the proof is
        there), each geometry's spheres listed together, its most central one in the middle (the
        group's reference, :attr:`groups`). 1–2 s of CPU for a shipped arm: :meth:`from_arm` keeps it."""
        joints, centres, radii, geoms = [], [], [], []
        for g, go in enumerate(arm.collision_model.geometryObjects):
            V = hull_vertices(go.geometry)
            P = go.placement  # joint_T_geom
            S = _cover_hull(V @ P.rotation.T + P.translation, max_spheres)
            # the sphere whose group bound (distance to another centre plus its radius) is least, in
            # the middle: the kernels test a geometry's middle sphere's bound first
            d = np.linalg.norm(S[:, None, :3] - S[None, :, :3], axis=2) + S[None, :, 3]
            ref = int(np.argmin(d.max(axis=1)))
            order = [i for i in range(len(S)) if i != ref]
            order.insert((len(S) - 1) // 2, ref)
            for c in S[order]:
                joints.append(go.parentJoint)
                centres.append(c[:3])
                radii.append(c[3])
                geoms.append(g)
        return cls(np.array(joints, dtype=np.int64), np.array(centres, dtype=float).reshape(-1, 3),
                   np.array(radii, dtype=float), np.array(geoms, dtype=np.int64), *_cover_kinematics(arm))

    @functools.cached_property
    def groups(self) -> tuple[np.ndarray, np.ndarray]:
        """The spheres of each geometry as a group: ``(groups (G, 3) [start, end, ref), dref (S,))``,
        ``ref`` the group's middle sphere and ``dref`` each sphere's distance (m) from its group's
        reference centre (one rigid body: constant). Requires each geometry's spheres together."""
        geom = np.asarray(self.geom)
        if np.any(np.diff(geom) < 0):
            raise ValueError("the sphere cover must list each geometry's spheres together")
        rows = []
        for g in np.unique(geom):
            idx = np.flatnonzero(geom == g)
            rows.append([idx[0], idx[-1] + 1, idx[(len(idx) - 1) // 2]])
        groups = np.array(rows, dtype=np.int64).reshape(-1, 3)
        ref = np.repeat(groups[:, 2], groups[:, 1] - groups[:, 0])
        return groups, np.linalg.norm(self.centre - self.centre[ref], axis=1)

    def group_of_geometry(self, g: int) -> int:
        """The index in :attr:`groups` of geometry ``g``'s spheres."""
        return int(np.searchsorted(np.unique(self.geom), g))

    def joint_placements(self, q: np.ndarray) -> np.ndarray:
        """``base_T_joint`` (N, dof + 1, 4, 4) for configurations ``q`` (N, dof): product of exponentials."""
        return joint_placements_np(q, self.axes, self.points, self.oMi0)

    @functools.cached_property
    def consts(self) -> Consts:
        """The cover's arrays, prepared for the compiled kernels (:mod:`ease_of_reach.arm.kernels`)."""
        return cover_consts(self.axes, self.points, self.oMi0, self.joint, self.centre, self.radius, *self.groups)

    def centres(self, q: np.ndarray) -> np.ndarray:
        """Sphere centres (N, S, 3) in the base frame (compiled: :mod:`ease_of_reach.arm.kernels`)."""
        return cover_centres(self.consts, q)


def _directions(k: int) -> np.ndarray:
    """``k`` unit vectors (k, 3) spread evenly over the sphere (a Fibonacci lattice)."""
    i = np.arange(k) + 0.5
    phi = np.arccos(1.0 - 2.0 * i / k)
    th = np.pi * (1.0 + 5.0 ** 0.5) * i
    return np.column_stack([np.cos(th) * np.sin(phi), np.sin(th) * np.sin(phi), np.cos(phi)])


def _spread(V: np.ndarray, k: int) -> np.ndarray:
    """``k`` of the points ``V`` (n, 3) spread over them (farthest-point sampling from the first)."""
    if len(V) <= k:
        return V
    pick = [0]
    d = np.linalg.norm(V - V[0], axis=1)
    for _ in range(k - 1):
        i = int(np.argmax(d))
        pick.append(i)
        d = np.minimum(d, np.linalg.norm(V - V[i], axis=1))
    return V[pick]


#: How :func:`_inner_spheres` works (part of :meth:`HullBounds.for_arm`'s key): the points whose hull
#: measures the depth, the grid's cells along the longest side, its cell's least and largest size (m).
_INNER_SETTINGS = (200, 24.0, 1e-3, 2e-2)


def _inner_spheres(V: np.ndarray, n: int, margin: float) -> np.ndarray:
    """Up to ``n`` spheres (m, 4: centre, radius; m) inside the convex hull of points ``V`` (k, 3): on a
    grid of points inside it, greedily the deepest point not yet inside a chosen sphere, its radius the
    distance to the nearest face plane less ``margin``. The depth is measured in the hull of 200 of the
    points (:func:`_spread`): it lies inside the whole hull, so a sphere inside it is inside the hull, and
    a smooth link's hull of ~1,500 points has ~3,000 faces (the depth of every grid point from all of
    them took a second for the JACO)."""
    from scipy.spatial import ConvexHull

    k, cells, smallest, largest = _INNER_SETTINGS
    eq = ConvexHull(_spread(V, k)).equations  # n.x + d <= 0 inside, |n| = 1
    lo, hi = V.min(axis=0), V.max(axis=0)
    step = float(np.clip((hi - lo).max() / cells, smallest, largest))
    G = np.stack(np.meshgrid(*[np.arange(a, b + step, step) for a, b in zip(lo, hi)], indexing="ij"), -1).reshape(-1, 3)
    depth = (-(G @ eq[:, :3].T + eq[:, 3])).min(axis=1) - margin
    keep = depth > 0
    G, depth = G[keep], depth[keep]
    out = []
    free = np.ones(len(G), dtype=bool)
    for _ in range(n):
        if not free.any():
            break
        i = int(np.flatnonzero(free)[np.argmax(depth[free])])
        out.append([*G[i], depth[i]])
        free &= np.linalg.norm(G - G[i], axis=1) >= depth[i]
    return np.array(out, dtype=float).reshape(-1, 4)


def _vertex_graph(V: np.ndarray) -> tuple[np.ndarray, list]:
    """The vertices (P, 3) of the convex hull of points ``V`` (m) and each one's neighbours along the
    hull's edges (local indices): a support function climbs this graph (a local maximum of a linear
    function on a convex polytope's vertices is its maximum). A flat hull: no vertices (coal decides)."""
    from scipy.spatial import ConvexHull, QhullError

    try:
        h = ConvexHull(V)
    except QhullError:
        return np.zeros((0, 3)), []
    index = np.full(len(V), -1, dtype=np.int64)
    index[h.vertices] = np.arange(len(h.vertices))
    adj = [set() for _ in h.vertices]
    for s in index[h.simplices]:
        for a in range(3):
            adj[s[a]].update((int(s[(a + 1) % 3]), int(s[(a + 2) % 3])))
    return np.asarray(V[h.vertices], dtype=float), [sorted(a) for a in adj]


def packaged_bounds_dir() -> Path:
    """The folder of the shipped arms' :class:`HullBounds` files (``data/hulls`` in the package; written
    by ``benchmarks/ship_hull_bounds.py``)."""
    from importlib.resources import files

    return Path(str(files("ease_of_reach") / "data" / "hulls"))


@dataclass(frozen=True)
class HullBounds:
    """Two bounds of each of the arm's collision geometries, for the body check's verdicts against one
    box or cylinder (:func:`~ease_of_reach.arm.kernels.hull_verdicts`), in its geometry frame (m):

    * outside: the polytope ``{x : D·x <= support}`` of the hull's support along ``K`` directions ``D``
      (a k-DOP; it contains the hull), its vertices and bounding sphere. A separating axis of the
      polytope and the obstacle (one of ``D``, one of the obstacle's face normals, for a cylinder the
      horizontal direction from its axis to the hull) proves the hull apart;
    * inside: a few spheres inside the hull (convex hulls only: coal tests them as solids). One of them
      strictly meeting the obstacle proves a collision.

    Neither is a verdict of its own: a configuration both leave undecided goes to coal, and the others
    get the verdict coal would give (the margins ``eps`` and :data:`INNER_MARGIN` keep GJK's tolerance
    out of it). Measured (docs/BLOCKING.md, "The arm's body at the cached grasps"): the body check of the
    JACO's default scene, scene7 and around06, every obstacle new, called coal 60,252 times without them and
    5,857 times with them, and its masks were the same in all 103 benchmark scenes of the JACO and the
    41 of the Panda it was run on. Only the body check (:mod:`ease_of_reach.blocking.body`) uses them.
    """

    joint: np.ndarray  # (L,) parent joint of each geometry
    placement: np.ndarray  # (L, 12) joint_T_geom, 3 x 4 row-major
    directions: np.ndarray  # (K, 3) unit vectors
    support: np.ndarray  # (L, K) the hull's support along each direction
    vertices: np.ndarray  # (V, 3) the polytopes' vertices, geometry by geometry
    vertex_offset: np.ndarray  # (L + 1,)
    bounding: np.ndarray  # (L, 4) each polytope's bounding sphere: centre, radius
    inner: np.ndarray  # (I, 4) spheres inside the hulls: centre, radius
    inner_offset: np.ndarray  # (L + 1,)
    solid_points: np.ndarray  # (P, 3) the vertices of each solid hull (coal's convex ones), for GJK
    solid_offset: np.ndarray  # (L + 1,) hull l's are solid_points[solid_offset[l]:solid_offset[l + 1]]
    neighbour_offset: np.ndarray  # (P + 1,) vertex p's neighbours are neighbours[neighbour_offset[p]:...]
    neighbours: np.ndarray  # (Q,) the hull's edges, as indices local to its hull

    #: the inner spheres' radius is the depth of their centre in the hull less this (m)
    INNER_MARGIN = 1e-5

    @classmethod
    def from_arm(cls, arm: ArmModel, directions: int = 100, inner: int = 40) -> "HullBounds":
        """From the arm's collision geometries (0.2 s for the Panda, 0.8 s for the JACO: docs/BLOCKING.md;
        :meth:`for_arm` keeps it)."""
        from scipy.spatial import ConvexHull, HalfspaceIntersection, QhullError

        D = _directions(directions)
        joint, place, support, verts, vo, bound, ins, io = [], [], [], [], [0], [], [], [0]
        sp, so, no, nb = [], [0], [0], []
        for go in arm.collision_model.geometryObjects:
            V = hull_vertices(go.geometry)
            c0 = V.mean(axis=0)
            h = (V - c0) @ D.T
            try:
                W = HalfspaceIntersection(np.column_stack([D, -h.max(axis=0)]), np.zeros(3)).intersections + c0
                W = W[ConvexHull(W).vertices]
            except QhullError:  # a flat geometry: its bounding box's corners (they contain it too)
                lo_, hi_ = V.min(axis=0), V.max(axis=0)
                W = np.array([[a[0], b[1], c[2]] for a in (lo_, hi_) for b in (lo_, hi_) for c in (lo_, hi_)])
            P = go.placement
            joint.append(go.parentJoint)
            place.append(np.column_stack([P.rotation, P.translation]).ravel())
            support.append((V @ D.T).max(axis=0))
            verts.append(W)
            vo.append(vo[-1] + len(W))
            bc = 0.5 * (W.min(axis=0) + W.max(axis=0))
            bound.append([*bc, np.linalg.norm(W - bc, axis=1).max()])
            # only a convex hull is a solid whose inside is the hull of its points
            S = np.zeros((0, 4))
            if isinstance(go.geometry, coal.ConvexBase):
                try:
                    S = _inner_spheres(V, inner, cls.INNER_MARGIN)
                except QhullError:  # flat: no inside
                    pass
            ins.append(S)
            io.append(io[-1] + len(S))
            P_, adj = _vertex_graph(V) if isinstance(go.geometry, coal.ConvexBase) else (np.zeros((0, 3)), [])
            sp.append(P_)
            so.append(so[-1] + len(P_))
            for a in adj:
                nb.extend(a)
                no.append(no[-1] + len(a))
        return cls(np.array(joint, dtype=np.int64), np.array(place), D, np.array(support), np.vstack(verts),
                   np.array(vo, dtype=np.int64), np.array(bound), np.vstack(ins).reshape(-1, 4),
                   np.array(io, dtype=np.int64), np.vstack(sp).reshape(-1, 3), np.array(so, dtype=np.int64),
                   np.array(no, dtype=np.int64), np.array(nb, dtype=np.int64))

    #: Version of :meth:`for_arm`'s file (part of its name).
    FORMAT = 2

    @classmethod
    def for_arm(cls, arm: ArmModel, directions: int = 100, inner: int = 40) -> "HullBounds":
        """:meth:`from_arm`, kept in ``<cache>/hulls/bounds-<digest>-v2.npz`` (no objects; ``<cache>`` as
        the hulls': :mod:`~ease_of_reach.arm.hullcache`) under a digest of every geometry's joint,
        placement and vertices and of the settings, so that a process reads it in milliseconds instead
        of building it (0.3–1.0 s, and SciPy's qhull to import). The shipped arms' files are in the
        package (:func:`packaged_bounds_dir`, read first, never written: a new user's first command
        does not build them). A file that is missing, unreadable or of other geometry is built again
        (atomically; a read-only cache: built every time; a damaged one, checksummed, with one line of
        warning)."""
        import hashlib

        from ..fileio import load_checked_npz, save_checked_npz
        from .hullcache import cache_dir

        h = hashlib.sha256(repr((cls.FORMAT, directions, inner, cls.INNER_MARGIN, _INNER_SETTINGS)).encode())
        for go in arm.collision_model.geometryObjects:
            h.update(np.array([go.parentJoint, isinstance(go.geometry, coal.ConvexBase)], dtype=np.int64).tobytes())
            h.update(np.ascontiguousarray(go.placement.homogeneous, dtype=np.float64).tobytes())
            h.update(np.ascontiguousarray(hull_vertices(go.geometry), dtype=np.float64).tobytes())
        name = f"bounds-{h.hexdigest()[:32]}-v{cls.FORMAT}.npz"
        path = cache_dir() / name
        names = [f.name for f in dataclasses.fields(cls)]
        for folder in (packaged_bounds_dir(), cache_dir()):
            z = load_checked_npz(folder / name, legacy_ok=False)  # checksummed: the kernel trusts the offsets
            try:
                if z is not None:
                    got = cls(**{k: z[k] for k in names})
                    if got._consistent(arm.collision_model.ngeoms, directions):
                        return got
            except (KeyError, ValueError, TypeError):
                pass
        got = cls.from_arm(arm, directions, inner)
        try:
            save_checked_npz(path, False, **{k: getattr(got, k) for k in names})
        except OSError:
            pass
        return got

    def _consistent(self, n_geoms: int, directions: int) -> bool:
        """Whether the arrays fit together (a file read back: the kernel trusts the offsets)."""
        L = len(self.joint)
        return (L == n_geoms and self.placement.shape == (L, 12) and self.directions.shape == (directions, 3)
                and self.support.shape == (L, directions) and self.bounding.shape == (L, 4)
                and self.vertices.ndim == 2 and self.vertices.shape[1] == 3 and self.inner.ndim == 2
                and self.inner.shape[1] == 4 and self.vertex_offset.shape == (L + 1,)
                and self.inner_offset.shape == (L + 1,) and self.solid_offset.shape == (L + 1,)
                and self.solid_points.ndim == 2 and self.solid_points.shape[1] == 3
                and self.neighbour_offset.shape == (len(self.solid_points) + 1,)
                and all(o[0] == 0 and o[-1] == len(a) and bool(np.all(np.diff(o) >= 0))
                        for o, a in ((self.vertex_offset, self.vertices), (self.inner_offset, self.inner),
                                     (self.solid_offset, self.solid_points), (self.neighbour_offset, self.neighbours)))
                and self._graph_consistent())

    def _graph_consistent(self) -> bool:
        """Every hull's neighbours are vertices of that hull (the kernel follows them unchecked)."""
        for l in range(len(self.joint)):
            a, b = int(self.solid_offset[l]), int(self.solid_offset[l + 1])
            e0, e1 = int(self.neighbour_offset[a]), int(self.neighbour_offset[b])
            nb = self.neighbours[e0:e1]
            if len(nb) and (nb.min() < 0 or nb.max() >= b - a):
                return False
        return True

    @functools.cached_property
    def consts(self) -> Consts:
        """The arrays, prepared for :func:`~ease_of_reach.arm.kernels.hull_verdicts`."""
        f, i = np.float64, np.int64
        return Consts((self.joint, i), (self.placement, f), (self.directions, f), (self.support, f),
                      (self.vertices, f), (self.vertex_offset, i), (self.bounding, f), (self.inner, f),
                      (self.inner_offset, i))

    @functools.cached_property
    def solid_consts(self) -> Consts:
        """The solid hulls' points and vertex graph, prepared for :func:`~ease_of_reach.arm.kernels.body_codes`'
        GJK."""
        f, i = np.float64, np.int64
        return Consts((self.solid_points, f), (self.solid_offset, i), (self.neighbour_offset, i), (self.neighbours, i))

    @staticmethod
    def primitive(obj, base_T_obj: pin.SE3) -> tuple | None:
        """``(kind, Ro, po, half)`` of :class:`~ease_of_reach.arm.collision.EnvObject` ``obj`` at
        ``base_T_obj``, as :func:`~ease_of_reach.arm.kernels.hull_verdicts` takes it (0: a box, half its
        half sizes; 1: an upright cylinder, half = (radius, half height)), m; None for another kind of
        object (a mesh's polytope, a point cloud, a tilted cylinder)."""
        kind = _primitive(obj)
        if kind is coal.Box:
            k, half = 0, np.asarray(obj.geometry.halfSide, dtype=float)
        elif kind is coal.Cylinder:
            if not np.allclose(base_T_obj.rotation[:, 2], [0.0, 0.0, 1.0]):
                return None  # the kernel's cylinders stand upright
            k, half = 1, np.array([obj.geometry.radius, obj.geometry.halfLength, 0.0])
        else:
            return None
        return k, base_T_obj.rotation, base_T_obj.translation, half

    def verdicts(self, cover: "SphereCover", q: np.ndarray, off: np.ndarray, obj, base_T_obj: pin.SE3,
                 eps: float = 1e-6, group: np.ndarray | None = None) -> np.ndarray | None:
        """(N,) :data:`~ease_of_reach.arm.kernels.COLLIDES` / ``APART`` / ``UNDECIDED`` of configurations
        ``q`` (N, dof), rad, each with its arm base moved by ``off`` (N, 3), m, against the padded box or
        cylinder of :class:`~ease_of_reach.arm.collision.EnvObject` ``obj`` at ``base_T_obj``; None for
        another kind of object (:meth:`primitive`). ``group``: as
        :func:`~ease_of_reach.arm.kernels.hull_verdicts`' (``SKIPPED`` after a sure collision)."""
        got = self.primitive(obj, base_T_obj)
        if got is None:
            return None
        k, Ro, po, half = got
        return hull_verdicts(cover.consts, self.consts, q, off, k, Ro, po, half, eps, group)


def hull_vertices(geom) -> np.ndarray:
    """Vertices (n, 3), geometry frame, m, of a coal convex hull or BVH mesh; for a box, cylinder or
    sphere, the corners of its bounding box (whose hull contains it: what the sphere cover needs)."""
    if hasattr(geom, "points") and hasattr(geom, "num_points"):
        pts = geom.points()
        return np.array([np.asarray(pts[i]) for i in range(geom.num_points)]) if not isinstance(pts, np.ndarray) else np.asarray(pts)
    if isinstance(geom, coal.Box):
        h = np.asarray(geom.halfSide, dtype=float)
    elif isinstance(geom, coal.Cylinder):
        h = np.array([geom.radius, geom.radius, geom.halfLength])
    elif isinstance(geom, coal.Sphere):
        h = np.full(3, geom.radius)
    else:
        raise TypeError(f"cannot read vertices of {type(geom).__name__}")
    return np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=float) * h


class VoxelSet:
    """Cubic voxels (centres (k, 3), m, side ``resolution`` m, on the grid of multiples of it), with a
    distance field for sphere tests.

    ``field[i, j, k]`` is the distance (m) from the centre of grid cell (i, j, k) to the nearest voxel's
    centre (scipy's exact Euclidean distance transform) over the voxels' box grown by ``margin`` m. A
    sphere centred in a cell is within ``field - half diagonal`` of every voxel centre, so a sphere
    that does not reach that far, plus the voxel's own half diagonal, cannot touch a voxel. Spheres
    outside the grown box are at least ``margin`` from every voxel; bigger ones go to a k-d tree.
    """

    #: The largest distance field (cells; float32 plus the transform's own arrays: ~0.5 GB at most).
    MAX_FIELD_CELLS = 30_000_000

    def __init__(self, centres: np.ndarray, resolution: float, margin: float = 0.15):
        from scipy import ndimage
        from scipy.spatial import cKDTree

        self.centres = np.asarray(centres, dtype=float).reshape(-1, 3)
        self.resolution = res = float(resolution)
        self.tree = cKDTree(self.centres)
        #: a sphere closer than its radius plus this to a voxel's centre may touch the voxel
        self.reach = 0.5 * res * math.sqrt(3.0)
        self.margin = float(margin)
        keys = np.floor(self.centres / res).astype(np.int64)
        pad = int(math.ceil(margin / res))
        self.origin = keys.min(axis=0) - pad  # grid index of cell (0, 0, 0)
        shape = tuple(keys.max(axis=0) + pad - self.origin + 1)
        if int(np.prod(shape)) > self.MAX_FIELD_CELLS:  # too big a grid: the k-d tree alone
            self.field, self.shape, self.margin = None, np.zeros(3, dtype=np.int64), 0.0
            return
        occupied = np.zeros(shape, dtype=bool)
        occupied[tuple((keys - self.origin).T)] = True
        self.field = (ndimage.distance_transform_edt(~occupied) * res).astype(np.float32)
        self.shape = np.array(shape)

    def maybe_hit(self, C: np.ndarray, r: np.ndarray) -> np.ndarray:
        """(N, S) whether spheres (centres C (N, S, 3) in the voxels' frame, radii r (N, S)) may touch."""
        flat = C.reshape(-1, 3)
        bound = r.reshape(-1) + self.reach
        idx = np.floor(flat / self.resolution).astype(np.int64) - self.origin
        inside = np.all((idx >= 0) & (idx < self.shape), axis=1)
        out = np.zeros(len(flat), dtype=bool)
        i = np.flatnonzero(inside)
        if len(i):
            out[i] = self.field[tuple(idx[i].T)] - self.reach < bound[i]
        far = np.flatnonzero(~inside & (bound >= self.margin))  # outside the grid: at least margin away
        if len(far):
            d, _ = self.tree.query(flat[far], k=1, distance_upper_bound=float(bound[far].max()) + 1e-9)
            out[far] = d < bound[far]
        return out.reshape(r.shape)


def _primitive(obj):
    """The analytic kind of an environment object in a :class:`SphereScene` (coal.Box or coal.Cylinder;
    None for a mesh's polytope or a point cloud's voxels): how :meth:`SphereScene.from_objects` files it,
    so that :class:`ConfigSpheres`' slots follow the same order."""
    if getattr(obj, "planes", None) is not None or getattr(obj, "voxels", None) is not None:
        return None
    g = obj.geometry
    return coal.Box if isinstance(g, coal.Box) else coal.Cylinder if isinstance(g, coal.Cylinder) else None


@dataclass(frozen=True)
class SphereScene:
    """Scene objects as analytic shapes in the arm base frame, for sphere tests: boxes, cylinders, the
    convex polytopes of mesh obstacles (face planes) and the voxels of point clouds."""

    boxes_R: np.ndarray  # (B, 3, 3) base_R_box
    boxes_p: np.ndarray  # (B, 3)
    boxes_half: np.ndarray  # (B, 3)
    cyl_p: np.ndarray  # (C, 3) centres
    cyl_radius: np.ndarray  # (C,)
    cyl_half: np.ndarray  # (C,) half heights (axis is z)
    box_mask: np.ndarray  # (B, S) which spheres are tested against each box
    cyl_mask: np.ndarray  # (C, S)
    #: per mesh obstacle: (face planes (F, 4) in the base frame, n·x + d <= 0 inside; vertices (k, 3))
    polytopes: tuple = ()
    #: per point cloud: (VoxelSet, base_R_obj (3, 3), base_p_obj (3,))
    voxel_sets: tuple = ()

    @classmethod
    def from_objects(cls, objects, world_T_base: pin.SE3, sphere_joint: np.ndarray) -> "SphereScene":
        """From :class:`~ease_of_reach.arm.collision.EnvObject` s (their inflated coal shapes).

        As in the coal model, the base link (joint 0) is not tested against the table plane it stands on
        (it is against a table slab above it).
        """
        base_T_world = world_T_base.inverse()
        bR, bp, bh, cp, cr, ch, bm, cm = [], [], [], [], [], [], [], []
        polys, voxels = [], []
        for obj in objects:
            M = base_T_world * obj.world_T_obj
            g = obj.geometry
            kind = _primitive(obj)
            mask = (sphere_joint != 0) if obj.name == "table" else np.ones(len(sphere_joint), dtype=bool)
            if getattr(obj, "planes", None) is not None:
                R, p = M.rotation, M.translation
                n = obj.planes[:, :3] @ R.T
                polys.append((np.column_stack([n, obj.planes[:, 3] - n @ p]), obj.vertices @ R.T + p))
            elif getattr(obj, "voxels", None) is not None:
                voxels.append((obj.voxels, M.rotation.copy(), M.translation.copy()))
            elif kind is coal.Box:
                bR.append(M.rotation)
                bp.append(M.translation)
                bh.append(np.asarray(g.halfSide))
                bm.append(mask)
            elif kind is coal.Cylinder:
                cp.append(M.translation)
                cr.append(g.radius)
                ch.append(g.halfLength)
                cm.append(mask)
            else:
                raise TypeError(type(g).__name__)
        z3 = np.zeros((0, 3))
        return cls(np.array(bR).reshape(-1, 3, 3), np.array(bp).reshape(-1, 3) if bp else z3,
                   np.array(bh).reshape(-1, 3) if bh else z3, np.array(cp).reshape(-1, 3) if cp else z3,
                   np.array(cr, dtype=float), np.array(ch, dtype=float),
                   np.array(bm, dtype=bool).reshape(-1, len(sphere_joint)),
                   np.array(cm, dtype=bool).reshape(-1, len(sphere_joint)), tuple(polys), tuple(voxels))

    def aabbs(self) -> np.ndarray:
        """Axis-aligned boxes (n_objects, 2, 3) of the scene's objects, base frame, m."""
        out = []
        for R, p, h in zip(self.boxes_R, self.boxes_p, self.boxes_half):
            e = np.abs(R) @ h
            out.append([p - e, p + e])
        for p, rad, hh in zip(self.cyl_p, self.cyl_radius, self.cyl_half):
            e = np.array([rad, rad, hh])
            out.append([p - e, p + e])
        for _, V in self.polytopes:
            out.append([V.min(axis=0), V.max(axis=0)])
        for vs, R, p in self.voxel_sets:
            lo, hi = vs.centres.min(axis=0) - 0.5 * vs.resolution, vs.centres.max(axis=0) + 0.5 * vs.resolution
            corners = np.array([[a[0], b[1], c[2]] for a in (lo, hi) for b in (lo, hi) for c in (lo, hi)])
            W = corners @ R.T + p
            out.append([W.min(axis=0), W.max(axis=0)])
        return np.array(out).reshape(-1, 2, 3)

    @functools.cached_property
    def consts(self) -> Consts:
        """The boxes and cylinders, prepared for the compiled kernels."""
        return scene_consts(self.boxes_R, self.boxes_p, self.boxes_half, self.box_mask, self.cyl_p,
                            self.cyl_radius, self.cyl_half, self.cyl_mask)

    def maybe_hit_configs(self, cover: "SphereCover", q: np.ndarray, r: np.ndarray | None = None,
                          pairs: Consts | None = None) -> np.ndarray | None:
        """:meth:`maybe_hit` of configurations ``q`` (N, dof), rad, (or of ``pairs``' self-collision test)
        in one compiled pass (:func:`~ease_of_reach.arm.kernels.config_spheres_hit`; radii: the cover's,
        or ``r`` (N, S)); None where that pass does not apply (polytopes or voxels in the scene, no
        compiled kernels): the caller then computes the centres and calls :meth:`maybe_hit`."""
        if self.polytopes or self.voxel_sets:
            return None
        return config_spheres_hit(cover.consts, self.consts, pairs, q, r)

    def maybe_hit(self, C: np.ndarray, r: np.ndarray, cover: "SphereCover") -> np.ndarray:
        """(N,) True where some sphere of ``cover`` (centres C (N, S, 3), radii r (S,) or (N, S)) touches
        some object (each geometry's bounding sphere tested first: the same verdicts, fewer tests)."""
        n = C.shape[0]
        hit = scene_hit(self.consts, cover.consts, C, r)
        if self.polytopes or self.voxel_sets:
            rr = np.broadcast_to(r, C.shape[:2])
            for planes, _ in self.polytopes:
                # A sphere meeting a convex polytope is within r of every face plane's inner side (a
                # necessary condition, so "no" is a proof of clearance).
                for a in range(0, n, 256):
                    D = C[a:a + 256] @ planes[:, :3].T + planes[:, 3]  # (n', S, F)
                    hit[a:a + 256] |= (D < rr[a:a + 256, :, None]).all(axis=2).any(axis=1)
            for vs, R, p in self.voxel_sets:
                hit |= vs.maybe_hit((C - p) @ R, rr).any(axis=1)
        return hit


def sweep_bounds(cover: SphereCover, model: pin.Model) -> np.ndarray:
    """``L[i, s]`` (dof, S), m: an upper bound, valid in every configuration, on the distance from joint
    axis i to sphere centre s (0 when joint i does not move the sphere).

    Turning joint i by δ moves the centre by at most ``L[i, s]·|δ|``; so along a joint-space segment of
    half-extents ``h`` every centre stays within ``h @ L`` of where it is at the segment's midpoint.
    """
    # |o_{k+1} - o_k| is the constant length of joint k+1's placement in joint k's frame.
    link = np.array([np.linalg.norm(model.jointPlacements[k].translation) for k in range(model.njoints)])
    L = np.zeros((len(cover.axes), len(cover.radius)))
    for s, (j, c) in enumerate(zip(cover.joint, cover.centre)):
        for i in range(1, int(j) + 1):  # joints 1..j move a sphere on joint j
            L[i - 1, s] = link[i + 1:int(j) + 1].sum() + np.linalg.norm(c)
    return L


def split_segments(a: np.ndarray, b: np.ndarray, step: float):
    """Cut segments a[k] → b[k] into equal pieces of at most ``step`` rad: (a', b', owner k)."""
    a = np.atleast_2d(np.asarray(a, dtype=float))
    b = np.atleast_2d(np.asarray(b, dtype=float))
    n = np.maximum(1, np.ceil(np.linalg.norm(b - a, axis=1) / step).astype(int))
    ids = np.repeat(np.arange(a.shape[0]), n)
    j = np.arange(len(ids)) - np.repeat(np.cumsum(n) - n, n)  # the piece's index within its segment
    m = n[ids]
    t0, t1 = j / m, (j + 1) / m
    return a[ids] + t0[:, None] * (b[ids] - a[ids]), a[ids] + t1[:, None] * (b[ids] - a[ids]), ids


def swept_aabb(cover: SphereCover, L: np.ndarray, a: np.ndarray, b: np.ndarray, step: float = 0.08) -> np.ndarray:
    """An axis-aligned box (2, 3), base frame, m, containing the arm's hulls along every segment a → b."""
    pa, pb, _ = split_segments(a, b, step)
    mid = 0.5 * (pa + pb)
    C = cover.centres(mid)
    R = cover.radius[None, :] + (0.5 * np.abs(pb - pa)) @ L
    return np.array([(C - R[..., None]).min(axis=(0, 1)), (C + R[..., None]).max(axis=(0, 1))])


def swept_aabbs(cover: SphereCover, L: np.ndarray, a_list: list, b_list: list, step: float = 0.08) -> np.ndarray:
    """:func:`swept_aabb` of each set of segments ``a_list[i] → b_list[i]``, in one batch: (n, 2, 3)."""
    counts = [len(a) for a in a_list]
    pa, pb, ids = split_segments(np.vstack(a_list), np.vstack(b_list), step)
    owner = np.repeat(np.arange(len(counts)), counts)[ids]  # the set each piece belongs to (contiguous)
    C = cover.centres(0.5 * (pa + pb))
    R = cover.radius[None, :] + (0.5 * np.abs(pb - pa)) @ L
    lo, hi = (C - R[..., None]).min(axis=1), (C + R[..., None]).max(axis=1)  # (pieces, 3)
    starts = np.flatnonzero(np.r_[True, owner[1:] != owner[:-1]])
    return np.stack([np.minimum.reduceat(lo, starts, axis=0), np.maximum.reduceat(hi, starts, axis=0)], axis=1)


class SweptSpheres:
    """Swept-sphere tests of the arm against a scene, for segments of configurations."""

    def __init__(self, cover: SphereCover, L: np.ndarray, scene: SphereScene):
        self.cover, self.L, self.scene = cover, L, scene

    def maybe_hit(self, mid: np.ndarray, h: np.ndarray) -> np.ndarray:
        """(N,) whether segments (midpoints ``mid``, half-extents ``h``, radians) may touch the scene."""
        r = self.cover.radius[None, :] + h @ self.L
        hit = self.scene.maybe_hit_configs(self.cover, mid, r)
        return hit if hit is not None else self.scene.maybe_hit(self.cover.centres(mid), r, self.cover)


class ConfigSpheres:
    """The sphere cover as a prefilter of a :class:`~ease_of_reach.arm.collision.CollisionChecker`'s
    test of single configurations: :meth:`maybe_hit` is False only where the spheres prove that the
    configuration collides with nothing the checker checks (its environment objects, and its
    self-collision pairs: a pair's spheres all apart), so only the others need coal.

    The verdict of a set of configurations (any of them in collision) is therefore coal's, whatever
    the filter lets through: the target is tested padded for every link (the approach's rule lets
    the fingers nearer the unpadded target: padded is the conservative side).
    Call :meth:`set_base` whenever the checker's base moves.
    """

    def __init__(self, cover: SphereCover, checker):
        self.cover, self.checker = cover, checker
        n_arm = checker.arm.collision_model.ngeoms
        self.self_pairs = np.array([[cover.group_of_geometry(i), cover.group_of_geometry(j)]
                                    for i, j in checker.pairs if j < n_arm], dtype=np.int64).reshape(-1, 2)
        self._pairs = Consts((self.self_pairs, np.int64))
        self._slot_pairs = {mode: self._slot_pair_map(*mode) for mode in ((False, False), (False, True), (True, False))}
        self.set_base()

    def _slot_pair_map(self, ignore_target: bool, approach: bool) -> Consts | None:
        """Each slot's coal pair (:func:`~ease_of_reach.arm.kernels.config_spheres_pairs`) under the
        checker's rule for these flags: the active pair of the slot's geometry and object (for the
        padded target, the pair with the unpadded one the fingers may touch during the approach: the
        padded shape the spheres test contains it), -1 where no pair is active. None if some slot
        would need two pairs (then every flagged configuration goes to the whole test)."""
        ch = self.checker
        gd = ch._data_for(ignore_target, approach)[0]
        active = {ch.pairs[k]: k for k in range(len(ch.pairs)) if gd.activeCollisionPairs[k]}
        geoms = np.unique(self.cover.geom)
        env = dict(zip([id(o) for o in ch.objects], ch._env_ids))
        boxes = [o for o in ch.objects if _primitive(o) is coal.Box]
        cyls = [o for o in ch.objects if _primitive(o) is coal.Cylinder]
        slots = []
        for obj in boxes + cyls:
            ids = [env[id(obj)]] + ([ch.contact_id] if obj.kind == "target" and ch.contact_id is not None else [])
            for g in geoms:
                found = [active[(int(g), k)] for k in ids if (int(g), k) in active]
                if len(found) > 1:
                    return None
                slots.append(found[0] if found else -1)
        for i, j in (ch.pairs[k] for k in range(ch.n_self_pairs)):
            slots.append(active.get((i, j), -1))
        return Consts((np.array(slots, dtype=np.int64), np.int64))

    def set_base(self) -> None:
        """Place the environment's shapes for the checker's current base."""
        self.scene = SphereScene.from_objects(self.checker.objects, self.checker.world_T_base, self.cover.joint)

    def maybe_hit_pairs(self, Q: np.ndarray, ignore_target: bool = False, approach: bool = False,
                        proofs: "PairProofs | None" = None) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """:meth:`maybe_hit` of configurations ``Q`` (N, dof), rad, with, for each, the checker's pairs
        the spheres cannot prove apart (under :meth:`~ease_of_reach.arm.collision.CollisionChecker.in_collision`'s
        rule for these flags): ``(hit, count, ids)`` of :func:`~ease_of_reach.arm.kernels.config_spheres_pairs`;
        coal need check ``ids[n, :count[n]]`` alone (``count[n]`` -1: every pair). None where the
        compiled pass does not apply (polytopes or voxels in the scene, no compiled kernels). ``proofs``
        (:class:`PairProofs` of the same checker): the pairs it proves apart dropped from the lists in the
        same call (``hit`` unchanged: ``count`` 0 where none is left)."""
        slot_pair = self._slot_pairs.get((ignore_target, approach))
        if slot_pair is None or self.scene.polytopes or self.scene.voxel_sets:
            return None
        return config_spheres_pairs(self.cover.consts, self.scene.consts, self._pairs, Q, slot_pair,
                                    proofs.args if proofs is not None else None)

    def maybe_hit(self, Q: np.ndarray) -> np.ndarray:
        """(N,) False where configuration ``Q[n]`` (rad) is proven collision-free by the spheres."""
        hit = self.scene.maybe_hit_configs(self.cover, Q, pairs=self._pairs)
        if hit is not None:
            return hit
        C = self.cover.centres(Q)
        hit = self.scene.maybe_hit(C, self.cover.radius, self.cover)
        rest = np.flatnonzero(~hit)
        if len(rest) and len(self.self_pairs):
            hit[rest] = pairs_hit(self.cover.consts, self._pairs, C[rest])
        return hit

    #: :meth:`unresolved`'s longest runs of configurations it halves no further (it marks them for the
    #: test one by one): in general, and where a sphere at the run's centre itself may touch
    SWEPT_LEAF, SWEPT_HIT_LEAF = 4, 64

    @functools.cached_property
    def _axes_local(self) -> Consts:
        """Each joint's axis in its own frame (dof, 3), for the compiled swept test."""
        return Consts((joint_axes_local(self.cover.axes, self.cover.oMi0), np.float64))

    def unresolved(self, Q: np.ndarray, stats: np.ndarray | None = None) -> np.ndarray | None:
        """(N,) bool: the configurations of the chain ``Q`` (N, dof), rad, in motion order (the check
        points of a segment, an approach's steps and the points between them), that the swept spheres
        do not prove collision-free, runs of them at once
        (:func:`~ease_of_reach.arm.kernels.swept_unresolved`: a run's spheres grown by how far their
        centres can move over its joint-space box). Every configuration left False would be proven free by
        :meth:`maybe_hit` too (the grown spheres contain its own, under every flag of the checker's
        rule: the target padded for every link), so its verdict is "free" either way; the True ones
        need the one-by-one test. None where the compiled pass does not apply (polytopes or voxels
        in the scene, no compiled kernels). ``stats`` (2,) int64: adds the runs tested and the
        configurations marked."""
        if self.scene.polytopes or self.scene.voxel_sets:
            return None
        return swept_unresolved(self.cover.consts, self.scene.consts, self._pairs, self._axes_local, Q,
                                leaf=self.SWEPT_LEAF, hit_leaf=self.SWEPT_HIT_LEAF, stats=stats)



class PairProofs:
    """The coal pairs of a :class:`~ease_of_reach.arm.collision.CollisionChecker` that the sphere
    prefilter leaves (:meth:`ConfigSpheres.maybe_hit_pairs`), proven apart before coal, a chunk of
    configurations in one compiled call (:func:`~ease_of_reach.arm.kernels.pairs_apart`): a link's
    solid hull against a box or cylinder of the checker (the table, the padded target, the unpadded one
    the fingers may touch during the approach, a box or cylinder obstacle: the shapes coal checks,
    padding included, read from the checker's own geometries), or two links' hulls, by their bounding
    spheres or a support plane of the two that GJK finds on the hulls' vertices, with a margin of
    :attr:`EPS` (m). A pair is dropped only on that proof, so coal's verdict on the rest is the
    configuration's; a mesh's piece, a point cloud, a link that is neither a convex hull nor a box
    stay with coal.
    Call :meth:`set_base` whenever the checker's base moves."""

    #: the margin (m) by which a pair must be proven apart: far above GJK's tolerance in coal
    #: (:data:`~ease_of_reach.arm.collision.GJK_TOLERANCE`, 1e-9) and the rounding of the placements
    EPS = 1e-5

    def __init__(self, bounds: HullBounds, cover: SphereCover, checker):
        self.bounds, self.cover, self.checker = bounds, cover, checker
        n_arm = checker.arm.collision_model.ngeoms
        gm = checker.geom_model
        self.solid_consts = self._solids(bounds, [gm.geometryObjects[i].geometry for i in range(n_arm)])
        solid = np.diff(self.solid_consts.arrays[1]) > 0
        kind, a, b = [], [], []
        half = np.zeros((len(checker.pairs), 3))
        for p, (i, j) in enumerate(checker.pairs):
            k = -1
            if j < n_arm:
                k = 2 if solid[i] and solid[j] else -1
            elif solid[i]:
                g = gm.geometryObjects[j].geometry
                if isinstance(g, coal.Box):
                    k, half[p] = 0, np.asarray(g.halfSide, dtype=float)
                elif isinstance(g, coal.Cylinder):
                    k, half[p, :2] = 1, (g.radius, g.halfLength)
            kind.append(k)
            a.append(i)
            b.append(j if j < n_arm else -1)
        #: each coal pair's kind: 0 a hull and a box, 1 a hull and a cylinder, 2 two hulls, -1 coal's alone
        self.kind = np.array(kind, dtype=np.int64)
        self._a, self._b, self._half = np.array(a, dtype=np.int64), np.array(b, dtype=np.int64), half
        #: each pair's hill climbing starts and last separating direction (hints, updated by the kernel)
        self.start = np.zeros((len(kind), 2), dtype=np.int64)
        self.direction = np.zeros((len(kind), 3))
        #: summed over the calls: pairs tested, proven apart, proven by a bounding sphere or the last
        #: direction (no GJK), and calls ended at an overlapping pair
        self.stats = np.zeros(4, dtype=np.int64)
        self.set_base()

    @staticmethod
    def _solids(bounds: HullBounds, geometries: list) -> Consts:
        """The solid hulls' points and vertex graphs (as :attr:`HullBounds.solid_consts`), and of each
        link that is a box (the Panda's fingers) its 8 corners, whose hull it is, with the cube's edges."""
        points, off, noff, nbr = [], [0], [0], []
        for l, g in enumerate(geometries):
            a, b = int(bounds.solid_offset[l]), int(bounds.solid_offset[l + 1])
            if b > a:
                P = bounds.solid_points[a:b]
                graph = [bounds.neighbours[bounds.neighbour_offset[v]:bounds.neighbour_offset[v + 1]]
                         for v in range(a, b)]
            elif isinstance(g, coal.Box):
                h = np.asarray(g.halfSide, dtype=float)
                P = np.array([[(-1) ** (1 + (c & 1)), (-1) ** (1 + (c >> 1 & 1)), (-1) ** (1 + (c >> 2 & 1))]
                              for c in range(8)], dtype=float) * h
                graph = [np.array([c ^ 1, c ^ 2, c ^ 4]) for c in range(8)]
            else:
                P, graph = np.zeros((0, 3)), []
            points.append(P)
            off.append(off[-1] + len(P))
            for nb in graph:
                nbr.extend(int(v) for v in nb)
                noff.append(noff[-1] + len(nb))
        return Consts((np.vstack(points).reshape(-1, 3), np.float64), (np.array(off), np.int64),
                      (np.array(noff), np.int64), (np.array(nbr, dtype=np.int64), np.int64))

    def set_base(self) -> None:
        """Read the environment's placements (``base_T_obj``) from the checker, for its current base."""
        gm = self.checker.geom_model
        P = len(self.kind)
        R, p = np.zeros((P, 9)), np.zeros((P, 3))
        placed = {}
        for k in np.flatnonzero((self.kind >= 0) & (self.kind <= 1)).tolist():
            j = self.checker.pairs[k][1]
            if j not in placed:
                M = gm.geometryObjects[j].placement
                placed[j] = (M.rotation.ravel(), M.translation)
            R[k], p[k] = placed[j]
        self._pairs = Consts((self.kind, np.int64), (self._a, np.int64), (self._b, np.int64), (R, np.float64),
                             (p, np.float64), (self._half, np.float64))
        #: the compiled call's constant arguments (:func:`~ease_of_reach.arm.kernels.pairs_apart_args`),
        #: None without the compiled kernels
        self.args = pairs_apart_args(self.cover.consts, self.bounds.consts, self.solid_consts, self._pairs,
                                     self.start, self.direction, self.EPS, self.stats)

    def prove(self, Q: np.ndarray, count: np.ndarray, ids: np.ndarray) -> bool:
        """Drop from ``ids[n, :count[n]]`` (:meth:`ConfigSpheres.maybe_hit_pairs`' lists of configurations
        ``Q`` (N, dof), rad) the pairs proven apart, ``count`` lowered in place; False without the
        compiled kernels (nothing dropped)."""
        return pairs_apart(Q, count, ids, self.args)
