"""The process's caches in one registry: what is kept, under which key, how much, evicted how.

Every value the package computes once and reads again within a process is kept in one of two
bounded forms, both registered here, so that :func:`describe` lists them all and :func:`clear_all`
empties them all (a long-running robot process, a test that wants a cold start):

- :func:`cached`, a function's results by its arguments: :func:`functools.lru_cache` (its speed
  matters in the engine's inner loops), with a name, a bound and a sentence of what it keeps.
- :class:`Memo`, an object's cache in named kinds, each bounded by a count of entries and, where its
  values are large, by their bytes (``max_bytes``); an estimator's prepared scenes and obstacles'
  terms, the body check's obstacles, the engine's IK of a cell's columns. The least recently used
  entry of a kind goes first.

What is not here is not a cache: a derived attribute of an immutable object
(:func:`functools.cached_property`) lives and dies with the object; the exact engine's empty maps
between processes are files (:mod:`ease_of_reach.exact.cache`).
"""

from __future__ import annotations

import functools
import threading
import weakref
from collections import OrderedDict
from typing import Any, Callable

_MISSING = object()

#: Every :func:`cached` function: name -> (the cached function, what it keeps).
_FUNCTIONS: dict[str, tuple[Callable, str]] = {}

#: Every live :class:`Memo` (they die with their owners).
_MEMOS: "weakref.WeakSet[Memo]" = weakref.WeakSet()


def cached(name: str, maxsize: int, what: str) -> Callable[[Callable], Callable]:
    """Keep ``fn``'s last ``maxsize`` results by its (hashable) arguments, registered as ``name``.

    ``what``: one sentence, what a result is and its size, which :func:`describe` prints.
    """
    if name in _FUNCTIONS:
        raise ValueError(f"a cache named {name!r} is already registered")
    if maxsize <= 0:
        raise ValueError(f"cache {name!r}: maxsize must be positive (every cache here is bounded)")

    def wrap(fn: Callable) -> Callable:
        kept = functools.lru_cache(maxsize=maxsize)(fn)
        _FUNCTIONS[name] = (kept, what)
        return kept

    return wrap


def nbytes(value: Any) -> int:
    """The bytes of the NumPy arrays in ``value`` (through tuples, lists, dicts and objects' ``__dict__``
    one level deep), the measure :class:`Memo`'s ``max_bytes`` bounds; other objects count 0."""
    nb = getattr(value, "nbytes", None)
    if isinstance(nb, int):
        return nb
    if isinstance(value, (tuple, list)):
        return sum(nbytes(v) for v in value)
    if isinstance(value, dict):
        return sum(nbytes(v) for v in value.values())
    return 0


class Memo:
    """One object's cache: what it computed once and reads again, in named kinds, each bounded.

    ``bounds``: the most entries each kind keeps (``{"prepared": 64, ...}``); a new entry beyond that
    evicts the least recently used one of its kind. ``max_bytes``: for the kinds named, also the most
    bytes of arrays (:func:`nbytes`) the kind keeps. A key must be hashable (an entry whose key is
    not, e.g. a point cloud's arrays, is computed and not kept). One lock guards the tables (the
    viewer's threads); a value is computed outside it, so two threads may both compute one, and
    either result is kept (they are the same numbers). ``name`` is what :func:`describe` calls it.
    """

    def __init__(self, bounds: dict[str, int], max_bytes: dict[str, int] | None = None, name: str = "memo"):
        self.bounds = {k: int(v) for k, v in bounds.items()}
        self.max_bytes = {k: int(v) for k, v in (max_bytes or {}).items()}
        unknown = set(self.max_bytes) - set(self.bounds)
        if unknown:
            raise ValueError(f"max_bytes names kinds without a bound: {sorted(unknown)}")
        self.name = name
        self._tables: dict[str, OrderedDict] = {k: OrderedDict() for k in self.bounds}
        self._bytes = {k: 0 for k in self.bounds}
        self._sizes: dict[str, dict] = {k: {} for k in self.max_bytes}
        self._lock = threading.Lock()
        _MEMOS.add(self)

    def peek(self, kind: str, key, default=None):
        """The entry of ``key`` in ``kind`` (now the most recently used), else ``default``."""
        try:
            hash(key)
        except TypeError:
            return default
        with self._lock:
            table = self._tables[kind]
            got = table.get(key, _MISSING)
            if got is _MISSING:
                return default
            table.move_to_end(key)
            return got

    def put(self, kind: str, key, value) -> None:
        """Keep ``value`` under ``key`` in ``kind`` (nothing for an unhashable key), evicting beyond the bounds."""
        try:
            hash(key)
        except TypeError:
            return
        with self._lock:
            table = self._tables[kind]
            sizes = self._sizes.get(kind)
            if sizes is not None:
                size = nbytes(value)
                self._bytes[kind] += size - sizes.get(key, 0)
                sizes[key] = size
            table[key] = value
            table.move_to_end(key)
            cap = self.max_bytes.get(kind)
            while len(table) > self.bounds[kind] or (cap is not None and self._bytes[kind] > cap and len(table) > 1):
                old, _ = table.popitem(last=False)
                if sizes is not None:
                    self._bytes[kind] -= sizes.pop(old)

    def get(self, kind: str, key, compute: Callable[[], Any]):
        """The entry of ``key`` in ``kind``, computed by ``compute()`` and kept when missing."""
        got = self.peek(kind, key, _MISSING)
        if got is _MISSING:
            got = compute()
            self.put(kind, key, got)
        return got

    def size(self, kind: str) -> int:
        """How many entries ``kind`` holds."""
        with self._lock:
            return len(self._tables[kind])

    def bytes_held(self, kind: str) -> int:
        """The bytes of arrays ``kind`` holds (counted only for the kinds with ``max_bytes``, else 0)."""
        with self._lock:
            return self._bytes[kind]

    def clear(self) -> None:
        """Forget everything."""
        with self._lock:
            for kind, table in self._tables.items():
                table.clear()
                self._bytes[kind] = 0
                if kind in self._sizes:
                    self._sizes[kind].clear()

    def __getstate__(self) -> dict:
        # a copy (pickle for the engine's worker processes, deepcopy) starts empty, with its own lock
        return {"bounds": self.bounds, "max_bytes": self.max_bytes, "name": self.name}

    def __setstate__(self, state: dict) -> None:
        self.__init__(state["bounds"], state.get("max_bytes"), state.get("name", "memo"))


def describe() -> list[dict]:
    """Every cache of this process: ``{"name", "kind", "entries", "bound", "bytes", "max_bytes", "what"}``,
    the functions' first (``kind`` None), then each live :class:`Memo`'s kinds."""
    rows = []
    for name, (fn, what) in sorted(_FUNCTIONS.items()):
        info = fn.cache_info()
        rows.append({"name": name, "kind": None, "entries": info.currsize, "bound": info.maxsize,
                     "bytes": None, "max_bytes": None, "what": what})
    for memo in list(_MEMOS):
        for kind, bound in memo.bounds.items():
            rows.append({"name": memo.name, "kind": kind, "entries": memo.size(kind), "bound": bound,
                         "bytes": memo.bytes_held(kind) if kind in memo.max_bytes else None,
                         "max_bytes": memo.max_bytes.get(kind), "what": ""})
    return rows


def clear_all() -> None:
    """Empty every cache of this process (the files on disk stay)."""
    for fn, _ in _FUNCTIONS.values():
        fn.cache_clear()
    for memo in list(_MEMOS):
        memo.clear()
