"""The arm's convex hulls, kept on disk between processes.

Every worker process of the exact engine, and every command that checks collisions, needs the arm's
collision geometry with each link mesh replaced by its convex hull. Reading the meshes (assimp) and
building the hulls (qhull) takes ~0.4 s for the JACO; reading the finished geometry back takes ~15 ms.
So :meth:`~ease_of_reach.arm.model.Arm.load` keeps it in ``<cache>/hulls/`` (``<cache>``:
``$ERS_CACHE_DIR`` or ``~/.cache/ease_of_reach``, as the empty-scene maps).

The file is pinocchio's own binary serialisation of the ``GeometryModel`` (coal's for the hulls: the
same points, faces and neighbour lists, so every collision answer is the same bit for bit); it is not
Python's pickle, and it is read only from the cache folder this package wrote. It is used only when
its sidecar JSON (itself checksummed) names the same key (the URDF text, the joints kept and locked, the
libraries' versions), the SHA-256 of the binary's bytes matches the one the sidecar recorded (the
bytes reach ``loadFromBinary`` only then: garbled bytes there give wrong hulls or a segfault), and
every mesh file it was built from still has the size and modification time recorded. A missing or stale
file is rebuilt from the meshes silently, a damaged one with one line of warning. Writes are atomic; a
folder that cannot be written is skipped (the hulls are built again next time).
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import pinocchio as pin

#: Version of the file layout (part of the key): 2 added the checksums.
FORMAT = 2


def cache_dir() -> Path:
    """``<cache>/hulls`` (see the module docstring)."""
    from ..fileio import default_cache_dir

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


def _meta_digest(meta: dict) -> str:
    """SHA-256 of the sidecar's fields but its own checksum."""
    doc = {k: v for k, v in meta.items() if k != "check"}
    return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()


def load(key: str) -> pin.GeometryModel | None:
    """The cached convex geometry of ``key``, or None if there is none, it is stale, or it fails a
    checksum (then one line of warning on stderr)."""
    from ..fileio import cache_warning

    d = cache_dir()
    meta_path, bin_path = d / f"{key}.json", d / f"{key}.bin"
    if not meta_path.is_file():
        return None
    try:
        try:
            meta = json.loads(meta_path.read_text())
        except (ValueError, UnicodeError):
            meta = None
        if not isinstance(meta, dict) or meta.get("check") != _meta_digest(meta):
            cache_warning(f"{meta_path}: damaged cache file (its checksum does not match its content); rebuilding it")
            return None
        if meta.get("key") != key:
            return None
        for path, stat in meta["meshes"].items():
            st = os.stat(path)
            if [int(st.st_size), int(st.st_mtime_ns)] != stat:
                return None
        data = bin_path.read_bytes()
        if hashlib.sha256(data).hexdigest() != meta["sha256"]:
            cache_warning(f"{bin_path}: damaged cache file (its checksum does not match its content); rebuilding it")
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
    from ..fileio import TMP_MARK, remove_stale_temps

    tmp_bin = d / f".{key}.bin.{os.getpid()}-w{TMP_MARK}.bin"
    tmp_meta = d / f".{key}.json.{os.getpid()}-w{TMP_MARK}.json"
    try:
        d.mkdir(parents=True, exist_ok=True)
        remove_stale_temps(d)
        geom.saveToBinary(str(tmp_bin))
        meta["sha256"] = hashlib.sha256(tmp_bin.read_bytes()).hexdigest()
        meta["check"] = _meta_digest(meta)
        tmp_meta.write_text(json.dumps(meta))
        os.replace(tmp_bin, d / f"{key}.bin")  # the binary first: the sidecar makes the pair valid
        os.replace(tmp_meta, d / f"{key}.json")
    except (OSError, RuntimeError):
        for p in (tmp_bin, tmp_meta):
            try:
                p.unlink()
            except OSError:
                pass
