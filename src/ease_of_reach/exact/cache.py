"""The empty-scene cache: the key of an empty map, its ``.npz`` format, and where the files live.

The exact engine computes the empty scene's map once per arm, grid, settings and seed (Eq. 1 makes
every scene with obstacles start from it) and keeps it as ``empty-<key>.npz`` (arrays only, no
objects) in the user cache, next to the ones shipped with the package. Each file carries a checksum of
its content (:func:`~ease_of_reach.fileio.save_checked_npz`), checked on read: a file that is garbled
(one line of warning), truncated, foreign, of another key or of an older format is a cache miss, never
an error, and is computed again. A cache folder that cannot be written costs the next run the
computation, never this run its result (one line of warning). Needs neither OMPL nor
coal nor pinocchio (the arm's identity comes from its file, :mod:`~ease_of_reach.arm.catalog`).
Lengths are metres, angles radians.
"""

from __future__ import annotations

import hashlib
import json
from collections import OrderedDict
from pathlib import Path

import numpy as np

from ..fileio import cache_warning, default_cache_dir, load_checked_npz, remove_stale_temps, save_checked_npz  # noqa: F401
from ..grasps import N_DIRECTIONS
from .records import ENGINE_VERSION, OK, UNREACHABLE, ExactOptions, GraspRecord
from ..memo import cached


#: Version of the ``.npz`` layout (part of the key): 2 added ``grasp_q``.
CACHE_FORMAT = 2


def packaged_empty_dir():
    """The folder of empty-scene maps shipped with the package."""
    from importlib.resources import files

    return files("ease_of_reach") / "data" / "empty"


def library_versions() -> dict[str, str]:
    """Versions of the libraries whose numbers an exact map depends on (IK, collision, planner, arrays,
    and the package the shipped arms' URDFs and meshes come from; a user arm's own mesh files are not
    hashed: after editing them, clear the cache). Read once a process (each read of the installed
    packages' metadata costs about 30 ms): a copy each call."""
    return dict(_library_versions())


@cached("exact.cache._library_versions", 1, "the versions of the libraries an empty map's key names")
def _library_versions() -> dict[str, str]:
    from importlib.metadata import PackageNotFoundError, version

    out = {}
    for dist in ("pin", "coal", "ompl", "numpy", "eaik", "example-robot-data"):
        try:
            out[dist] = version(dist)
        except PackageNotFoundError:
            out[dist] = "absent"
    return out


def target_identity(target) -> dict:
    """What of the target an empty map depends on (not its position: maps are target-relative): a
    cylinder's radius and height (the only fields of the first cache keys, kept so that their files stay
    valid), a box's size and yaw, and the grasp height when it is not the default half-way up."""
    if target.shape == "box":
        out = {"shape": "box", "size": list(target.size), "yaw": target.yaw}
    else:
        out = {"radius": target.radius, "height": target.height}
    if target.grasp_height is not None:
        out["grasp_z"] = target.grasp_z
    return out


def grid_offset_of(scene) -> tuple[float, float]:
    """(ox, oy), m, rounded to 9 decimals: where ``scene``'s grid centre lies from its target (0, 0 for a
    grid on it)."""
    (cx, cy), (tx, ty) = scene.grid_center, scene.target.position
    return round(cx - tx, 9), round(cy - ty, 9)


def grid_offset(scene) -> dict:
    """The grid's centre relative to the target when it is not on the target (``grid.center``, e.g. a
    scene of several targets' second one, :meth:`~ease_of_reach.scene.Scene.for_target`): ``{"offset":
    [dx, dy]}`` (m, :func:`grid_offset_of`), else nothing (a grid on the target keys as a scene without
    ``grid.center``)."""
    d = list(grid_offset_of(scene))
    return {"offset": d} if d != [0.0, 0.0] else {}


def empty_key(scene, options: ExactOptions, seed: int) -> str:
    """Identity of an empty-scene map: what it depends on, hashed (target-relative, so position-free):
    the engine, the library versions, the arm (name, URDF hash, description), the options, the grid
    (and its centre's offset from the target, :func:`grid_offset`),
    the target's size, the base height above the table and the seed."""
    from ..arm.catalog import describe_arm

    ident = {
        "engine": ENGINE_VERSION,
        "format": CACHE_FORMAT,
        "versions": library_versions(),
        "arm": describe_arm(scene.arm.name).identity(),
        "options": options.to_dict(),
        "grid": {"cells": scene.grid.cells, "spacing": scene.grid.spacing, **grid_offset(scene)},
        "target": target_identity(scene.target),
        "base_above_table": round(scene.base_height - scene.table.height, 9),
        "seed": int(seed),
    }
    if scene.table_is_slab:  # the map is no longer target-relative alone: where the table's edges are
        fp = scene.table.footprint
        ident["table_slab"] = {"center_from_target": [round(fp.center[i] - scene.target.position[i], 9) for i in (0, 1)],
                               "size": list(fp.size), "yaw": fp.yaw, "thickness": scene.table.thickness}
    return hashlib.sha256(json.dumps(ident, sort_keys=True).encode()).hexdigest()[:20]


def empty_file_name(key: str) -> str:
    """The cache file name of the empty map of ``key``."""
    return f"empty-{key}.npz"


def save_empty(path, n: int, recs: dict, key: str, dof: int) -> bool:
    """Write the empty scene's records ({(ix, iy): records} of an n x n grid, configurations of ``dof``
    joints) as ``.npz`` (no objects, with its checksum), atomically: statuses, pre-grasp and grasp
    configurations, ragged paths and the approach configurations of every ``ok`` record. Returns whether
    it was written: a folder that cannot be written is one line of warning, not an error."""
    status = np.full((n, n, N_DIRECTIONS), UNREACHABLE, dtype=np.int8)
    q = np.full((n, n, N_DIRECTIONS, dof), np.nan)
    grasp_q = np.full((n, n, N_DIRECTIONS, dof), np.nan)
    index = np.zeros((n, n, N_DIRECTIONS, 2), dtype=np.int64)
    aindex = np.zeros((n, n, N_DIRECTIONS, 2), dtype=np.int64)
    chunks, achunks, offset, aoffset = [], [], 0, 0
    for (ix, iy), rows in sorted(recs.items(), key=lambda kv: (kv[0][1], kv[0][0])):
        for r in rows:
            status[iy, ix, r.direction] = r.status
            if r.status == OK:
                q[iy, ix, r.direction] = r.q
                grasp_q[iy, ix, r.direction] = r.grasp_q
                index[iy, ix, r.direction] = (offset, len(r.path))
                chunks.append(r.path)
                offset += len(r.path)
                aindex[iy, ix, r.direction] = (aoffset, len(r.approach))
                achunks.append(r.approach)
                aoffset += len(r.approach)
    paths = np.concatenate(chunks) if chunks else np.zeros((0, dof))
    approach = np.concatenate(achunks) if achunks else np.zeros((0, dof))
    written = write_cache_npz(path, key=np.array(key), status=status, q=q, index=index, paths=paths,
                              approach_index=aindex, approach=approach, grasp_q=grasp_q)
    if not written:  # kept for this process instead (find_empty reads it): computed once a run, not twice
        _UNSAVED[key] = recs
        _UNSAVED.move_to_end(key)
        while len(_UNSAVED) > UNSAVED_KEPT:
            _UNSAVED.popitem(last=False)
    return written


#: The empty maps this process computed and could not write (a cache folder it cannot write), by key:
#: the last :data:`UNSAVED_KEPT`, for :func:`find_empty` (a few MB each).
_UNSAVED: "OrderedDict[str, dict]" = OrderedDict()
UNSAVED_KEPT = 4


#: The cache folders this process found it cannot write (their warning said once).
_UNWRITABLE: set[str] = set()


def cache_writable(folder=None) -> bool:
    """Whether this process can keep files in the cache folder ``folder`` (default
    :func:`~ease_of_reach.fileio.default_cache_dir`): it is made if missing, then a file is created in it
    and removed (what root may not write either, /proc or a read-only mount, is found so, where
    ``os.access`` says yes). A folder found writable is not asked again in this process."""
    import tempfile

    folder = Path(folder or default_cache_dir())
    if str(folder) in _UNWRITABLE:
        return False
    if str(folder) in _WRITABLE:
        return True
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=folder, prefix=".ers-probe-"):
            pass
    except OSError:
        return False
    _WRITABLE.add(str(folder))
    return True


#: The cache folders this process found it can write (:func:`cache_writable`).
_WRITABLE: set[str] = set()


def write_cache_npz(path, compressed: bool = True, **arrays) -> bool:
    """:func:`~ease_of_reach.fileio.save_checked_npz` into a cache folder, cleaning the folder of
    temporaries a killed process left; False if the folder cannot be written, with one line of warning
    per folder and process (a new target's first estimate writes four files: one line, not four)."""
    path = Path(path)
    try:
        if path.parent.is_dir():
            remove_stale_temps(path.parent)
        save_checked_npz(path, compressed, **arrays)
        return True
    except OSError as exc:
        why = "not a folder" if isinstance(exc, (FileExistsError, NotADirectoryError)) else exc.strerror or type(exc).__name__
        if str(path.parent) not in _UNWRITABLE:
            _UNWRITABLE.add(str(path.parent))
            cache_warning(f"{path.parent}: cannot write the cache ({why}); {path.name} (and what else this run "
                          "computes) is not kept, the next run computes it again (set ERS_CACHE_DIR to a folder "
                          "you can write)")
        return False


def load_empty(path, n: int, key: str) -> dict | None:
    """The records written by :func:`save_empty`, or None if the file is not a valid cache for ``key``."""
    z = load_checked_npz(path)
    try:
        if z is None or str(z["key"]) != key or z["status"].shape != (n, n, N_DIRECTIONS):
            return None
        status, q, index, paths = z["status"], z["q"], z["index"], z["paths"]
        aindex, approach, grasp_q = z["approach_index"], z["approach"], z["grasp_q"]
        if not _consistent(n, status, q, index, paths, aindex, approach, grasp_q):
            return None
    except (KeyError, ValueError, TypeError):
        return None  # a foreign or older-format file is a cache miss
    out = {}
    for iy in range(n):
        for ix in range(n):
            rows = []
            for k in range(N_DIRECTIONS):
                s = int(status[iy, ix, k])
                if s == OK:
                    a, m = index[iy, ix, k]
                    b, l = aindex[iy, ix, k]
                    rows.append(GraspRecord(ix, iy, k, s, q[iy, ix, k].copy(), paths[a:a + m].copy(),
                                            approach[b:b + l].copy(), grasp_q[iy, ix, k].copy()))
                else:
                    rows.append(GraspRecord(ix, iy, k, s))
            out[(ix, iy)] = rows
    return out


def _consistent(n, status, q, index, paths, aindex, approach, grasp_q) -> bool:
    """Whether the arrays fit together (every ``ok`` record's slices inside the ragged arrays)."""
    shape = (n, n, N_DIRECTIONS)
    if q.shape[:3] != shape or grasp_q.shape != q.shape or index.shape != (*shape, 2) or aindex.shape != (*shape, 2):
        return False
    if paths.ndim != 2 or approach.ndim != 2 or paths.shape[1] != q.shape[3] or approach.shape[1] != q.shape[3]:
        return False
    ok = status == OK
    a, m = index[ok].T if ok.any() else (np.zeros(0), np.zeros(0))
    b, l = aindex[ok].T if ok.any() else (np.zeros(0), np.zeros(0))
    return bool(np.all(a >= 0) and np.all(m >= 0) and np.all(a + m <= len(paths))
                and np.all(b >= 0) and np.all(l >= 0) and np.all(b + l <= len(approach)))


def find_empty(scene, options: ExactOptions, seed: int, cache_dir=None, packaged: bool = True) -> dict | None:
    """The cached empty-scene records of ``scene``'s grid, from the package's folder (``packaged``)
    or the user cache (``cache_dir``, default :func:`default_cache_dir`), or kept by this process where
    it could not write them (:func:`save_empty`); None if none has them."""
    key = empty_key(scene, options, seed)
    name = empty_file_name(key)
    folders = [Path(str(packaged_empty_dir()))] if packaged else []
    folders.append(Path(cache_dir) if cache_dir else default_cache_dir())
    for folder in folders:
        recs = load_empty(folder / name, scene.grid.cells, key) if (folder / name).is_file() else None
        if recs is not None:
            return recs
    return _UNSAVED.get(key)  # computed by this process, its cache folder not writable
