"""Files, written so that a reader never sees half of one: the project's one atomic writer.

Every output of the package (maps, grasps, pictures, scenes, model files, cached empty maps, dataset
samples) is first written under a temporary name in its final folder, then renamed into place
(:func:`os.replace`, atomic on POSIX): an interrupted or failed write leaves the previous file, or
none, never a truncated one. :func:`atomic_paths` does this for several files at once (all renamed
only after every one was written), :func:`atomic_write_text` for one text.

Cache files carry a checksum of their content, checked on read (:func:`save_checked_npz`,
:func:`load_checked_npz`, :func:`cache_warning`): a file garbled on disk is rebuilt, with a one-line
warning, instead of feeding wrong numbers (or bad offsets) to the engine.

Also here, because every layer needs them and none should import another for them: :func:`jsonable`
(numpy values to plain JSON) and :func:`read_json` (a JSON file, or one line naming what is wrong).

A leaf module: it imports nothing from the package but :mod:`ease_of_reach.errors`.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import sys
import tempfile
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from .errors import ErsError

__all__ = ["file_mode", "atomic_paths", "atomic_write_text", "jsonable", "read_json", "default_cache_dir", "array_digest",
           "save_checked_npz", "load_checked_npz", "cache_warning", "CHECKSUM_FIELD", "remove_stale_temps"]

#: Suffix of every temporary file this module makes (``.<name>.<pid>-<random>.tmp<suffix>``): a folder
#: can be cleaned of stale temporaries by this pattern (:func:`remove_stale_temps`).
TMP_MARK = ".tmp"


def file_mode() -> int:
    """The mode a plain ``open(path, "w")`` would give a new file under the current umask."""
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


@contextlib.contextmanager
def atomic_paths(*paths: str | os.PathLike, fsync: bool = False) -> Iterator[list[Path]]:
    """Temporary paths, one per ``paths``, each in its final folder; renamed onto ``paths`` when the
    ``with`` block ends without an exception, all removed when it raises.

    A temporary path keeps its final suffix (``.png``, ``.npz``: writers that append one do not add a
    second), and the usual file mode (``mkstemp`` alone would make it 0600). ``fsync=True`` flushes
    each file to disk before the renames (for long jobs whose files must survive a power cut).
    """
    finals = [Path(p) for p in paths]
    temps: list[Path] = []
    try:
        for p in finals:
            p.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(dir=p.parent, prefix=f".{p.name}.{os.getpid()}-", suffix=TMP_MARK + p.suffix)
            os.close(fd)
            temps.append(Path(tmp))
        yield list(temps)
        mode = file_mode()
        for tmp in temps:
            os.chmod(tmp, mode)
            if fsync:
                fd = os.open(tmp, os.O_RDONLY)
                try:
                    os.fsync(fd)
                finally:
                    os.close(fd)
        for tmp, final in zip(temps, finals):
            os.replace(tmp, final)
    finally:
        for tmp in temps:
            with contextlib.suppress(OSError):
                tmp.unlink()


def atomic_write_text(path: str | os.PathLike, text: str, fsync: bool = False) -> None:
    """Write ``text`` (UTF-8) to ``path`` through a temporary file in the same folder and a rename."""
    with atomic_paths(path, fsync=fsync) as (tmp,):
        tmp.write_text(text, encoding="utf-8")


def jsonable(v: Any) -> Any:
    """Plain JSON values: numpy scalars and arrays to Python, non-finite floats to None, paths to str."""
    if isinstance(v, dict):
        return {str(k): jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [jsonable(x) for x in v]
    if isinstance(v, np.ndarray):
        return jsonable(v.tolist())
    if isinstance(v, (np.bool_, bool)):
        return bool(v)
    if isinstance(v, (np.integer, int)):
        return int(v)
    if isinstance(v, (np.floating, float)):
        f = float(v)
        return f if math.isfinite(f) else None
    if isinstance(v, os.PathLike):
        return os.fspath(v)
    return v


def read_json(path: str | os.PathLike) -> Any:
    """The parsed JSON of ``path``; an unreadable or invalid file is a one-line :class:`ErsError`."""
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise ErsError(f"{path}: cannot read file: No such file") from None
    except (OSError, UnicodeDecodeError) as e:
        raise ErsError(f"{path}: cannot read file: {type(e).__name__}: {' '.join(str(e).split())}") from None
    try:
        return json.loads(text)
    except ValueError as e:
        raise ErsError(f"{path}: not valid JSON: {' '.join(str(e).split())}") from None
    except RecursionError:
        raise ErsError(f"{path}: not valid JSON: nested too deeply") from None


def default_cache_dir() -> Path:
    """Where the package keeps what it computes once (empty-scene maps, hulls, meshes' pieces):
    ``$ERS_CACHE_DIR`` or ``~/.cache/ease_of_reach``."""
    env = os.environ.get("ERS_CACHE_DIR")
    return Path(env) if env else Path.home() / ".cache" / "ease_of_reach"


#: The member of a cache ``.npz`` that holds :func:`array_digest` of all the others.
CHECKSUM_FIELD = "content_sha256"

_warned: set[str] = set()


def cache_warning(message: str) -> None:
    """One line ``ers: warning: {message}`` on stderr, once per process per message (a worker process
    that reloads the same file says it once)."""
    message = " ".join(str(message).split())
    if message in _warned:
        return
    _warned.add(message)
    print(f"ers: warning: {message}", file=sys.stderr)


def array_digest(arrays: dict) -> str:
    """SHA-256 (hex) of named arrays: each name, dtype, shape and bytes, in name order."""
    h = hashlib.sha256()
    for name in sorted(arrays):
        if name == CHECKSUM_FIELD:
            continue
        a = np.ascontiguousarray(arrays[name])
        h.update(f"{name}|{a.dtype.str}|{a.shape}|".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def save_checked_npz(path: str | os.PathLike, compressed: bool = True, **arrays) -> None:
    """Write ``arrays`` as ``.npz`` (no objects) with :data:`CHECKSUM_FIELD`, their
    :func:`array_digest`, atomically. An unwritable folder raises :class:`OSError` (the caller decides)."""
    arrays = {k: np.asarray(v) for k, v in arrays.items()}
    arrays[CHECKSUM_FIELD] = np.array(array_digest(arrays))
    with atomic_paths(path) as (tmp,):
        (np.savez_compressed if compressed else np.savez)(tmp, **arrays)


def load_checked_npz(path: str | os.PathLike, legacy_ok: bool = True) -> dict | None:
    """The arrays of a cache ``.npz`` written by :func:`save_checked_npz`, or None: missing (silently),
    unreadable or failing its checksum (a one-line warning: the caller rebuilds it). A file without the
    checksum (an earlier cache format) is accepted only when ``legacy_ok`` and its zip CRC-32s hold."""
    import zipfile
    import zlib

    path = Path(path)
    if not path.is_file():
        return None
    try:
        with np.load(path, allow_pickle=False) as z:
            if not isinstance(z, np.lib.npyio.NpzFile):
                raise ValueError("not an .npz archive")
            arrays = {k: np.array(z[k]) for k in z.files}
        if CHECKSUM_FIELD in arrays:
            if str(arrays[CHECKSUM_FIELD]) == array_digest(arrays):
                arrays.pop(CHECKSUM_FIELD)
                return arrays
            reason = "its checksum does not match its content"
        elif legacy_ok:
            with zipfile.ZipFile(path) as zf:
                if zf.testzip() is None:
                    return arrays
            reason = "a CRC-32 does not match its content"
        else:
            reason = "it has no checksum"
    except (OSError, KeyError, ValueError, TypeError, EOFError, zipfile.BadZipFile, zlib.error, UnicodeError) as exc:
        kind = "zlib.error" if isinstance(exc, zlib.error) else type(exc).__name__
        reason = f"unreadable ({kind}: {exc})"
    cache_warning(f"{path}: damaged cache file ({reason}); rebuilding it")
    return None


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # e.g. another user's process
        return True
    return True


def remove_stale_temps(folder: str | os.PathLike, names: tuple[str, ...] = (), grace_s: float = 60.0) -> int:
    """Remove this module's temporaries (``.<name>.<pid>-<random>.tmp<suffix>``) in ``folder`` that a
    killed process left (``kill -9``, a power cut): those whose process is gone (or unnamed: an older
    version's) and that are older than ``grace_s`` seconds (a shared folder's other host may still be
    writing its own), and any older than a day. ``names``: only the temporaries of these final file names. Returns how many were removed."""
    import re
    import time

    folder = Path(folder)
    n, now = 0, time.time()
    try:
        entries = list(folder.iterdir())
    except OSError:
        return 0
    for p in entries:
        name = p.name
        if not (name.startswith(".") and TMP_MARK in name):
            continue
        m = re.match(r"^\.(.+)\.(?:(\d+)-)?[A-Za-z0-9_]+\.tmp", name)
        if m is None or (names and m.group(1) not in names):
            continue
        try:
            age = now - p.stat().st_mtime
            gone = m.group(2) is None or not _pid_alive(int(m.group(2)))  # no pid: an older version's
            if p.is_file() and ((age > grace_s and gone) or age > 86400.0):
                p.unlink()
                n += 1
        except OSError:
            pass
    return n
