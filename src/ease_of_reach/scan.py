"""A point cloud of a table with things on it, turned into a scene (``ers scene-from-points``).

The steps, each the field's algorithm as scikit-learn implements it, written here in NumPy (the same
random draws, the same results; importing scikit-learn took about a second, most of a scan's time):

1. **The table**: the highest horizontal plane of the cloud, found by RANSAC (scikit-learn's
   ``RANSACRegressor`` of a ``LinearRegression`` z = a·x + b·y + c, inliers within ``plane_tolerance``:
   :func:`_ransac_plane`). Up to three planes
   are fitted in turn (a floor, a seat, the table), each with at least ``min_plane_fraction`` of the
   points and tilted less than ``max_tilt``; the highest is the table. Its height is the inliers'
   median z, its footprint the smallest rectangle around the inliers (what the camera saw of it).
2. **The objects**: the points above the table top (by more than ``above``) are clustered by DBSCAN
   (scikit-learn's ``DBSCAN``: :func:`_dbscan_voxels`; neighbours within ``cluster_gap``), after a
   voxel downsample to ``resolution``.
3. **The target**: the cluster nearest ``target_xy`` if given (within ``target_reach``), else the tallest
   cylinder-like one (a circle fits its side wall's points: RMS residual under 8 % of the radius, where
   a square's is 10 % and a 4 cm cup's under 2 mm of noise 5 %; footprint
   rectangle's sides within 1.5 : 1). Its radius is the least-squares circle's through its side wall
   (10-80 % of its height; a depth camera sees one side of a cup: the fit uses the arc), its height
   the cluster's top (the median z of its points within 1 cm of their 99th percentile: the rim,
   through the noise).
4. **The obstacles**: every other cluster, either as the cloud itself (a ``points`` obstacle whose
   points go to a PLY file beside the scene; the exact engine checks their voxels) or as one box per
   cluster (``boxes``: the smallest rectangle around its footprint times its height, editable in
   ``ers view``; two objects whose boxes would overlap become one box, and an object whose box would
   reach into the cup stays a cloud).

Input is in the world frame (z up, metres), as a calibrated camera on the wheelchair gives it. The
scene keeps the default grid, arm and wheelchair; edit them in the written file.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import ErsError
from .shapes import ShapeFileError, _oriented_rect, box_proxy, read_points, unique_rows

__all__ = ["ScanOptions", "ScanResult", "sample_scan", "scene_from_points", "write_scan_scene"]


class ScanError(ErsError):
    """A scan that cannot be turned into a scene (one line, naming the file)."""


@dataclass(frozen=True)
class ScanOptions:
    """Settings of :func:`scene_from_points` (m, rad)."""

    resolution: float = 0.01  #: voxel downsample before clustering, and the points obstacle's resolution (m)
    plane_tolerance: float = 0.01  #: RANSAC inlier distance from the table plane (m)
    min_plane_fraction: float = 0.05  #: a plane needs this share of the points
    max_tilt: float = math.radians(10.0)  #: a table is within this of horizontal (rad)
    above: float = 0.01  #: objects start this far above the table top (m)
    cluster_gap: float = 0.025  #: DBSCAN's neighbour distance (m)
    min_cluster_points: int = 10  #: smaller clusters are noise
    target_reach: float = 0.10  #: the given target point must be this close to a cluster (m)
    seed: int = 0  #: RANSAC's random state


@dataclass
class ScanResult:
    """What :func:`scene_from_points` found."""

    scene: dict  #: a scene dict (obstacle ``file`` fields refer to ``obstacle_points``' file, if any)
    table_height: float  #: m
    table_points: int
    target_points: int
    clusters: int  #: objects found on the table, the target included
    obstacle_points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))  #: (n, 3) m



#: The step (m) to which ``scene-from-points`` rounds the target's radius and height: a depth camera's
#: reading of a cup moves by a millimetre or two from view to view, and each new size is a new target
#: for the estimate (its own empty map, tens of seconds); to 5 mm, views of one cup share it.
TARGET_STEP = 0.005


def _sample3(rng: np.random.RandomState, n: int) -> np.ndarray:
    """Three distinct indices of ``range(n)`` drawn as scikit-learn's ``sample_without_replacement``
    (method ``auto``) draws them from ``rng``: the same random stream, so the same RANSAC trials."""
    ratio = 3.0 / n
    if 0.01 < ratio < 0.99:
        return rng.permutation(n)[:3]
    if ratio < 0.2:  # tracking selection
        out, seen = [], set()
        for _ in range(3):
            j = rng.randint(n)
            while j in seen:
                j = rng.randint(n)
            seen.add(j)
            out.append(j)
        return np.asarray(out)
    out = np.arange(3)  # reservoir sampling
    for i in range(3, n):
        j = rng.randint(0, i + 1)
        if j < 3:
            out[j] = i
    return out


def _plane_fit(xy: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, float]:
    """Least squares z = a·x + b·y + c: ((a, b), c), computed as scikit-learn's ``LinearRegression``
    computes it (centred, LAPACK's ``gelsd`` with its cut-off 1e-6)."""
    xy_mean, z_mean = xy.mean(axis=0), z.mean()
    coef = np.linalg.lstsq(xy - xy_mean, z - z_mean, rcond=1e-6)[0]
    return coef, float(z_mean - xy_mean @ coef)


def _r2(z: np.ndarray, pred: np.ndarray) -> float:
    """The coefficient of determination (scikit-learn's ``r2_score``: 1 where both sums are 0, 0 where
    only the total is, NaN for fewer than two points)."""
    if len(z) < 2:
        return float("nan")
    num = float(((z - pred) ** 2).sum())
    den = float(((z - z.mean()) ** 2).sum())
    if den != 0.0:
        return 1.0 - num / den
    return 1.0 if num == 0.0 else 0.0


def _ransac_plane(xy: np.ndarray, z: np.ndarray, threshold: float, seed: int,
                  max_trials: int = 200, stop_probability: float = 0.99) -> tuple[np.ndarray, float, np.ndarray]:
    """RANSAC of the plane z = a·x + b·y + c through ``xy`` (n, 2), ``z`` (n,) (m): ((a, b), c) fitted to
    the largest consensus set (residual <= ``threshold`` m; ties to the better R²), and that set's mask.

    The algorithm of scikit-learn's ``RANSACRegressor(LinearRegression(), residual_threshold=threshold,
    random_state=seed, max_trials=max_trials)`` step by step (its random draws, its dynamic number of
    trials, its tie rule), so a scan gives the plane it gave there, without importing scikit-learn (a
    second of a scan's time). Raises ``ValueError`` when no trial has a consensus set.
    """
    rng = np.random.RandomState(seed)
    n = len(z)
    if n < 3:
        raise ValueError("RANSAC needs 3 points")
    best_n, best_score, best_mask = 1, -np.inf, None
    trials, limit = 0, max_trials
    eps = np.spacing(1)
    while trials < limit:
        trials += 1
        idx = _sample3(rng, n)
        coef, c = _plane_fit(xy[idx], z[idx])
        mask = np.abs(z - (xy @ coef + c)) <= threshold
        k = int(mask.sum())
        if k < best_n:
            continue
        score = _r2(z[mask], xy[mask] @ coef + c)
        if k == best_n and score < best_score:
            continue
        best_n, best_score, best_mask = k, score, mask
        nom = max(eps, 1 - stop_probability)
        denom = max(eps, 1 - (k / float(n)) ** 3)
        limit = min(limit, 0 if nom == 1 else (float("inf") if denom == 1 else
                                               abs(float(np.ceil(np.log(nom) / np.log(denom))))))
    if best_mask is None:
        raise ValueError("RANSAC found no consensus set")
    coef, c = _plane_fit(xy[best_mask], z[best_mask])
    return coef, c, best_mask


def _table_plane(points: np.ndarray, o: ScanOptions, source: str) -> tuple[float, np.ndarray]:
    """The table top's height (m) and its inliers' mask."""
    n = len(points)
    remaining = np.ones(n, dtype=bool)
    planes = []
    for _ in range(3):
        idx = np.flatnonzero(remaining)
        if len(idx) < max(10, o.min_plane_fraction * n):
            break
        sample = idx[:: max(1, len(idx) // 200_000)]
        try:
            (a, b), c, _ = _ransac_plane(np.ascontiguousarray(points[sample, :2]), points[sample, 2],
                                         o.plane_tolerance, o.seed)
        except ValueError:
            break
        resid = np.abs((points[idx, :2] @ np.array([a, b]) + c) - points[idx, 2])
        inl = idx[resid <= o.plane_tolerance]
        if len(inl) < o.min_plane_fraction * n:
            break
        tilt = math.atan(math.hypot(a, b))
        if tilt <= o.max_tilt:
            planes.append((float(np.median(points[inl, 2])), inl))
        remaining[inl] = False
    if not planes:
        raise ScanError(f"{source}: no table: no horizontal plane holds {o.min_plane_fraction:.0%} of the "
                        f"points (within {math.degrees(o.max_tilt):.0f}° of level; the scan must be in a "
                        f"z-up world frame)")
    h, inl = max(planes, key=lambda p: p[0])
    mask = np.zeros(n, dtype=bool)
    mask[inl] = True
    return h, mask


def _dbscan_voxels(keys: np.ndarray, resolution: float, eps: float, min_samples: int) -> np.ndarray:
    """DBSCAN's labels (-1 noise, else 0, 1, ... in the order of each cluster's first core point) of the
    voxel centres ``(keys + 0.5) * resolution`` (m; ``keys`` (k, 3) int64, sorted and distinct as
    :func:`~ease_of_reach.shapes.unique_rows` gives them): neighbours within ``eps`` m (the squared
    distance summed over x, y, z as scikit-learn's KD-tree sums it), a core point has ``min_samples``
    of them (itself included), a cluster is the core points joined through neighbours and the other
    points next to them, a point next to two clusters in the first. scikit-learn's ``DBSCAN``
    result, found through the voxels' integer offsets instead of a tree."""
    k = len(keys)
    if k == 0:
        return np.zeros(0, dtype=np.intp)
    centres = (keys + 0.5) * resolution
    lo = keys.min(axis=0)
    span = keys.max(axis=0) - lo + 1
    m = int(math.ceil(eps / resolution))
    span = span + 2 * m  # room for the offsets: a neighbour's key never wraps into another row
    packed = (((keys[:, 0] - lo[0] + m) * span[1] + (keys[:, 1] - lo[1] + m)) * span[2] + (keys[:, 2] - lo[2] + m))
    r = np.arange(-m, m + 1)
    offs = np.stack(np.meshgrid(r, r, r, indexing="ij"), axis=-1).reshape(-1, 3)
    step = np.abs(offs) * resolution  # the centres' distance along each axis
    offs = offs[((step * step).sum(axis=1) <= eps * eps * (1 + 1e-9)) & np.any(offs != 0, axis=1)]
    src, dst = [], []
    for d in offs:
        want = packed + (d[0] * span[1] + d[1]) * span[2] + d[2]
        j = np.minimum(np.searchsorted(packed, want), k - 1)
        hit = np.flatnonzero(packed[j] == want)
        src.append(hit)
        dst.append(j[hit])
    src = np.concatenate(src)
    dst = np.concatenate(dst)
    diff = centres[src] - centres[dst]
    rd = diff[:, 0] * diff[:, 0] + diff[:, 1] * diff[:, 1] + diff[:, 2] * diff[:, 2]
    near = rd <= eps * eps
    src, dst = src[near], dst[near]
    core = np.bincount(src, minlength=k) + 1 >= min_samples
    # the core points' components, each labelled by its smallest index (label propagation, halving)
    both = core[src] & core[dst]
    a, b = src[both], dst[both]
    comp = np.arange(k)
    while True:
        low = comp.copy()
        np.minimum.at(low, a, comp[b])
        low = low[low]
        if np.array_equal(low, comp):
            break
        comp = low
    labels = np.full(k, -1, dtype=np.intp)
    roots = np.unique(comp[core])  # ascending: a cluster's number is the order of its first core point
    labels[core] = np.searchsorted(roots, comp[core])
    # a border point (not core, next to a core point) joins the first cluster next to it
    edge = core[dst] & ~core[src]
    if edge.any():
        border = np.full(k, np.iinfo(np.intp).max, dtype=np.intp)
        np.minimum.at(border, src[edge], labels[dst[edge]])
        hit = border < np.iinfo(np.intp).max
        labels[hit] = border[hit]
    return labels


def _wall(points: np.ndarray, h: float) -> np.ndarray:
    """The side wall of an object's points (n, 3) on a table at ``h`` m: between 10 % and 80 % of its
    height (not its lid or rim, nor the table's edge under it)."""
    top = np.percentile(points[:, 2], 99.0) - h
    z = points[:, 2] - h
    wall = points[(z > 0.1 * top) & (z < 0.8 * top)]
    return wall if len(wall) >= 3 else points


def _circle(xy: np.ndarray) -> tuple[np.ndarray, float, float]:
    """Least-squares circle through points ``xy`` (n, 2): centre, radius, RMS radial residual (m)."""
    A = np.column_stack([2 * xy, np.ones(len(xy))])
    sol, *_ = np.linalg.lstsq(A, (xy ** 2).sum(axis=1), rcond=None)
    c = sol[:2]
    r = math.sqrt(max(sol[2] + c @ c, 0.0))
    res = float(np.sqrt(np.mean((np.hypot(*(xy - c).T) - r) ** 2)))
    return c, r, res


def scene_from_points(points: np.ndarray, target_xy=None, obstacles: str = "points",
                      options: ScanOptions = ScanOptions(), source: str = "<points>") -> ScanResult:
    """The scene a cloud ``points`` (n, 3), world frame, m, shows (the steps: this module's docstring).

    ``target_xy``: a point (m) near the object to grasp (default: the tallest cylinder-like object);
    ``obstacles``: ``"points"`` (the cloud itself) or ``"boxes"``. Raises :class:`ScanError`.
    """
    from .scene import load_default_scene

    if obstacles not in ("points", "boxes"):
        raise ValueError(f"obstacles must be 'points' or 'boxes', not {obstacles!r}")
    o = options
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    if len(pts) < 10:
        raise ScanError(f"{source}: {len(pts)} point{'' if len(pts) == 1 else 's'}: too few for a scan (at least 10)")
    h, on_table = _table_plane(pts, o, source)
    table_xy = pts[on_table, :2]
    above = pts[(pts[:, 2] > h + o.above) & ~on_table]
    if len(above) == 0:
        raise ScanError(f"{source}: nothing stands on the table (no point {o.above:g} m above its top at {h:.3f} m)")
    # keep what stands over the table's seen extent (plus the gap): not the wall behind it
    lo, hi = table_xy.min(axis=0) - o.cluster_gap, table_xy.max(axis=0) + o.cluster_gap
    above = above[np.all((above[:, :2] >= lo) & (above[:, :2] <= hi), axis=1)]
    keys, own = unique_rows(np.floor(above / o.resolution).astype(np.int64), return_inverse=True)  # own: each point's voxel
    vox = (keys + 0.5) * o.resolution
    if len(vox) < o.min_cluster_points:
        raise ScanError(f"{source}: nothing stands on the table (only {len(vox)} voxels above it)")
    # neighbours within the gap, and at least a voxel's diagonal (coarse voxels must still touch)
    labels = _dbscan_voxels(keys, o.resolution, max(o.cluster_gap, 1.8 * o.resolution), 3)
    clusters = [np.flatnonzero(labels == k) for k in range(labels.max() + 1)]
    clusters = [c for c in clusters if len(c) >= o.min_cluster_points]
    if not clusters:
        raise ScanError(f"{source}: no object on the table (every cluster under {o.min_cluster_points} voxels)")

    def top(c):
        return float(vox[c, 2].max() + 0.5 * o.resolution - h)

    if target_xy is not None:
        t = np.asarray(target_xy, dtype=float)
        gaps = [float(np.hypot(*(vox[c, :2] - t).T).min()) for c in clusters]
        ti = int(np.argmin(gaps))
        if gaps[ti] > o.target_reach:
            raise ScanError(f"{source}: no object within {o.target_reach:g} m of the target point "
                            f"({t[0]:g}, {t[1]:g}); the nearest is {gaps[ti]:.2f} m away")
    else:
        cands = []
        for i, c in enumerate(clusters):
            xy = _wall(above[np.isin(own, c)], h)[:, :2]
            _, r, res = _circle(xy)
            _, size, _ = _oriented_rect(xy)
            if r > 0 and res < 0.08 * r and max(size) / max(min(size), 1e-9) <= 1.5 and r < 0.2:
                cands.append((top(c), i))
        if not cands:
            raise ScanError(f"{source}: no cylinder-like object on the table to grasp; give its position "
                            f"(--target X,Y)")
        ti = max(cands)[1]
    tc = clusters[ti]
    # The target from the full-resolution points of its voxels (a better circle than the voxel centres).
    target_pts = above[np.isin(own, tc)]
    c, r, _ = _circle(_wall(target_pts, h)[:, :2])
    z99 = np.percentile(target_pts[:, 2], 99.0)
    height = float(np.median(target_pts[target_pts[:, 2] > z99 - 0.01, 2]) - h)  # the rim, through the noise
    scene = load_default_scene().to_dict()
    # Measured values to the millimetre; the target's size to TARGET_STEP, which a depth camera does not
    # read better (its rim and wall move by a millimetre or two from view to view): a re-scan of the same
    # table then finds its target's maps in the cache (one more where a reading falls on a step's edge).
    mm = lambda v: round(float(v), 3)  # noqa: E731
    step = lambda v: round(max(round(float(v) / TARGET_STEP), 1) * TARGET_STEP, 6)  # noqa: E731
    fp = _footprint(table_xy)
    scene["table"] = {"height": mm(h), "footprint": {"center": [mm(v) for v in fp["center"]],
                                                     "size": [mm(v) for v in fp["size"]], "yaw": mm(fp["yaw"])}}
    scene["target"] = {"position": [mm(c[0]), mm(c[1])], "radius": step(r), "height": step(height)}
    others = [cl for i, cl in enumerate(clusters) if i != ti]
    obstacle_pts = above[np.isin(own, np.concatenate(others))] if others else np.zeros((0, 3))
    scene["obstacles"] = []
    if obstacles == "boxes":
        from pydantic import ValidationError

        from .scene import BoxObstacle, Target, shapes_overlap

        try:
            cup = Target(**scene["target"])
        except ValidationError:
            raise ScanError(f"{source}: the target found is not a cup (radius {scene['target']['radius']:g} m, "
                            f"height {scene['target']['height']:g} m); give its position (--target X,Y)") from None
        boxes, groups = _boxes(vox, others, o.resolution, h)
        near = [g for b, g in zip(boxes, groups) if shapes_overlap(BoxObstacle(**b), cup)]
        scene["obstacles"] = [b for b in boxes if not shapes_overlap(BoxObstacle(**b), cup)]
        # an object whose box would reach into the cup stays a cloud
        obstacle_pts = above[np.isin(own, np.concatenate(near))] if near else np.zeros((0, 3))
    if len(obstacle_pts):
        scene["obstacles"].append({"shape": "points", "file": "", "resolution": float(o.resolution)})
    return ScanResult(scene, float(h), int(on_table.sum()), int(len(target_pts)), len(clusters), obstacle_pts)


def _footprint(xy: np.ndarray) -> dict:
    centre, size, yaw = _oriented_rect(xy)
    return {"center": [float(centre[0]), float(centre[1])], "size": [float(size[0]), float(size[1])], "yaw": float(yaw)}


def _boxes(vox: np.ndarray, clusters: list[np.ndarray], resolution: float, h: float) -> tuple[list[dict], list]:
    """One box per cluster of voxels ``vox``, and the clusters (voxel indices) they hold: two clusters
    whose boxes overlap become one (a scene's boxes may touch, not overlap)."""
    from .scene import BoxObstacle, shapes_overlap

    groups = [np.asarray(c) for c in clusters]
    while True:
        boxes = [_as_box(vox[g], resolution, h) for g in groups]
        shapes = [BoxObstacle(**b) for b in boxes]
        pair = next(((i, j) for i in range(len(shapes)) for j in range(i) if shapes_overlap(shapes[i], shapes[j])), None)
        if pair is None:
            return boxes, groups
        i, j = pair
        groups[j] = np.concatenate([groups[j], groups[i]])
        del groups[i]


def _as_box(p: np.ndarray, resolution: float, h: float) -> dict:
    """A box obstacle's fields around voxel centres ``p`` (n, 3) of a table at ``h`` m."""
    half = 0.5 * resolution
    # the voxels' own extent: the centres' rectangle grown by half a voxel each side
    b = box_proxy(p[:, :2], float(p[:, 2].max() + half - h))
    b["size"] = (b["size"][0] + 2 * half, b["size"][1] + 2 * half, b["size"][2])

    def tidy(v):  # to the micrometre (and the microradian): 0.1, not 0.09999999999999999 or -1.2e-18
        return round(float(v), 6) + 0.0 if isinstance(v, (int, float, np.floating)) else v

    return {k: ([tidy(x) for x in v] if isinstance(v, (tuple, list)) else tidy(v)) for k, v in b.items()}


def write_scan_scene(scan: str | os.PathLike[str], out: str | os.PathLike[str], target_xy=None,
                     obstacles: str = "points", options: ScanOptions = ScanOptions()) -> ScanResult:
    """Read ``scan`` (PLY/PCD), find its scene and write it to ``out`` (YAML, or JSON by suffix); a
    ``points`` obstacle's cloud goes to ``<out stem>-obstacles.ply`` beside it. Both are written to
    temporary names and renamed only when the scene validates. Raises :class:`ScanError` /
    :class:`~ease_of_reach.errors.SceneError`."""
    source = os.fspath(scan)
    try:
        pts = read_points(source)
    except ShapeFileError as exc:
        msg = str(exc)
        raise ScanError(msg if msg.startswith(source) else f"{source}: {msg}") from None
    result = scene_from_points(pts, target_xy, obstacles, options, source)
    out = Path(out)
    side = out.with_name(out.stem + "-obstacles.ply")
    paths = [out, side] if len(result.obstacle_points) else [out]
    try:
        _write(result, out, side, paths)
    except OSError as exc:
        raise ScanError(f"{out}: cannot write file: {exc.strerror or exc}") from None
    return result


def _write(result: ScanResult, out: Path, side: Path, paths: list[Path]) -> None:
    """The scene (and its cloud) to temporary names, renamed once the scene validates."""
    import json

    import yaml

    from .fileio import atomic_paths
    from .scene import scene_from_dict
    from .shapes import write_ply_points

    with atomic_paths(*paths) as tmps:
        data = result.scene
        if len(result.obstacle_points):
            write_ply_points(tmps[1], result.obstacle_points)
            k = next(i for i, ob in enumerate(data["obstacles"]) if ob["shape"] == "points")
            checked = {**data, "obstacles": [*data["obstacles"][:k], {**data["obstacles"][k], "file": os.fspath(tmps[1])},
                                             *data["obstacles"][k + 1:]]}
            scene_from_dict(checked, source=os.fspath(out))  # validate with the cloud at its temporary name
            data["obstacles"][k]["file"] = side.name  # relative: found from the scene's folder
        else:
            scene_from_dict(data, source=os.fspath(out))
        text = (json.dumps(data, indent=2) + "\n" if out.suffix.lower() == ".json"
                else yaml.safe_dump(data, sort_keys=False, default_flow_style=None))
        Path(tmps[0]).write_text(text, encoding="utf-8")


# ---------------------------------------------------------------------------------------------
# Scans sampled from scenes: for tests, benchmarks and trying the command.
# ---------------------------------------------------------------------------------------------


def sample_scan(scene, spacing: float = 0.005, noise: float = 0.002, seed: int = 0,
                table_margin: float = 0.3, floor: bool = True) -> np.ndarray:
    """A synthetic depth scan of ``scene`` (n, 3), world frame, m: the table top (its footprint, or a
    square ``table_margin`` m beyond the objects), the floor around it (``floor``), and the surfaces of
    the cup and the obstacles sampled about every ``spacing`` m, each point moved by Gaussian
    ``noise`` (m, per axis). Every surface is sampled (no occlusion): an upper bound of what a camera
    sees."""
    import trimesh

    rng = np.random.default_rng(seed)
    h = scene.table.height
    parts = []
    fp = scene.table.footprint
    if fp is not None:
        cx, cy = fp.center
        sx, sy = fp.size
        yaw = fp.yaw
    else:
        xy = np.array([scene.target.position] + [p.position for p in scene.primitive_obstacles])
        cx, cy = xy.mean(axis=0)
        sx, sy = np.ptp(xy, axis=0) + 2 * table_margin
        yaw = 0.0
    n_top = int(sx * sy / spacing**2)
    u = rng.uniform(-0.5, 0.5, (n_top, 2)) * [sx, sy]
    c, s = math.cos(yaw), math.sin(yaw)
    top = np.column_stack([cx + c * u[:, 0] - s * u[:, 1], cy + s * u[:, 0] + c * u[:, 1], np.full(n_top, h)])
    keep = np.ones(len(top), dtype=bool)  # the objects' bases hide the table under them
    solids = [t.as_obstacle() for t in scene.targets]  # every target, a cylinder or a box
    for p in [*solids, *scene.primitive_obstacles]:
        keep &= ~_inside_xy(p, top[:, :2])
    parts.append(top[keep])
    if floor:
        n_floor = int((sx + 1.0) * (sy + 1.0) / (2 * spacing) ** 2)
        f = rng.uniform(-0.5, 0.5, (n_floor, 2)) * [sx + 1.0, sy + 1.0]
        parts.append(np.column_stack([cx + f[:, 0], cy + f[:, 1], np.zeros(n_floor)]))
    for o in [*solids, *scene.obstacles]:
        if o.shape == "cylinder":
            m = trimesh.creation.cylinder(radius=o.radius, height=o.height, sections=48)
            m.apply_translation([o.position[0], o.position[1], h + o.height / 2])
        elif o.shape == "box":
            m = trimesh.creation.box(o.size)
            m.apply_transform(_yaw_at(o.position, h + o.size[2] / 2, o.yaw))
        elif o.shape == "mesh":
            g = o.geometry()
            m = trimesh.Trimesh(g.vertices, g.faces, process=False)
            m.apply_transform(_yaw_at(o.position, h, o.yaw))
        else:
            parts.append(o.geometry(h).points)
            continue
        n = max(50, int(m.area / spacing**2))
        p, fi = trimesh.sample.sample_surface(m, n, seed=int(rng.integers(2**31)))
        p = p[m.face_normals[fi][:, 2] > -0.5]  # the bottom face stands on the table: unseen
        parts.append(p)
    pts = np.vstack(parts)
    return pts + rng.normal(0.0, noise, pts.shape) if noise > 0 else pts


def _yaw_at(xy, z: float, yaw: float) -> np.ndarray:
    """The 4 x 4 transform that turns by ``yaw`` (rad) about z and puts the origin at (x, y, z) (m)."""
    T = np.eye(4)
    T[:2, :2] = [[math.cos(yaw), -math.sin(yaw)], [math.sin(yaw), math.cos(yaw)]]
    T[:3, 3] = [xy[0], xy[1], z]
    return T


def _inside_xy(p, xy: np.ndarray) -> np.ndarray:
    d = xy - np.asarray(p.position, dtype=float)
    if getattr(p, "shape", "cylinder") == "box":
        c, s = math.cos(p.yaw), math.sin(p.yaw)
        lx, ly = c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]
        return (np.abs(lx) <= p.size[0] / 2) & (np.abs(ly) <= p.size[1] / 2)
    return np.hypot(d[:, 0], d[:, 1]) <= p.radius
