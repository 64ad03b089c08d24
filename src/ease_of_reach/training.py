"""The offline learning the CLI runs: ``train`` (dataset → model file) and ``plot_model`` (its figures).

Above :mod:`ease_of_reach.blocking` (it ties the dataset, the fits and both models together) and
:mod:`ease_of_reach.estimate` (``plot_model`` reads a model file of either kind). Both print
nothing; they return what they did.
"""

from __future__ import annotations

import csv
import io
import time
from pathlib import Path

import numpy as np

from .blocking.dataset import manifest_path, dataset_hash, load_dataset, read_manifest
from .blocking.directional import DirectionalModel
from .blocking.training_scene import training_scene_dict
from .blocking.fit import TABLE_COLUMNS, fit_dataset
from .blocking.loess import LOESS_PACKAGE
from .blocking.model import CENTRES, DEFAULT_SPAN, BlockingModel
from .arm.catalog import describe_arm
from .errors import ErsError
from .fileio import atomic_write_text


def arm_base_ring(arm: str | None) -> dict:
    """The arm's base ring (:func:`~ease_of_reach.blocking.footprint.base_ring_of`) for a model's provenance."""
    from .arm.model import load_arm
    from .blocking.footprint import base_ring_of

    return base_ring_of(load_arm(arm))


def _hand_opening(arm: str | None) -> float | None:
    """The arm's open hand (:func:`~ease_of_reach.arm.opening.hand_opening`, m; None: not known) for a
    model's provenance: an estimate refuses a target wider than it without loading the arm."""
    from .arm.opening import hand_opening

    o = hand_opening(arm)
    return None if o is None else round(o, 6)


def add_base_ring(model_path) -> dict:
    """Write the arm's base ring into an existing model file's provenance (``arm.base_ring``; the learned
    terms are untouched): for models trained before the rule existed. Returns the ring."""
    import json

    from .fileio import atomic_write_text

    p = Path(model_path)
    text = p.read_text()
    data = json.loads(text)
    arm = data.setdefault("provenance", {}).setdefault("arm", {})
    ring = arm_base_ring(arm.get("name"))
    arm["base_ring"] = ring
    atomic_write_text(p, json.dumps(data, indent=1 if text.startswith("{\n") else None) + "\n")  # the file's own layout
    return ring


def samples_csv_path(model_path) -> Path:
    """Where ``train`` writes the per-sample fits next to the model: ``<stem>-samples.csv``."""
    p = Path(model_path)
    return p.with_name(f"{p.stem}-samples.csv")


def write_samples_csv(path, table: dict) -> Path:
    """One row per sample: the columns of :data:`TABLE_COLUMNS` (m, rad; full float precision)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(TABLE_COLUMNS)
    for row in zip(*(table[k] for k in TABLE_COLUMNS)):
        w.writerow([int(row[0])] + [repr(float(v)) for v in row[1:]])
    atomic_write_text(path, buf.getvalue())
    return Path(path)


def _loess_version() -> str:
    try:
        from importlib.metadata import version

        return version(LOESS_PACKAGE)
    except Exception:  # pragma: no cover - metadata missing
        return "unknown"


#: What ``ers train --kind`` can learn: the grasp re-check's model (default) or the paper's Eq. 4.
KINDS = ("recheck", "eq4")
#: ``--kind`` words that name a kind by its former name.
KIND_ALIASES = {"directional": "recheck"}

#: Points each local fit of Eq. 4's LOESS (degree 2) needs: a dataset needs this many / span samples.
LOESS_MIN_POINTS = 3 * 3


def min_samples(kind: str = "recheck", span: float = DEFAULT_SPAN) -> int:
    """The fewest samples a ``kind`` model is trained on: the per-direction model 2 (its tables span the
    samples' distances and sizes); Eq. 4 as many as its LOESS with ``span`` needs
    (:data:`LOESS_MIN_POINTS` / span: 90 at the default span 0.1)."""
    if kind != "eq4":
        return 2
    n = max(1, int(LOESS_MIN_POINTS / float(span)) - 1)
    while n * float(span) < LOESS_MIN_POINTS:
        n += 1
    return n


def fine_map_scene(model, geometry):
    """The empty scene whose exact map is a per-direction ``model``'s fine map, for its training
    ``geometry`` (:func:`~ease_of_reach.estimate.own_fine_empty`'s, so that computing it here fills the
    cache that function reads: the fine grid's quadrant where the scene turns alike), the engine options
    it is computed with, and whether it is the quadrant."""
    from .estimate import fine_map_scene_for
    from .exact.empty import empty_scene_for
    from .exact.records import ExactOptions

    e = model.empty
    empty_scene = empty_scene_for(geometry, len(e.dx), round(float(e.dx[1] - e.dx[0]), 12))
    fine, turned = fine_map_scene_for(empty_scene, np.asarray(e.ok))  # its quadrant where the scene turns alike
    return fine, ExactOptions(**{k: float(v) for k, v in model.options.items()}), turned


def train(dataset_dir, out_path, span: float = DEFAULT_SPAN, centre: str = "obstacle", grid_points: int = 24,
          kind: str = "recheck", arm: str | None = None, fine: bool | str = True, workers: int | None = None,
          progress: bool = False, log=None) -> dict:
    """Fit every sample of the dataset, learn the blocking model and save it (JSON) with provenance.

    ``kind="recheck"`` (default; ``"directional"``, its former name, too): the grasp re-check's model of
    :mod:`~ease_of_reach.blocking.directional` (needs a dataset with per-direction statuses, version
    2); ``"eq4"``: the paper's sum of Gaussians (:class:`BlockingModel`). Both write the same
    per-sample CSV of the paper's Gaussian fits.

    Also writes ``<stem>-samples.csv`` beside the model (see :func:`samples_csv_path`). The model is
    trained on the ``centre``-centred fits (``"obstacle"``, our choice, or ``"cup"``, Eq. 5 as
    written); samples with an all-zero map (A = 0) have no defined σ and are left out of the σ surface.
    Returns a summary dict (paths, counts, the centre comparison, timings). ``arm`` (a name or arm
    file): an :class:`ErsError` unless the dataset was computed for it; the model is for the dataset's arm.
    ``fine`` (a per-direction model): also compute the training geometry's exact empty map on cells
    :data:`~ease_of_reach.blocking.directional.FINE_RATIO` times finer, which the model is read with
    between its cells (:func:`~ease_of_reach.estimate.add_fine_empty`; computed on ``workers`` local
    processes, default all cores: 1.5 to 21 minutes on two cores for the default 20 x 20 dataset grid,
    the longer for an arm that reaches the cup from more bases, then cached); where the engine's map is
    not the dataset's on its cells (another seed or planner budget), or where the dataset's cup is not the
    training cup (its config's ``target``: no estimate reads that fine map), the model is saved without
    it and the summary's ``notes`` say so. ``fine="lazy"``: none computed now; the model's provenance says
    ``"fine_map": "lazy"``, and its estimates compute the training geometry's fine cells where a placement
    reads them (as for any other target: :func:`~ease_of_reach.estimate.with_own_empty`). ``log``: called with one line (str) as each step longer than a few
    seconds starts; ``progress``: a bar on stderr for the fine map. A dataset of fewer than
    :func:`min_samples` samples is an :class:`ErsError` that says the minimum.
    """
    say = log if log is not None else (lambda line: None)
    kind = KIND_ALIASES.get(kind, kind)
    if kind not in KINDS:
        raise ErsError(f"--kind: {kind!r} is not one of {', '.join(KINDS)}")
    if centre not in CENTRES:
        raise ErsError(f"--centre: {centre!r} is not one of {', '.join(CENTRES)}")
    if kind == "recheck" and centre != "obstacle":
        raise ErsError("--centre: the grasp re-check's model centres its Gaussians on the obstacle (drop --centre cup "
                       "or use --kind eq4)")
    if not (0.0 < float(span) <= 1.0):
        raise ErsError(f"--span: {span} must be in (0, 1]")
    t0 = time.perf_counter()
    out_path = Path(out_path)
    manifest = read_manifest(Path(dataset_dir))
    config, samples = load_dataset(dataset_dir)
    need = min_samples(kind, span)
    if len(samples) < need:
        what = "an Eq. 4" if kind == "eq4" else "a per-direction"
        raise ErsError(f"{dataset_dir}: samples: {len(samples)} sample(s); {what} model needs at least {need}"
                       + (f" at span {float(span):g}" if kind == "eq4" else "")
                       + f" (compute them: ers dataset --samples {need} or more)")
    if kind == "recheck" and (np.ptp([sm["distance"] for sm in samples]) <= 0
                                  or np.ptp([sm["size"] for sm in samples]) <= 0):
        raise ErsError(f"{dataset_dir}: samples: every sample has one obstacle distance or size; the model's "
                       "tables need two (compute more samples)")
    if arm is not None:
        if describe_arm(arm).name != config.arm_name():
            raise ErsError(f"--arm: {describe_arm(arm).name!r}, but the dataset {dataset_dir} was computed for "
                           f"the arm {config.arm_name()!r}")
    t_load = time.perf_counter() - t0
    t1 = time.perf_counter()
    if len(samples) >= 200:  # about 8 ms a sample
        say(f"fitting the paper's Gaussian (Eq. 9) to each of {len(samples)} samples")
    table, comparison = fit_dataset(samples)
    t_fit = time.perf_counter() - t1
    suffix = "" if centre == "obstacle" else "_cup"
    a, sig = table["A" + suffix], table["sigma" + suffix].copy()
    sig[a <= 0.0] = np.nan  # undetermined width
    X = np.column_stack([table["distance"], table["size"]])
    min_points = 3 * 3  # LOESS degree 2 needs a few points per local fit
    # (a per-direction model fits a LOESS only for its Gaussian part, which it has only where the arm's
    # body is not checked: DirectionalModel.fit says so itself, as a ValueError, when it needs one)
    if kind != "recheck" and (len(samples) * float(span) < min_points
                                  or np.isfinite(sig).sum() * float(span) < min_points):
        raise ErsError(f"{dataset_dir}: done: {len(samples)} samples ({int(np.isfinite(sig).sum())} with a "
                       f"non-zero blocking map) are too few for LOESS with span {span}")
    t2 = time.perf_counter()
    ring = arm_base_ring(config.arm)
    if len(samples) >= 50:
        say("building the grasp re-check from the samples' empty map (the arm's cached grasps: seconds)"
            if kind == "recheck" else f"fitting the {kind} model to {len(samples)} samples (its LOESS)")
    if kind == "recheck":
        if any(s.get("status") is None for s in samples):
            raise ErsError(f"{manifest_path(dataset_dir)}: dataset_version: the directional model needs the "
                           "per-direction statuses of a version-2 dataset (recompute it with `ers dataset`, "
                           "or train --kind eq4)")
        try:
            model = DirectionalModel(span=float(span)).fit(samples, config.options.to_dict(), arm=config.arm,
                                                           ring=ring, body=True, target=config.target)
        except ValueError as e:
            raise ErsError(f"{dataset_dir}: cannot fit the directional model: {e}") from None
        gaussian = model.gaussian
    else:
        model = BlockingModel(span=float(span), grid_points=int(grid_points), centre=centre)
        try:
            model.fit(X, np.column_stack([a, sig]))
        except ValueError as e:
            raise ErsError(f"{dataset_dir}: cannot fit the blocking model: {e}") from None
        gaussian = model
    t_loess = time.perf_counter() - t2
    cfg = config.to_dict()
    notes, t_fine = [], 0.0
    lazy = fine == "lazy" and kind == "recheck"
    fine = bool(fine) and not lazy
    if kind == "recheck" and fine and config.target is not None:
        # every scene such an arm can grasp has another target than the training cup (estimator.own_geometry),
        # so its estimate starts from that target's own empty map and fine map: this one would never be read
        fine = False
        notes.append("no fine map: the dataset's cup is a narrower one than the training cup, so every estimate "
                     "reads its own target's empty map and fine map instead")
    if kind == "recheck" and fine:
        from .estimate import add_fine_empty
        from .scene import scene_from_dict

        t3 = time.perf_counter()
        geometry = scene_from_dict(training_scene_dict(cells=cfg["cells"], spacing=cfg["spacing"], arm=config.arm,
                                                       target=config.target))
        _compute_fine_map(model, geometry, workers, progress, say)
        try:
            model = add_fine_empty(model, geometry, progress=False)
        except ValueError as e:
            notes.append(f"no fine map ({e}): the model is read bilinearly between its cells")
        t_fine = time.perf_counter() - t3
    provenance = {
        "dataset": str(Path(dataset_dir)),
        "n_samples": len(samples),
        "dataset_hash": dataset_hash(samples),
        "arm": {"name": config.arm_name(), "urdf_sha256": manifest.get("urdf_sha256"),
                "identity_sha256": describe_arm(config.arm).identity_sha256,
                "engine_version": manifest.get("engine_version"),
                "base_ring": ring,
                "hand_opening": _hand_opening(config.arm)},
        "grid": {"cells": cfg["cells"], "spacing": cfg["spacing"]},
        # the dataset's own cup where the training cup does not fit the arm's hand (absent: that cup)
        **({} if config.target is None else {"target": dict(config.target)}),
        "planner": cfg["options"],
        "seed": cfg["seed"],
        "distance_range": cfg["distance_range"],
        "size_range": cfg["size_range"],
        "kind": kind,
        # the training geometry's fine map computed where a placement reads it (with_own_empty)
        **({"fine_map": "lazy"} if lazy else {}),
        "centre": centre,
        "centre_comparison": comparison,
        "fit_errors": {"gaussian_rmse_mean": comparison["mean_rmse_obstacle" if centre == "obstacle" else "mean_rmse_cup"],
                       **({} if gaussian is None else {"loess_rmse_A": gaussian.train_rmse_[0],
                                                      "loess_rmse_sigma": gaussian.train_rmse_[1]})},
        # a per-direction model with the arm's body checked has no Gaussian part, so no LOESS
        "loess": None if gaussian is None else {
            "package": f"{LOESS_PACKAGE} {_loess_version()}", "span": float(span), "degree": gaussian.degree,
            "samples_for_sigma": (model.fit_summary_["samples_for_sigma"] if kind == "recheck"
                                  else int(np.isfinite(sig).sum()))},
        # "fit_errors.gaussian_rmse_mean" is the paper's per-sample Eq. 9 fits (the CSV); "loess_rmse_*"
        # and "loess" describe the saved model's Gaussian part; "directional" the rest of a directional model
        **({"directional": {**model.fit_summary_, **({} if model.body_check else {
            "bandwidth": list(model.bandwidth), "prior_samples": model.prior_samples})}}
           if kind == "recheck" else {}),
        # the fit's time: Eq. 4's is its LOESS; the per-direction model's the whole model (its hand's sweeps
        # and cached grasps; without the body check its plateau and LOESS). A per-direction model file
        # with "loess" and no "model_fit" (the shipped ones) counts its whole fit under "loess"
        "seconds": {"load": t_load, "gaussian_fits": t_fit, ("loess" if kind == "eq4" else "model_fit"): t_loess,
                    **({"fine_map": t_fine} if kind == "recheck" and fine else {})},
    }
    provenance["seconds"]["total"] = time.perf_counter() - t0
    model.save(out_path, provenance=provenance)
    csv_path = write_samples_csv(samples_csv_path(out_path), table)
    return {"model": str(out_path), "samples_csv": str(csv_path), "samples": len(samples),
            "kind": kind, "centre": centre, "comparison": comparison,
            "train_rmse": None if gaussian is None else list(gaussian.train_rmse_), "notes": notes,
            "seconds": {**provenance["seconds"], "total": time.perf_counter() - t0}}


#: What a fine map of :data:`FINE_MAP_CELLS` bases (100 x 100, the default 20 x 20 dataset grid's) took
#: on 2 cores (s): the JACO about 1.5 minutes, a long-reaching arm about 21 minutes (docs/BENCHMARKS.md,
#: docs/ARMS.md).
FINE_MAP_CELLS = 100 * 100
FINE_MAP_SECONDS = (90.0, 1260.0)


def _duration(seconds: float) -> str:
    return f"{seconds:.0f} s" if seconds < 90 else f"{seconds / 60:.0f} min"


def _compute_fine_map(model, geometry, workers: int | None, progress: bool, say) -> None:
    """The fine map's exact records, computed now on ``workers`` processes (default: all cores) with a
    bar and kept in the empty-map cache, where :func:`~ease_of_reach.estimate.add_fine_empty` reads
    them (nothing to do when the cache holds them)."""
    import os
    import sys

    from .exact.cache import default_cache_dir, find_empty
    from .exact.engine import empty_records

    scene, options, turned = fine_map_scene(model, geometry)
    if find_empty(scene, options, 0) is not None:
        return
    n, w = scene.grid.cells, workers or os.cpu_count() or 1
    share = n * n / FINE_MAP_CELLS
    bases = (f"the quadrant x > 0, y > 0 of its {2 * n} x {2 * n} bases ({n} x {n}; its quarter turns give the rest)"
             if turned else f"{n} x {n} bases")
    say(f"the fine map: the exact map of the empty training scene on {bases}, on {w} worker(s), once "
        f"(then cached in {default_cache_dir()}): about {_duration(share * FINE_MAP_SECONDS[0])} to "
        f"{_duration(share * FINE_MAP_SECONDS[1])} on 2 cores, the longer the more bases reach the cup; "
        "--no-fine-map skips it (the model is then read bilinearly between its cells)")
    empty_records(scene, options, 0, workers=w, progress=progress and sys.stderr.isatty())


def plot_model(model_path, out_dir, dataset_dir=None, notes: list | None = None) -> list[Path]:
    """Write ``figure5.png`` (and ``figure4.png`` when ``dataset_dir`` is given; ``plateau.png`` for a
    per-direction model) into ``out_dir``. A per-direction model without a Gaussian part (the arm's body
    checked at the cached grasps, `ers train`'s default) has no figure 5: a line in ``notes`` says so.

    Returns the written paths. Figure 4 needs the dataset's brute-force maps: without ``dataset_dir``
    it is skipped and, if ``notes`` is a list, a line saying so is appended to it.
    """
    from .estimate import load_model
    from .model_figures import figure4, figure5, figure_plateau, nearest_sample

    estimator = load_model(model_path)
    model = estimator.gaussian  # Eq. 4's model, or a per-direction model's Gaussian part
    out_dir = Path(out_dir)
    written = []
    if isinstance(estimator, DirectionalModel):  # the hand's sweep (and a learned plateau's tables)
        written.append(figure_plateau(estimator, out_dir / "plateau.png"))
    points = None
    samples = None
    if dataset_dir is not None:
        _, samples = load_dataset(dataset_dir)
        points = np.array([[s["distance"], s["size"]] for s in samples])
    if model is not None:
        written.append(figure5(model, out_dir / "figure5.png", points=points))
    elif notes is not None:
        notes.append("figure5.png: skipped (this per-direction model has no Gaussian part: the arm's body is "
                     "checked at the cached grasps instead)")
    if samples is not None:
        written.append(figure4(nearest_sample(samples), out_dir / "figure4.png", centre=estimator.centre))
    elif notes is not None:
        notes.append("figure4.png: skipped (it needs the dataset's brute-force maps: pass the dataset folder)")
    return written


#: Single-obstacle samples a new arm's model is trained on when none ships and none was given
#: (:func:`model_for_arm`): the grasp re-check's accuracy comes from its geometry, not from what it learns
#: (docs/BLOCKING.md, the ablation; docs/ARMS.md: 8 samples gave the UR10 the accuracy of 1,300).
AUTO_SAMPLES = 8


def arm_model_path(arm: str | None) -> Path:
    """Where :func:`model_for_arm` keeps the model of arm ``arm`` (a name or arm file): the cache's
    ``models/<name>-<identity>/model.json``, keyed by the arm's identity (its URDF and arm file); for a
    hand the training cup does not fit (:func:`training_target`), ``<name>-<identity>-r<radius in mm>``."""
    from .arm.catalog import describe_arm
    from .fileio import default_cache_dir

    d = describe_arm(arm)
    target = training_target(arm)
    cup = "" if target is None else f"-r{1000 * float(target['radius']):g}"
    return default_cache_dir() / "models" / f"{d.name}-{d.identity_sha256[:16]}{cup}" / "model.json"


def training_target(arm: str | None) -> dict | None:
    """The cup a dataset of arm ``arm`` (a name or arm file) is drawn around: None, the training cup
    (:data:`~ease_of_reach.blocking.training_scene.TARGET`, 8 cm across), where it fits the arm's open
    hand; else a cup of its height a little narrower than the hand
    (:func:`~ease_of_reach.blocking.training_scene.narrower_cup`: the UR3's and UR5's 5.5 cm plates, a cup
    of radius 0.025 m). An :class:`ErsError` where the hand is too narrow for any cup. m."""
    from .arm.opening import fits
    from .blocking.training_scene import TARGET, narrower_cup

    opening = _hand_opening(arm)
    if fits(2.0 * float(TARGET["radius"]), opening):
        return None
    target = narrower_cup(opening)
    if target is None:
        from .arm.catalog import describe_arm

        raise ErsError(f"--arm: the {describe_arm(arm).name} arm's open hand ({opening:.3g} m, `ers arms` shows it) "
                       "is too narrow for a dataset's cup: no model can be made for it (tcp.opening, docs/ARMS.md)")
    return target


#: What the first use of an arm takes on 2 cores, its whole ``ers place SCENE --verify`` (docs/ARMS.md):
#: an analytical IK's (the UR3 17-20 s and the UR10 28 s at a load of 1.5; a busy machine several times
#: that) and a numerical one's (the xArm7, its fine map left out: 76 s at a load of 1.6, 3-7 minutes at
#: 6-12), in minutes.
FIRST_USE_MINUTES = {"analytical": "0.5-5", "numerical": "1-7"}


def model_for_arm(arm: str | None, workers: int | None = None, progress: bool = True) -> Path:
    """The per-direction (grasp re-check) model file of arm ``arm`` (a name or arm file) for which no
    model ships: from the cache (:func:`arm_model_path`), else trained once on first use (a dataset of
    :data:`AUTO_SAMPLES` samples on ``workers`` local processes, default all cores, then :func:`train`
    with ``fine="lazy"``: its estimates compute the training geometry's fine map where a placement reads
    it, a few hundred of its 100 x 100 bases; for an arm whose IK is numerical with no fine map: those
    bases cost about 0.18 CPU-s each, and the model is read bilinearly between its cells instead),
    saying so on stderr.
    Interrupted, it resumes from the samples already done, saying how many. An :class:`ErsError` where the arm's hand
    fits no dataset's cup (:func:`training_target`: a hand the training cup does not fit is trained
    around a narrower one)."""
    import os
    import sys
    import tempfile

    from .arm.catalog import describe_arm
    from .arm.model import get_arm
    from .blocking.dataset import DatasetConfig, finished, manifest_path, run_dataset

    path = arm_model_path(arm)
    if path.is_file():
        return path
    d = describe_arm(arm)
    data = path.parent / "dataset"
    try:  # where the samples and the model go, before minutes of work
        data.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=data):
            pass
    except OSError as exc:
        raise ErsError(f"{data}: cannot keep a trained model for the arm {d.name!r} there ({exc.strerror or exc}): set "
                       f"ERS_CACHE_DIR to a folder you can write, or train one yourself (docs/ARMS.md) and give it "
                       "with --model") from None
    target = training_target(arm)
    # the numerical IK (docs/ARMS.md) costs about 0.6 ms a pose in the engine's approach runs, EAIK 20 µs
    numeric = get_arm(os.fspath(d.source)).ik_choice[0] == "numerical"
    # no fine map now: an analytical IK's is computed where a placement reads it (a few hundred of its
    # 10,000 bases; the whole map was 5.5 of the UR10's 8.6 minutes, unread by a scene with another
    # target); a numerical IK's is not computed (0.18 CPU-s a base): read bilinearly between the cells
    fine = False if numeric else "lazy"
    if progress:
        cup = ("no fine map, its IK being numerical" if numeric else "its fine map where it is read" if target is None else
               f"around a cup of radius {float(target['radius']):g} m, which its {_hand_opening(arm):.3g} m hand fits")
        minutes = FIRST_USE_MINUTES["numerical" if numeric else "analytical"]
        print(f"ers: no model ships for the arm {d.name!r}: training one once ({AUTO_SAMPLES} single-obstacle "
              f"samples, {cup}; this first run takes about {minutes} minutes on two cores, later ones seconds), "
              f"kept in {path.parent}", file=sys.stderr)
    config = DatasetConfig(samples=AUTO_SAMPLES, arm=os.fspath(d.source), target=target)
    resume = manifest_path(data).exists()  # an interrupted first use: its finished samples are kept
    if progress and resume:
        print(f"ers: resuming the interrupted training of {d.name!r}: {len(finished(data, config))} of "
              f"{AUTO_SAMPLES} samples already done", file=sys.stderr)
    # the dataset's bars on a terminal only (on a pipe or a log file the lines above say what runs)
    run_dataset(data, config, workers=workers, resume=resume, progress=progress and sys.stderr.isatty())
    train(data, path, arm=os.fspath(d.source), fine=fine, workers=workers, progress=progress,
          log=(lambda line: print(f"ers: train: {line}", file=sys.stderr, flush=True)) if progress else None)
    return path
