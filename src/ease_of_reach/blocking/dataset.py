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

The samples run on the exact engine's executor (:func:`ease_of_reach.exact.open_executor`: local
processes or Dask); a worker reads the empty-scene map once (:func:`sample_context`) and evaluates a
sample's cells itself (:func:`ease_of_reach.exact.scene_records`).

A ``kill -9`` loses at most the samples in flight; ``resume`` recomputes only the missing ones (a sample
file whose index the manifest missed is validated and kept).

Lengths are metres, angles radians.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from ..errors import ErsError
from ..exact import ENGINE_VERSION, OK, ExactOptions, Executor, Progress, Work, WorkerLost, empty_key, open_executor
from ..fileio import TMP_MARK, atomic_paths, atomic_write_text
from .training_scene import training_scene_dict

#: 2: samples also store the per-direction statuses (``status``, ``empty_status``); 1 did not.
DATASET_VERSION = 2
#: Versions :func:`read_manifest` accepts for reading (training); ``resume`` needs the current one.
READABLE_VERSIONS = (1, 2)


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
    arm: str | None = None  # a shipped arm's name or an arm file (absolute path); None: the default arm
    # the cup the samples stand around, a scene's ``target`` entry (m): None, the training cup
    # (training_scene.TARGET); a narrower one for a hand that cup does not fit (training_scene.narrower_cup)
    target: dict | None = None

    def to_dict(self) -> dict:
        """JSON-able form (the manifest's ``config``; ``arm`` and ``target`` only when set)."""
        d = asdict(self)
        for k in ("arm", "target"):
            if d[k] is None:
                del d[k]
        d["options"] = self.options.to_dict()
        d["size_range"] = list(self.size_range)
        d["distance_range"] = list(self.distance_range)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "DatasetConfig":
        """Inverse of :meth:`to_dict`."""
        d = dict(d)
        return cls(options=ExactOptions.from_dict(d.pop("options")), size_range=tuple(d.pop("size_range")),
                   distance_range=tuple(d.pop("distance_range")), **d)

    def base_scene(self):
        """The empty scene every sample adds its obstacle to (:mod:`~ease_of_reach.blocking.training_scene`)."""
        from ..scene import scene_from_dict

        return scene_from_dict(training_scene_dict(cells=self.cells, spacing=self.spacing, arm=self.arm,
                                                   target=self.target))

    def arm_name(self) -> str:
        """The name of the dataset's arm (from its arm file)."""
        from ..arm.catalog import describe_arm

        return describe_arm(self.arm).name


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
    from ..scene import BoxObstacle, penetration, scene_from_dict

    rng = np.random.default_rng(np.random.SeedSequence([int(config.seed) & 0xFFFFFFFF, int(index)]))
    target = scene_from_dict(training_scene_dict()).target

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

@dataclass(frozen=True)
class SampleContext:
    """What the samples of a dataset share in a worker: its settings and the empty scene's records."""

    config: DatasetConfig
    empty: dict  # {(ix, iy): the 17 records of the cell in the empty scene}


def sample_context(config_dict: dict, cache_dir: str | None = None) -> SampleContext:
    """The context of a dataset's samples (the empty map read from the cache, or computed, once per
    worker): the ``setup`` of :func:`sample_work`."""
    from ..exact import empty_records

    config = DatasetConfig.from_dict(config_dict)
    empty, _ = empty_records(config.base_scene(), config.options, config.seed, workers=1, progress=False,
                             cache_dir=cache_dir)
    return SampleContext(config, empty)


def _status_array(recs: dict, n: int) -> np.ndarray:
    """(n, n, 17) int8 statuses ``[iy, ix, direction]`` of records {(ix, iy): records} (-1: none)."""
    from ..grasps import N_DIRECTIONS

    out = np.full((n, n, N_DIRECTIONS), -1, dtype=np.int8)
    for (ix, iy), rows in recs.items():
        for r in rows:
            out[iy, ix, r.direction] = r.status
    return out


def compute_sample(context: SampleContext, index: int) -> dict:
    """Compute sample ``index``: its obstacle and blocking map. Returns plain arrays and numbers."""
    from ..exact import scene_records
    from ..scene import scene_from_dict

    config = context.config
    t0 = time.perf_counter()
    spec = draw_sample(config, index)
    scene = scene_from_dict({**config.base_scene().to_dict(), "obstacles": [spec.obstacle()]})
    recs = scene_records(scene, config.options, config.seed, context.empty, Executor())  # in this worker
    empty_status = _status_array(context.empty, config.cells)
    status = _status_array(recs, config.cells)
    empty_cdgt = (empty_status == OK).sum(axis=2).astype(np.int16)
    cdgt = (status == OK).sum(axis=2).astype(np.int16)
    cmax = int(empty_cdgt.max())
    blocking = (empty_cdgt - cdgt).astype(float) / max(cmax, 1)
    x, y = scene.grid_xy()
    return {
        "index": int(index), "distance": spec.distance, "size": spec.size, "bearing": spec.bearing,
        "position": np.array(spec.position), "x": x, "y": y, "cdgt": cdgt,
        "empty_cdgt": empty_cdgt, "cdgt_max_empty": cmax, "blocking": blocking,
        "status": status, "empty_status": empty_status,
        "seconds": time.perf_counter() - t0,
    }


def sample_work(config: DatasetConfig, cache_dir: str | None = None) -> Work:
    """The :class:`~ease_of_reach.exact.executor.Work` of computing samples (tasks: their indices)."""
    return Work(sample_context, (config.to_dict(), cache_dir), compute_sample)


# ---------------------------------------------------------------------------------------------------
# The dataset folder
# ---------------------------------------------------------------------------------------------------

def sample_path(out: Path, index: int) -> Path:
    """Where sample ``index`` lives."""
    return Path(out) / "samples" / f"sample-{index:06d}.npz"


def write_sample(out: Path, sample: dict) -> Path:
    """Write one sample atomically (temporary name in the same folder, then rename)."""
    path = sample_path(out, sample["index"])
    arrays = {k: np.asarray(v) for k, v in sample.items()}
    with atomic_paths(path, fsync=True) as (tmp,):
        np.savez(tmp, **arrays)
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


def manifest_path(out: Path) -> Path:
    """Where the manifest of dataset ``out`` lives."""
    return Path(out) / "manifest.json"


def _identity(config: DatasetConfig) -> dict:
    from ..arm.catalog import describe_arm

    return {
        "dataset_version": DATASET_VERSION,
        "engine_version": ENGINE_VERSION,
        "urdf_sha256": describe_arm(config.arm).urdf_sha256,
        "empty_key": empty_key(config.base_scene(), config.options, config.seed),
        "config": config.to_dict(),
    }


def write_manifest(out: Path, config: DatasetConfig, done: set[int]) -> None:
    """Rewrite ``manifest.json`` atomically."""
    m = {**_identity(config), "done": sorted(int(i) for i in done)}
    atomic_write_text(manifest_path(out), json.dumps(m, indent=1) + "\n")


def read_manifest(out: Path) -> dict:
    """The manifest of dataset ``out``; errors name the file and the field."""
    path = manifest_path(out)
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
    if manifest_path(out).exists():
        if not resume:
            raise ErsError(f"{out}: already holds a dataset; pass --resume to continue it")
        m = read_manifest(out)
        mine = _identity(config)
        theirs = {k: v for k, v in m.items() if k != "done"}
        if theirs != mine:
            raise ErsError(f"{manifest_path(out)}: {_difference(theirs, mine)}; "
                           "use the same options or another --out")
    elif out.exists() and any(out.iterdir()) and not resume:
        raise ErsError(f"{out}: exists and is not empty (and holds no dataset)")
    done = finished(out, config)
    todo = [i for i in range(config.samples) if i not in done]
    workers = workers or os.cpu_count() or 1
    from ..exact import empty_records

    with contextlib.ExitStack() as stack:
        # connect (or start the cluster) before writing anything
        executor = stack.enter_context(open_executor(scheduler, workers)) if todo else None
        out.mkdir(parents=True, exist_ok=True)
        _remove_stale_temporaries(out)
        write_manifest(out, config, done)
        t0 = time.perf_counter()
        n_new = 0
        if todo:
            # The empty-scene map once, on local processes, before fanning out (every worker then
            # reads it from the cache).
            local = executor if executor.client is None else stack.enter_context(Executor(workers))
            empty_records(config.base_scene(), config.options, config.seed, progress=progress,
                          cache_dir=cache_dir, executor=local)
            bar = Progress("samples", unit="sample", total=config.samples, initial=len(done), leave=True,
                           smoothing=0.05) if progress else None
            samples = executor.imap(sample_work(config, cache_dir), todo, bar, keys=[f"ers-sample-{i}" for i in todo])
            # closing(): an exception here (Ctrl-C, a failed write) stops the workers now, not when
            # the generator is garbage collected
            try:
                with contextlib.closing(samples):
                    for _, sample in samples:
                        write_sample(out, sample)
                        done.add(sample["index"])
                        write_manifest(out, config, done)
                        n_new += 1
            except WorkerLost as e:
                raise ErsError(f"dataset: {e}; finished samples are kept, rerun with --resume to compute "
                               "the rest") from None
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
        for p in folder.glob(f".sample-*{TMP_MARK}.npz"):  # fileio's .<name>.<random>.tmp<suffix>
            try:
                p.unlink()
            except OSError:
                pass


def load_dataset(out: str | os.PathLike) -> tuple[DatasetConfig, list[dict]]:
    """The config and the finished samples of a dataset folder, sorted by index."""
    out = Path(out)
    m = read_manifest(out)
    config = DatasetConfig.from_dict(m["config"])
    samples = []
    for i in m["done"]:
        p = sample_path(out, int(i))
        if not p.is_file():
            raise ErsError(f"{manifest_path(out)}: done: sample {i} is listed but {p} is missing")
        samples.append(read_sample(p))
    if not samples:
        raise ErsError(f"{manifest_path(out)}: done: the dataset has no finished sample")
    return config, samples


def dataset_hash(samples: list[dict]) -> str:
    """A hash of the dataset's content (its samples' indices, obstacles and blocking maps)."""
    h = hashlib.sha256()
    for s in samples:
        h.update(np.array([s["index"], s["distance"], s["size"], s["bearing"]], dtype=float).tobytes())
        h.update(np.ascontiguousarray(s["cdgt"], dtype=np.int16).tobytes())
    return h.hexdigest()
