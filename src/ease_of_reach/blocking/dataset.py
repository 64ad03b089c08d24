"""The single-obstacle dataset of the paper's offline learning (Eq. 8), resumable, local or on Dask.

Sample ``i`` is one scene: the cup at the origin and one cube of side U(size_range) m whose centre is
at distance U(distance_range) m from the cup at a bearing U(-π, π), turned to face the cup (yaw =
bearing, so samples differ only by distance and size up to a rotation about the cup), redrawn while it
would overlap the cup. Its parameters are drawn from ``SeedSequence([seed, i])`` alone, so the dataset
does not depend on the number of workers, the engine (processes or Dask) or interruptions. The exact
engine runs every sample with the dataset's ``seed`` and the shared empty-scene map, and the sample
stores the blocking map ``B(p) = ERS(p, ∅) − ERS(p, {o})`` (Eq. 8).

On disk (``OUT/``):

* ``manifest.json``: the dataset's settings and the sorted list of finished sample indices, rewritten
  atomically after every sample;
* ``samples/sample-NNNNNN.npz``: one finished sample (``.npz`` without objects), written to a temporary
  name and renamed, so a file either is complete or does not exist.

A ``kill -9`` loses at most the samples in flight; ``resume`` recomputes only the missing ones (a sample
file whose index the manifest missed is validated and kept).

Lengths are metres, angles radians.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from ..errors import ErsError
from ..exact import ENGINE_VERSION, ExactOptions, empty_key
from ..grid import atomic_write_text

#: 2: samples also store the per-direction statuses (``status``, ``empty_status``); 1 did not.
DATASET_VERSION = 2
#: Versions :func:`read_manifest` accepts for reading (training); ``resume`` needs the current one.
READABLE_VERSIONS = (1, 2)
TARGET = {"position": [0.0, 0.0], "radius": 0.04, "height": 0.12}
TABLE_HEIGHT = 0.75


@dataclass(frozen=True)
class DatasetConfig:
    """What a dataset is: how many samples, how they are drawn and the exact engine's settings."""

    samples: int = 1300
    seed: int = 0
    cells: int = 20
    spacing: float = 0.1  # m
    size_range: tuple[float, float] = (0.10, 0.50)  # m, cube side
    distance_range: tuple[float, float] = (0.20, 0.75)  # m, cube centre to cup centre
    options: ExactOptions = field(default_factory=ExactOptions)

    def to_dict(self) -> dict:
        """JSON-able form (the manifest's ``config``)."""
        d = asdict(self)
        d["options"] = self.options.to_dict()
        d["size_range"] = list(self.size_range)
        d["distance_range"] = list(self.distance_range)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "DatasetConfig":
        """Inverse of :meth:`to_dict`."""
        d = dict(d)
        o = dict(d.pop("options"))
        o["home_ee_xyz"] = tuple(o["home_ee_xyz"])
        return cls(options=ExactOptions(**o), size_range=tuple(d.pop("size_range")),
                   distance_range=tuple(d.pop("distance_range")), **d)

    def base_scene(self):
        """The empty scene every sample adds its obstacle to."""
        from ..scene import scene_from_dict

        return scene_from_dict({"table": {"height": TABLE_HEIGHT}, "target": TARGET,
                                "grid": {"cells": self.cells, "spacing": self.spacing}})


@dataclass(frozen=True)
class SampleSpec:
    """One sample's obstacle: a cube of side ``size`` m at ``distance`` m and ``bearing`` rad from the cup."""

    index: int
    distance: float
    size: float
    bearing: float

    @property
    def position(self) -> tuple[float, float]:
        """Obstacle centre (x, y), world frame, m."""
        return (self.distance * float(np.cos(self.bearing)), self.distance * float(np.sin(self.bearing)))

    def obstacle(self) -> dict:
        """The scene entry of the cube (facing the cup)."""
        return {"shape": "box", "position": list(self.position), "size": [self.size] * 3, "yaw": self.bearing}


def draw_sample(config: DatasetConfig, index: int) -> SampleSpec:
    """Sample ``index``'s obstacle, from ``SeedSequence([seed, index])`` only; redrawn while it overlaps the cup."""
    from ..scene import penetration, scene_from_dict

    rng = np.random.default_rng(np.random.SeedSequence([int(config.seed) & 0xFFFFFFFF, int(index)]))
    target = scene_from_dict({"table": {"height": TABLE_HEIGHT}, "target": TARGET}).target
    from ..scene import BoxObstacle

    for _ in range(10_000):
        d = float(rng.uniform(*config.distance_range))
        s = float(rng.uniform(*config.size_range))
        b = float(rng.uniform(-np.pi, np.pi))
        spec = SampleSpec(index, d, s, b)
        box = BoxObstacle(**spec.obstacle())
        if penetration(box, target) <= 0.0:
            return spec
    raise ErsError(f"dataset: cannot place a cube in distance_range {config.distance_range} "
                   f"and size_range {config.size_range} without overlapping the cup")


# ---------------------------------------------------------------------------------------------------
# Computing one sample (runs in a worker: a local process or a Dask worker)
# ---------------------------------------------------------------------------------------------------

_WORKER_STATE: dict = {}


def _empty_for(config: DatasetConfig, cache_dir: str | None):
    key = (json.dumps(config.to_dict(), sort_keys=True), cache_dir)
    if _WORKER_STATE.get("empty_key") != key:
        from ..exact import empty_records

        recs, _ = empty_records(config.base_scene(), config.options, config.seed, workers=1, progress=False,
                                cache_dir=cache_dir)
        _WORKER_STATE["empty_key"] = key
        _WORKER_STATE["empty"] = recs
    return _WORKER_STATE["empty"]


def compute_sample(config_dict: dict, index: int, cache_dir: str | None = None) -> dict:
    """Compute sample ``index``: its obstacle and blocking map. Returns plain arrays and numbers."""
    from ..exact import OK, CellEvaluator, cell_tasks, shared_arm
    from ..grasps import N_DIRECTIONS
    from ..planning import set_ompl_log_level
    from ..scene import scene_from_dict

    set_ompl_log_level("none")
    config = DatasetConfig.from_dict(config_dict)
    t0 = time.perf_counter()
    spec = draw_sample(config, index)
    base = config.base_scene()
    scene = scene_from_dict({**base.to_dict(), "obstacles": [spec.obstacle()]})
    empty = _empty_for(config, cache_dir)
    n = config.cells
    empty_cdgt = np.zeros((n, n), dtype=np.int16)
    for (ix, iy), rows in empty.items():
        empty_cdgt[iy, ix] = sum(r.status == OK for r in rows)
    empty_status = np.full((n, n, N_DIRECTIONS), -1, dtype=np.int8)
    for (ix, iy), rows in empty.items():
        for r in rows:
            empty_status[iy, ix, r.direction] = r.status
    status = empty_status.copy()
    cdgt = empty_cdgt.copy()
    x, y = scene.grid_xy()
    ev = CellEvaluator(scene, config.options, arm=shared_arm())
    try:
        for ix, iy, xx, yy, seed, rows in cell_tasks(scene, config.options, x, y, config.seed, empty):
            recs = ev.recheck(ix, iy, ev.base_world(xx, yy), rows, seed)
            cdgt[iy, ix] = sum(r.status == OK for r in recs)
            for r in recs:
                status[iy, ix, r.direction] = r.status
    finally:
        ev.close()
    cmax = int(empty_cdgt.max())
    blocking = (empty_cdgt - cdgt).astype(float) / max(cmax, 1)
    return {
        "index": int(index), "distance": spec.distance, "size": spec.size, "bearing": spec.bearing,
        "position": np.array(spec.position), "x": x, "y": y, "cdgt": cdgt.astype(np.int16),
        "empty_cdgt": empty_cdgt, "cdgt_max_empty": cmax, "blocking": blocking,
        "status": status, "empty_status": empty_status,
        "seconds": time.perf_counter() - t0,
    }


# ---------------------------------------------------------------------------------------------------
# The dataset folder
# ---------------------------------------------------------------------------------------------------

def sample_path(out: Path, index: int) -> Path:
    """Where sample ``index`` lives."""
    return Path(out) / "samples" / f"sample-{index:06d}.npz"


def write_sample(out: Path, sample: dict) -> Path:
    """Write one sample atomically (temporary name in the same folder, then rename)."""
    path = sample_path(out, sample["index"])
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp.npz")
    arrays = {k: np.asarray(v) for k, v in sample.items()}
    with open(tmp, "wb") as f:
        np.savez(f, **arrays)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
    return path


def read_sample(path: Path) -> dict:
    """Read one sample file; a corrupt or foreign file gets an :class:`ErsError` naming it.

    ``status`` and ``empty_status`` ((n, n, 17) int8, indices into :data:`ease_of_reach.exact.STATUSES`,
    ``[iy, ix, direction]``) are ``None`` in samples of a version-1 dataset, which did not store them.
    """
    keys = ("index", "distance", "size", "bearing", "position", "x", "y", "cdgt", "empty_cdgt",
            "cdgt_max_empty", "blocking", "seconds")
    try:
        with np.load(path, allow_pickle=False) as z:
            missing = [k for k in keys if k not in z.files]
            if missing:
                raise ErsError(f"{path}: {missing[0]}: field required (not a dataset sample)")
            out = {k: z[k] for k in keys}
            for k in ("status", "empty_status"):
                out[k] = z[k] if k in z.files else None
    except ErsError:
        raise
    except Exception as e:  # zipfile.BadZipFile, ValueError, OSError, EOFError ...
        raise ErsError(f"{path}: not a readable sample file ({type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''})") from None
    for k in ("index", "distance", "size", "bearing", "cdgt_max_empty", "seconds"):
        out[k] = out[k].item()
    return out


def _manifest_path(out: Path) -> Path:
    return Path(out) / "manifest.json"


def _identity(config: DatasetConfig) -> dict:
    from ..arm.model import urdf_text

    return {
        "dataset_version": DATASET_VERSION,
        "engine_version": ENGINE_VERSION,
        "urdf_sha256": hashlib.sha256(urdf_text().encode()).hexdigest(),
        "empty_key": empty_key(config.base_scene(), config.options, config.seed),
        "config": config.to_dict(),
    }


def write_manifest(out: Path, config: DatasetConfig, done: set[int]) -> None:
    """Rewrite ``manifest.json`` atomically."""
    m = {**_identity(config), "done": sorted(int(i) for i in done)}
    atomic_write_text(_manifest_path(out), json.dumps(m, indent=1) + "\n")


def read_manifest(out: Path) -> dict:
    """The manifest of dataset ``out``; errors name the file and the field."""
    path = _manifest_path(out)
    if not path.is_file():
        raise ErsError(f"{path}: cannot read file: No such file (not a dataset folder)")
    try:
        m = json.loads(path.read_text())
    except ValueError as e:
        raise ErsError(f"{path}: not valid JSON: {e}") from None
    if not isinstance(m, dict):
        raise ErsError(f"{path}: <top level>: must be a mapping")
    for key in ("dataset_version", "config", "done"):
        if key not in m:
            raise ErsError(f"{path}: {key}: field required")
    if m["dataset_version"] not in READABLE_VERSIONS:
        raise ErsError(f"{path}: dataset_version: {m['dataset_version']} is not one of "
                       f"{', '.join(map(str, READABLE_VERSIONS))}")
    try:
        DatasetConfig.from_dict(m["config"])
    except (TypeError, KeyError, ValueError, AttributeError) as e:
        raise ErsError(f"{path}: config: {e}") from None
    if not isinstance(m["done"], list) or not all(type(i) is int and i >= 0 for i in m["done"]):
        raise ErsError(f"{path}: done: must be a list of sample indices")
    return m


def finished(out: Path, config: DatasetConfig) -> set[int]:
    """Indices of the valid finished samples in ``out`` (manifest entries and stray complete files)."""
    done = set()
    folder = Path(out) / "samples"
    if not folder.is_dir():
        return done
    for p in folder.glob("sample-*.npz"):
        try:
            i = int(p.stem.split("-")[1])
        except (IndexError, ValueError):
            continue
        if i >= config.samples:
            continue
        try:
            s = read_sample(p)
        except ErsError:
            p.unlink()  # cannot happen with atomic writes, but never keep a bad file
            continue
        if s["index"] == i:
            done.add(i)
    return done


def run_dataset(out: str | os.PathLike, config: DatasetConfig, workers: int | None = None,
                scheduler: str | None = None, resume: bool = False, progress: bool = True,
                cache_dir: str | None = None) -> dict:
    """Compute the missing samples of the dataset in ``out``; returns a summary.

    ``scheduler``: None (local processes), ``"local"`` (a Dask ``LocalCluster`` with ``workers``
    single-threaded worker processes) or a Dask scheduler address (``tcp://host:8786``).

    Everything that can fail fast (an existing dataset without ``resume``, other settings on
    ``resume``, a corrupt manifest, an unreachable scheduler) fails before anything is written.
    """
    out = Path(out)
    if _manifest_path(out).exists():
        if not resume:
            raise ErsError(f"{out}: already holds a dataset; pass --resume to continue it")
        m = read_manifest(out)
        mine = _identity(config)
        theirs = {k: v for k, v in m.items() if k != "done"}
        if theirs != mine:
            raise ErsError(f"{_manifest_path(out)}: {_difference(theirs, mine)}; "
                           "use the same options or another --out")
    elif out.exists() and any(out.iterdir()) and not resume:
        raise ErsError(f"{out}: exists and is not empty (and holds no dataset)")
    done = finished(out, config)
    todo = [i for i in range(config.samples) if i not in done]
    workers = workers or os.cpu_count() or 1
    with contextlib.ExitStack() as stack:
        client = None
        if todo and scheduler is not None:  # connect (or start the cluster) before writing anything
            client = stack.enter_context(_dask_client(scheduler, workers))
        out.mkdir(parents=True, exist_ok=True)
        _remove_stale_temporaries(out)
        write_manifest(out, config, done)
        t0 = time.perf_counter()
        n_new = 0
        if todo:
            # The empty-scene map once, before fanning out (every worker then reads it from the cache).
            from ..exact import empty_records

            empty_records(config.base_scene(), config.options, config.seed, workers=workers,
                          progress=progress, cache_dir=cache_dir)
            from tqdm import tqdm

            bar = tqdm(total=config.samples, initial=len(done), desc="samples", unit="sample",
                       file=sys.stderr, disable=not progress, dynamic_ncols=True, smoothing=0.05)
            cfg = config.to_dict()
            # closing(): an exception here (Ctrl-C, a failed write) stops the workers now, not when
            # the traceback is garbage collected
            try:
                with contextlib.closing(_execute(todo, cfg, workers, scheduler, cache_dir,
                                                 client=client)) as samples:
                    for sample in samples:
                        write_sample(out, sample)
                        done.add(sample["index"])
                        write_manifest(out, config, done)
                        n_new += 1
                        bar.update()
            finally:
                bar.close()
    return {"out": str(out), "samples": config.samples, "computed": n_new, "done": len(done),
            "seconds": time.perf_counter() - t0}


def _difference(theirs: dict, mine: dict) -> str:
    """The first setting in which a manifest (``theirs``) differs from this run (``mine``)."""
    def flat(d, prefix=""):
        out = {}
        for k, v in d.items():
            if isinstance(v, dict):
                out.update(flat(v, f"{prefix}{k}."))
            else:
                out[f"{prefix}{k}"] = v
        return out

    a, b = flat(theirs), flat(mine)
    for k in sorted(set(a) | set(b), key=lambda k: (k not in b or k not in a, k.startswith("empty_key"), k)):
        if a.get(k) != b.get(k):
            return (f"{k}: the dataset has {json.dumps(a.get(k))}, this run {json.dumps(b.get(k))} "
                    "(differs from this run's settings)")
    return "config: differs from this run's settings"


def _remove_stale_temporaries(out: Path) -> None:
    """Delete the temporary files of samples a killed run was writing (never complete samples)."""
    folder = Path(out) / "samples"
    if folder.is_dir():
        for p in folder.glob(".sample-*.tmp.npz"):
            try:
                p.unlink()
            except OSError:
                pass


#: What a local run that lost a worker process raises (the pool cannot continue).
_WORKER_DIED = ("dataset: a worker process died ({}); finished samples are kept, "
                "rerun with --resume to compute the rest")


def _execute(todo: list[int], cfg: dict, workers: int, scheduler: str | None, cache_dir: str | None,
             client=None):
    """Yield finished samples as they complete, on local processes or Dask (``client``: a connected
    Dask client to use instead of connecting to ``scheduler``)."""
    if not todo:
        return
    if scheduler is None and client is None:
        if workers <= 1:
            for i in todo:
                yield compute_sample(cfg, i, cache_dir)
            return
        import multiprocessing as mp
        from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
        from concurrent.futures.process import BrokenProcessPool

        from ..exact import die_with_parent

        pool = ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn"),
                                   initializer=die_with_parent)
        def submit(i):
            # a worker found dead while submitting is the same error as one found dead on a result
            try:
                return pool.submit(compute_sample, cfg, i, cache_dir)
            except BrokenProcessPool as e:
                raise ErsError(_WORKER_DIED.format(f"{e} Killed, or out of memory?")) from None

        try:
            pending = set()
            it = iter(todo)
            for i in it:  # keep a bounded number of samples in flight: at most what a kill loses
                pending.add(submit(i))
                if len(pending) >= 2 * workers:
                    break
            while pending:
                finished_, pending = wait(pending, return_when=FIRST_COMPLETED)
                for f in finished_:
                    try:
                        sample = f.result()
                    except BrokenProcessPool as e:
                        raise ErsError(_WORKER_DIED.format(f"{e} Killed, or out of memory?")) from None
                    yield sample
                    nxt = next(it, None)
                    if nxt is not None:
                        pending.add(submit(nxt))
        except BaseException:
            # Ctrl-C, a dead worker, or the caller stopped reading (an unwritable sample): drop the
            # queued samples and stop the running ones instead of waiting for them.
            _stop_pool(pool)
            raise
        pool.shutdown(wait=True)
        return
    yield from _execute_dask(todo, cfg, workers, scheduler, cache_dir, client=client)


def _stop_pool(pool) -> None:
    """Shut ``pool`` down without waiting for its queued or running tasks."""
    procs = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        try:
            p.terminate()
        except Exception:  # already gone
            pass
    for p in procs:
        try:
            p.join(timeout=5)
        except Exception:
            pass


#: Seconds to wait for a Dask scheduler before giving up on it.
SCHEDULER_TIMEOUT = 10


@contextlib.contextmanager
def _dask_client(scheduler: str, workers: int):
    """A Dask client of ``scheduler`` (``"local"``: a new ``LocalCluster`` of ``workers`` single-threaded
    processes), closed on exit; an unreachable scheduler is an :class:`ErsError` naming ``--scheduler``."""
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise ErsError("--scheduler: needs dask.distributed (pip install 'dask[distributed]')") from None
    cluster = None
    try:
        if scheduler == "local":
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                   dashboard_address=None, host="127.0.0.1")
            client = Client(cluster)
        else:
            try:
                client = Client(scheduler, timeout=SCHEDULER_TIMEOUT)
            except (OSError, TimeoutError, ValueError, TypeError) as e:
                msg = str(e).splitlines()[0] if str(e) else type(e).__name__
                raise ErsError(f"--scheduler: cannot reach {scheduler}: {msg}") from None
        with client:
            yield client
    finally:
        if cluster is not None:
            cluster.close()


def _execute_dask(todo, cfg, workers, scheduler, cache_dir, client=None):
    from concurrent.futures import CancelledError

    from distributed import KilledWorker, as_completed
    from distributed.comm.core import CommClosedError

    with contextlib.ExitStack() as stack:
        if client is None:
            client = stack.enter_context(_dask_client(scheduler, workers))
        futures = client.map(compute_sample, [cfg] * len(todo), todo, [cache_dir] * len(todo),
                             pure=False, key=[f"ers-sample-{i}" for i in todo])
        for fut in as_completed(futures):
            try:
                sample = fut.result()
            except KilledWorker as e:
                raise ErsError(f"dataset: task {fut.key} killed its Dask workers ({e}); finished "
                               "samples are kept, rerun with --resume to compute the rest") from None
            except (CommClosedError, CancelledError) as e:  # a lost scheduler
                raise ErsError(f"dataset: lost the Dask scheduler {scheduler} ({type(e).__name__}: {e}); "
                               "finished samples are kept, rerun with --resume") from None
            yield sample


def load_dataset(out: str | os.PathLike) -> tuple[DatasetConfig, list[dict]]:
    """The config and the finished samples of a dataset folder, sorted by index."""
    out = Path(out)
    m = read_manifest(out)
    config = DatasetConfig.from_dict(m["config"])
    samples = []
    for i in m["done"]:
        p = sample_path(out, int(i))
        if not p.is_file():
            raise ErsError(f"{_manifest_path(out)}: done: sample {i} is listed but {p} is missing")
        samples.append(read_sample(p))
    if not samples:
        raise ErsError(f"{_manifest_path(out)}: done: the dataset has no finished sample")
    return config, samples


def dataset_hash(samples: list[dict]) -> str:
    """A hash of the dataset's content (its samples' indices, obstacles and blocking maps)."""
    h = hashlib.sha256()
    for s in samples:
        h.update(np.array([s["index"], s["distance"], s["size"], s["bearing"]], dtype=float).tobytes())
        h.update(np.ascontiguousarray(s["cdgt"], dtype=np.int16).tobytes())
    return h.hexdigest()
