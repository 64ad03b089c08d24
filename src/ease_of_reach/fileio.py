"""Files, written so that a reader never sees half of one: the project's one atomic writer.

Every output of the package (maps, grasps, pictures, scenes, model files, cached empty maps, dataset
samples) is first written under a temporary name in its final folder, then renamed into place
(:func:`os.replace`, atomic on POSIX): an interrupted or failed write leaves the previous file, or
none, never a truncated one. :func:`atomic_paths` does this for several files at once (all renamed
only after every one was written), :func:`atomic_write_text` for one text.

Also here, because every layer needs them and none should import another for them: :func:`jsonable`
(numpy values to plain JSON) and :func:`read_json` (a JSON file, or one line naming what is wrong).

A leaf module: it imports nothing from the package but :mod:`ease_of_reach.errors`.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import tempfile
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from .errors import ErsError

__all__ = ["file_mode", "atomic_paths", "atomic_write_text", "jsonable", "read_json"]

#: Suffix of every temporary file this module makes (``.<name>.<random>.tmp<suffix>``): a folder can
#: be cleaned of stale temporaries by this pattern.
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
            fd, tmp = tempfile.mkstemp(dir=p.parent, prefix=f".{p.name}.", suffix=TMP_MARK + p.suffix)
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
