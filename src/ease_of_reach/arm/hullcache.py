"""The arm's convex hulls, kept on disk between processes.

Every worker process of the exact engine, and every command that checks collisions, needs the arm's
collision geometry with each link mesh replaced by its convex hull. Reading the meshes (assimp) and
building the hulls (qhull) takes ~0.4 s for the JACO; reading the finished geometry back takes ~15 ms.
So :meth:`~ease_of_reach.arm.model.Arm.load` keeps it in ``<cache>/hulls/`` (``<cache>``:
``$ERS_CACHE_DIR`` or ``~/.cache/ease_of_reach``, as the empty-scene maps).

The file is pinocchio's own binary serialisation of the ``GeometryModel`` (coal's for the hulls: the
same points, faces and neighbour lists, so every collision answer is the same bit for bit); it is not
Python's pickle, and it is read only from the cache folder this package wrote. It is used only when
its sidecar JSON names the same key (the URDF text, the joints kept and locked, the libraries'
versions) and every mesh file it was built from still has the size and modification time recorded;
anything else (missing, stale, unreadable) is rebuilt from the meshes, silently. Writes are atomic.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import pinocchio as pin

#: Version of the file layout (part of the key).
FORMAT = 1


def cache_dir() -> Path:
    """``<cache>/hulls`` (see the module docstring)."""
    from ..exact.cache import default_cache_dir

    return default_cache_dir() / "hulls"


def arm_key(arm) -> str:
    """What the hulls depend on besides the mesh files: the URDF, the joints, the libraries."""
    import coal

    spec = arm.spec
    doc = {"format": FORMAT, "urdf": hashlib.sha256(arm.urdf_text.encode()).hexdigest(),
           "joints": list(spec.joints), "fixed": {k: float(v) for k, v in sorted(spec.fixed_joints.items())},
           "package_dirs": [str(d) for d in arm.package_dirs], "pinocchio": pin.__version__,
           "coal": getattr(coal, "__version__", "?")}
    return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()[:32]


def _mesh_stats(geom: pin.GeometryModel) -> dict[str, list[int]]:
    out = {}
    for go in geom.geometryObjects:
        path = go.meshPath
        if path and os.path.isfile(path):
            st = os.stat(path)
            out[path] = [int(st.st_size), int(st.st_mtime_ns)]
    return out


def load(key: str) -> pin.GeometryModel | None:
    """The cached convex geometry of ``key``, or None if there is none or it is stale or unreadable."""
    d = cache_dir()
    meta_path, bin_path = d / f"{key}.json", d / f"{key}.bin"
    try:
        meta = json.loads(meta_path.read_text())
        if meta.get("key") != key:
            return None
        for path, stat in meta["meshes"].items():
            st = os.stat(path)
            if [int(st.st_size), int(st.st_mtime_ns)] != stat:
                return None
        geom = pin.GeometryModel()
        geom.loadFromBinary(str(bin_path))
        if geom.ngeoms != meta["ngeoms"] or [g.name for g in geom.geometryObjects] != meta["names"]:
            return None
        return geom
    except (OSError, ValueError, KeyError, TypeError, RuntimeError):
        return None


def save(key: str, geom: pin.GeometryModel) -> None:
    """Keep ``geom`` under ``key`` (atomically; a folder that cannot be written is skipped)."""
    d = cache_dir()
    meta = {"key": key, "ngeoms": int(geom.ngeoms), "names": [g.name for g in geom.geometryObjects],
            "meshes": _mesh_stats(geom)}
    try:
        d.mkdir(parents=True, exist_ok=True)
        tmp_bin, tmp_meta = d / f".{key}.{os.getpid()}.bin", d / f".{key}.{os.getpid()}.json"
        geom.saveToBinary(str(tmp_bin))
        tmp_meta.write_text(json.dumps(meta))
        os.replace(tmp_bin, d / f"{key}.bin")  # the binary first: the sidecar makes the pair valid
        os.replace(tmp_meta, d / f"{key}.json")
    except (OSError, RuntimeError):
        for p in (d / f".{key}.{os.getpid()}.bin", d / f".{key}.{os.getpid()}.json"):
            try:
                p.unlink()
            except OSError:
                pass
