"""The ``ers`` command line: a thin shell over the Python API.

``ers dataset --samples N --out DIR`` computes (or, with ``--resume``, continues) the single-obstacle
dataset of the paper's offline learning with :func:`ease_of_reach.blocking.dataset.run_dataset`, on
local processes or a Dask cluster (``--scheduler local`` or ``--scheduler tcp://host:8786``; see
docs/CLUSTER.md).

``ers exact SCENE --out DIR`` computes the exact (brute-force) CDGT / ERS map of a scene with
:func:`ease_of_reach.exact.compute_exact` and writes ``DIR/map.json``, ``DIR/grasps.jsonl`` and
``DIR/heatmap.png``. The three files are rendered to temporary names in ``DIR`` and renamed into
place only after everything succeeded, so a failed or interrupted run leaves no output files.

Exit codes: 0 success, 2 a user-fixable error (bad arguments, bad scene, unwritable output; one
line ``ers: error: ...`` on stderr, no traceback), 130 interrupted (Ctrl-C), 143 terminated (SIGTERM,
as ``timeout``, systemd and batch schedulers send: handled as Ctrl-C, temporary files removed). A run
also removes the temporaries a killed run (``kill -9``) left in its output folder.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from dataclasses import replace
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from . import __version__
from .errors import ErsError

__all__ = ["main", "build_parser"]

PROG = "ers"


# ---------------------------------------------------------------------------------------------
# argparse type functions: each raises ArgumentTypeError, which argparse reports naming the option.
# ---------------------------------------------------------------------------------------------


def _int_at_least(minimum: int) -> Callable[[str], int]:
    def parse(text: str) -> int:
        try:
            value = int(text, 10)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be an integer (got {text!r})") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"must be >= {minimum} (got {value})")
        return value

    parse.__name__ = f"integer >= {minimum}"
    return parse


def _nonnegative_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number (got {text!r})") from None
    if not math.isfinite(value) or value < 0:
        raise argparse.ArgumentTypeError(f"must be a finite number >= 0 (got {text!r})")
    return value


def _finite_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number (got {text!r})") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be a finite number (got {text!r})")
    return value


def _positive_float(text: str) -> float:
    value = _finite_float(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be > 0 (got {text!r})")
    return value


positive_int = _int_at_least(1)
nonnegative_int = _int_at_least(0)


def _scheduler_address(text: str) -> str:
    """``local`` or a Dask scheduler address (``tcp://host:port``, ``tls://...``, ``host:port``)."""
    import re

    text = text.strip()
    if text == "local":
        return text
    if re.fullmatch(r"[A-Za-z][A-Za-z0-9+.-]*://\S+", text) or re.fullmatch(r"[^\s:/]+:\d+", text):
        return text
    raise argparse.ArgumentTypeError(
        f"must be 'local' or a Dask scheduler address such as tcp://host:8786 (got {text!r})")


#: ``--model`` of estimate, place and evaluate (see :func:`_model_arg`).
MODEL_HELP = ("the estimator: a model file, or a shipped one: 'recheck' (the default, the grasp re-check: the exact "
              "engine's cached empty-scene grasps re-checked against each obstacle geometrically, no motion planning; "
              "'directional' is its former name) or 'eq4' (the paper's Eq. 4: the empty map minus learned Gaussian "
              "blocking functions)")
CACHE_HELP = "cache of empty-scene maps (default: $ERS_CACHE_DIR or ~/.cache/ease_of_reach)"


# Options shared by several commands: each written once.
def _scene(p, what: str = "scene file (.yaml/.yml/.json), or the word 'default' for the embedded default scene"):
    p.add_argument("scene", metavar="SCENE", help=what)


def _out_path(text: str) -> Path:
    """A non-empty path (``--out ""`` would be the current folder, its files replaced)."""
    if not text.strip():
        raise argparse.ArgumentTypeError("must not be empty (give a folder or file name; '.' for the current folder)")
    return Path(text)


def _out(p, what: str = "output folder (created if missing)", metavar: str = "DIR", required: bool = True):
    p.add_argument("--out", required=required, metavar=metavar, type=_out_path, default=None, help=what)


def _model(p):
    p.add_argument("--model", type=Path, default=None, metavar="recheck|eq4|FILE", help=MODEL_HELP)


def _arm_value(text: str | None) -> str | None:
    """An --arm value as stored: a shipped name as it is, a file as an absolute path (checked)."""
    from .arm.catalog import arm_file, is_arm_name

    if text is None:
        return None
    f = arm_file(text).resolve()  # an unknown name or a missing file: one line
    if f == arm_file(None).resolve():
        return None  # the default arm, named or not: the same dataset
    return text if is_arm_name(text) else os.fspath(f)


def _arm(p, scene: bool = True):
    p.add_argument("--arm", default=None, metavar="NAME|FILE",
                   help="the arm: a shipped arm's name (see `ers arms`) or an arm file; "
                        + ("overrides the scene's arm.name (default: the scene's, else jaco)" if scene
                           else "default: jaco"))


def _seed(p, what: str = "planner seed (default: 0)", default: int = 0):
    p.add_argument("--seed", type=nonnegative_int, default=default, metavar="S", help=what)


def _workers(p, what: str = "worker processes (default: all cores)", metavar: str = "N"):
    p.add_argument("--workers", type=positive_int, default=None, metavar=metavar, help=what)


def _no_progress(p):
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")


def _grid_overrides(p):
    p.add_argument("--cells", type=positive_int, default=None, metavar="N",
                   help="override the scene's grid.cells (cells along x and along y)")
    p.add_argument("--spacing", type=_positive_float, default=None, metavar="M",
                   help="override the scene's grid.spacing (m between cell centres)")


def _planning_time(p, default: float):
    p.add_argument("--planning-time", type=_positive_float, default=None, metavar="SECONDS",
                   help=f"RRT-Connect budget per query in seconds (default: {default:g})")


def _add_exact(sub, exact_defaults) -> None:
    """The ``exact`` command's arguments."""
    p = sub.add_parser(
        "exact",
        help="brute-force CDGT/ERS map of a scene (the paper's ground truth)",
        description="Compute the exact CDGT and ERS over the scene's grid of arm base positions and write "
        "DIR/map.json, DIR/grasps.jsonl and DIR/heatmap.png (only once everything succeeded).",
    )
    _scene(p)
    _out(p)
    _arm(p)
    _workers(p)
    _seed(p)
    _planning_time(p, exact_defaults.planning_time)
    p.add_argument("--planning-iterations", type=positive_int, default=None, metavar="N",
                   help=f"RRT-Connect iterations per query, the deterministic budget "
                        f"(default: {exact_defaults.planning_iterations})")
    _grid_overrides(p)
    _no_progress(p)
    p.add_argument("--cache-dir", type=Path, default=None, metavar="DIR", help=CACHE_HELP)
    p.set_defaults(func=_cmd_exact)


def _cache_env(p) -> None:
    """``--cache-dir`` of a command whose caches (a new target's empty maps, grasps, fine map, the arm's
    hulls) are read through ``$ERS_CACHE_DIR``: it sets that for the command and its workers."""
    p.add_argument("--cache-dir", type=Path, default=None, metavar="DIR",
                   help="cache of what a new target, mount or arm computes once (default: $ERS_CACHE_DIR or "
                        "~/.cache/ease_of_reach)")


def _add_estimate(sub) -> None:
    """The ``estimate`` command's arguments."""
    e = sub.add_parser("estimate", help="real-time ERS estimate of a scene",
                       description="The approach directions each obstacle leaves at each base, by default by the "
                       "grasp re-check (--model recheck): the exact engine's cached empty-scene grasps (pre-grasp, "
                       "approach steps, other IK branches, home) and the hand's sweep re-checked against each obstacle "
                       "with the engine's collision geometry, no motion planning; --model eq4: the paper's Eq. 4, "
                       "the empty map minus learned Gaussian blocking functions. Writes DIR/map.json (kind "
                       "'estimate'; its model.kind names the estimator) and DIR/heatmap.png.")
    _scene(e, "scene file, or 'default'")
    _out(e)
    _arm(e)
    _model(e)
    _grid_overrides(e)
    _no_progress(e)
    _cache_env(e)
    e.set_defaults(func=_cmd_estimate)


def _add_place(sub) -> None:
    """The ``place`` command's arguments."""
    pl = sub.add_parser("place", help="where to park the wheelchair (the main job)",
                        description="Search wheelchair poses (x, y, yaw) whose footprint is free, maximising the "
                        "ERS expected at the arm base under a localisation error (estimated by the grasp re-check, or "
                        "--model eq4: the paper's Eq. 4; see --model); writes DIR/place.json and "
                        "DIR/placement.png. A scene with wheelchair.start (and room.map, a Nav2 occupancy map) "
                        "keeps only poses the wheelchair can drive to and writes the path (docs/SCENES.md). "
                        "Exit code 1 when no (reachable) pose can reach the cup.")
    _scene(pl, "scene file, or 'default'")
    _out(pl)
    _arm(pl)
    _model(pl)
    pl.add_argument("--verify", action="store_true", help="run the exact engine at the chosen arm base")
    pl.add_argument("--rerank", action="store_true",
                    help="check the best pose and the runners-up with the exact engine (~25 ms each) and choose "
                         "the one with the best exact ERS (implies --verify)")
    _seed(pl, "planner seed for --verify")
    _grid_overrides(pl)
    _cache_env(pl)
    pl.add_argument("--objective", choices=("weighted", "min"), default="weighted",
                    help="a scene of several targets: maximise the weighted mean of their ERS (default) or the "
                         "minimum over them")
    pl.add_argument("--sigma", type=_positive_float, default=None, metavar="M",
                    help="localisation error std (m) of the robust score (default 0.03)")
    pl.add_argument("--distance-weight", type=_nonnegative_float, default=None, metavar="ERS_PER_M",
                    help="a scene with wheelchair.start: trade ERS against the drive (ERS per metre of drive cost, "
                         "turns included); default: the best ERS among reachable poses, the shortest drive among equals")
    _no_progress(pl)
    pl.set_defaults(func=_cmd_place)


def _add_train(sub) -> None:
    """The ``train`` command's arguments."""
    from .blocking.model import DEFAULT_SPAN

    tr = sub.add_parser("train", help="learn the blocking model from a dataset (Gaussian fits + 2-D LOESS)",
                        description="Fit A and sigma of every sample's blocking map (Eq. 9), then a 2-D LOESS of "
                        "each over (distance, size); writes MODEL.json and MODEL-samples.csv.")
    tr.add_argument("dataset", metavar="DATASET", type=Path, help="dataset folder made by `ers dataset`")
    tr.add_argument("--arm", default=None, metavar="NAME|FILE",
                    help="check that the dataset was computed for this arm (the model is the dataset's arm's)")
    _out(tr, "model file to write", metavar="MODEL.json")
    tr.add_argument("--span", type=_positive_float, default=DEFAULT_SPAN, metavar="F",
                    help=f"LOESS span (default {DEFAULT_SPAN:g}, chosen by cross-validation)")
    tr.add_argument("--kind", choices=("recheck", "eq4", "directional"), default="recheck",
                    help="recheck (default): the grasp re-check's model (the empty map per direction, the hand's "
                    "sweep and the cached grasps' checks; docs/BLOCKING.md; 'directional' is its former name); "
                    "eq4: the paper's sum of Gaussians")
    tr.add_argument("--centre", choices=("obstacle", "cup"), default="obstacle",
                    help="where each Gaussian is centred (default: obstacle; 'cup' is Eq. 5 as written)")
    tr.add_argument("--no-fine-map", dest="fine", action="store_false",
                    help="do not compute the empty scene's exact map on cells 5 times finer, which a per-direction "
                    "model is read with between its cells (1.5 to 21 minutes on two cores for a 20 x 20 dataset, then cached; without it the model is "
                    "read bilinearly between them)")
    _workers(tr, "worker processes of the fine map (default: all cores)")
    _no_progress(tr)
    tr.set_defaults(func=_cmd_train)


def _add_plot_model(sub) -> None:
    """The ``plot-model`` command's arguments."""
    pm = sub.add_parser("plot-model", help="the paper's Figures 4 and 5 for a model",
                        description="Write figure5.png (sigma and A over distance x size, Gaussian shapes) and, "
                        "with --dataset, figure4.png (one sample's brute-force B beside its fitted Gaussian); for a per-direction "
                        "model also plateau.png. A per-direction model without a Gaussian part has no figure 5 (a "
                        "note says so).")
    pm.add_argument("model", metavar="MODEL.json", type=Path, help="model file")
    _out(pm, "output folder")
    pm.add_argument("--dataset", type=Path, default=None, metavar="DATASET", help="dataset folder (for Figure 4)")
    pm.set_defaults(func=_cmd_plot_model)


def _add_evaluate(sub) -> None:
    """The ``evaluate`` command's arguments."""
    ev = sub.add_parser("evaluate", help="exact vs estimate on scenes: ARE, error types, Table 1",
                        description="For each scene: exact and estimated maps, ARE (Eqs. 10-11), Type 1/2/3 "
                        "counts, Figures 6 and 7, placement quality; DIR/summary.json and DIR/summary.md.")
    ev.add_argument("scenes", metavar="SCENE", nargs="+", help="scene files")
    _out(ev)
    _arm(ev)
    _model(ev)
    _workers(ev, "worker processes")
    _seed(ev)
    _no_progress(ev)
    ev.set_defaults(func=_cmd_evaluate)


def _add_dataset(sub, exact_defaults) -> None:
    """The ``dataset`` command's arguments."""
    from .blocking.dataset import DatasetConfig

    dflt = DatasetConfig()
    d = sub.add_parser(
        "dataset",
        help="the single-obstacle dataset of the offline learning (resumable, local or on Dask)",
        description="Compute the paper's single-obstacle dataset: N scenes of the cup and one cube, each "
        "with its exact blocking map B = ERS(empty) - ERS(with the cube), one file per sample in "
        "DIR/samples/ and DIR/manifest.json. Sample i depends only on (--seed, i): the result is the "
        "same for any --workers, --scheduler or interruption. Ctrl-C or a kill keeps the finished "
        "samples; rerun with --resume to compute the rest.",
    )
    d.add_argument("--samples", type=positive_int, required=True, metavar="N",
                   help="number of samples (at least 2; 90 for the paper's Eq. 4, ers train --kind eq4)")
    _arm(d, scene=False)
    _out(d, "dataset folder (created if missing; written by this process, also with --scheduler)")
    _workers(d, "local worker processes, or the workers of --scheduler local (default: all cores)", metavar="W")
    d.add_argument("--scheduler", type=_scheduler_address, default=None, metavar="ADDRESS",
                   help="run on Dask: 'local' (a LocalCluster of W single-threaded workers) or the address "
                   "of a running scheduler, e.g. tcp://host:8786 (default: local processes, no Dask)")
    d.add_argument("--resume", action="store_true",
                   help="continue the dataset in DIR (same settings), computing only the missing samples")
    _seed(d, f"seed of the obstacles and the planner (default: {dflt.seed})", dflt.seed)
    d.add_argument("--cells", type=positive_int, default=dflt.cells, metavar="C",
                   help=f"grid cells along x and along y (default: {dflt.cells})")
    d.add_argument("--spacing", type=_positive_float, default=dflt.spacing, metavar="M",
                   help=f"m between cell centres (default: {dflt.spacing:g})")
    _planning_time(d, exact_defaults.planning_time)
    d.add_argument("--cache-dir", type=Path, default=None, metavar="DIR",
                   help="cache of empty-scene maps, read by every worker (default: $ERS_CACHE_DIR or "
                   "~/.cache/ease_of_reach)")
    _no_progress(d)
    d.set_defaults(func=_cmd_dataset)


def _add_view(sub) -> None:
    """The ``view`` command's arguments."""
    vw = sub.add_parser("view", help="interactive 3-D page of a scene (viser, loopback only)",
                        description="Serve an interactive 3-D page of the scene: table, cup, obstacles (draggable), "
                        "the ERS estimate as a heat map, the chosen wheelchair pose and the arm in the pre-grasp "
                        "configuration of each feasible direction; an 'Exact check' button runs the exact engine. "
                        "Listens on a loopback address only, unless --allow-remote.")
    _scene(vw, "scene file, or 'default'")
    _arm(vw)
    _model(vw)
    vw.add_argument("--host", default="127.0.0.1", help="address to listen on (default: 127.0.0.1)")
    vw.add_argument("--port", type=_int_at_least(1), default=8080, metavar="PORT", help="port (default: 8080)")
    vw.add_argument("--allow-remote", action="store_true",
                    help="allow a --host that is not a loopback address (the page then needs the token in the "
                         "address printed at start)")
    _seed(vw)
    vw.add_argument("--no-exact", action="store_true", help="do not run the exact engine at start-up")
    vw.add_argument("--duration", type=_positive_float, default=None, metavar="SECONDS",
                    help="stop serving after this many seconds (default: until Ctrl-C)")
    vw.add_argument("--no-block", action="store_true", help="start the server and return at once (for tests)")
    vw.set_defaults(func=_cmd_view)


def _add_report(sub) -> None:
    """The ``report`` command's arguments."""
    rp = sub.add_parser("report", help="one self-contained HTML page of a run folder",
                        description="Write a static HTML page (figures embedded, no network) of a run folder made "
                        "by `ers exact`, `ers estimate`, `ers place` or `ers evaluate`: figures, key numbers and "
                        "the scene. Default: RUN_DIR/report.html (written atomically).")
    rp.add_argument("run_dir", metavar="RUN_DIR", type=Path, help="run folder")
    _out(rp, "output file (default RUN_DIR/report.html)", metavar="FILE.html", required=False)
    rp.set_defaults(func=_cmd_report)


def _add_arms(sub) -> None:
    """The ``arms`` command's arguments."""
    a = sub.add_parser("arms", help="the known arms: DOF, reach, which models ship",
                       description="List the shipped arms (data/arms/*.yaml) and any arm files given: name, "
                       "degrees of freedom, an upper bound of the reach from the first joint's axis (m), and which "
                       "trained models ship for it. An arm file is any file in the format of docs/ARMS.md.")
    a.add_argument("files", metavar="ARM_FILE", nargs="*", help="arm files to list too")
    a.set_defaults(func=_cmd_arms)


def _xy(text: str) -> tuple[float, float]:
    """An ``X,Y`` argument (m)."""
    try:
        x, y = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected X,Y in metres (e.g. 0.1,-0.2), got {text!r}") from None
    if not (np.isfinite(x) and np.isfinite(y)):
        raise argparse.ArgumentTypeError(f"X and Y must be finite numbers, got {text!r}")
    return x, y


def _add_scene_from_points(sub) -> None:
    """The ``scene-from-points`` command's arguments."""
    from .scan import ScanOptions

    d = ScanOptions()
    sp = sub.add_parser(
        "scene-from-points", help="turn a point cloud of a table (PLY/PCD) into a scene file",
        description="Fit the table plane (RANSAC), cluster what stands on it (DBSCAN), take the target (the "
        "object nearest --target, else the tallest cylinder-like one) and turn the rest into obstacles: the "
        "cloud itself (a points obstacle, its points written to OUT's stem + '-obstacles.ply') or one box per "
        "object. Points in the world frame (z up, metres). Check the result with `ers view OUT`.")
    sp.add_argument("scan", metavar="SCAN", type=Path, help="the point cloud (.ply or .pcd)")
    _out(sp, "the scene file to write (.yaml, or .json)", metavar="SCENE.yaml")
    sp.add_argument("--target", type=_xy, default=None, metavar="X,Y",
                    help="a point (m) near the object to grasp (default: the tallest cylinder-like object)")
    sp.add_argument("--obstacles", choices=("points", "boxes"), default="points",
                    help="the obstacles as their points (default; the exact engine checks voxels) or as boxes")
    sp.add_argument("--resolution", type=_finite_float, default=d.resolution, metavar="M",  # range: one message
                    help=f"voxel size of the clustering and of the points obstacle (m, default {d.resolution})")
    sp.set_defaults(func=_cmd_scene_from_points)


def build_parser() -> argparse.ArgumentParser:
    """The ``ers`` argument parser."""
    from .exact import ExactOptions

    parser = argparse.ArgumentParser(
        prog=PROG,
        description="Ease-of-Reach Score (ERS) of a wheelchair-mounted robot arm (the Kinova JACO by default) "
        "(Abolghasemi, Rahmatizadeh, Behal and Bölöni, AAAI).",
    )
    parser.add_argument("--version", action="version", version=f"{PROG} {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    exact_defaults = ExactOptions()
    _add_exact(sub, exact_defaults)
    _add_estimate(sub)
    _add_place(sub)
    _add_train(sub)
    _add_plot_model(sub)
    _add_evaluate(sub)
    _add_dataset(sub, exact_defaults)
    _add_view(sub)
    _add_report(sub)
    _add_arms(sub)
    _add_scene_from_points(sub)
    parser.set_defaults(_commands=sub.choices)  # main: an unknown option is the command's usage error
    return parser


# ---------------------------------------------------------------------------------------------
# Helpers.
# ---------------------------------------------------------------------------------------------


def _source(text: str) -> str:
    """The file a SCENE argument names (the embedded default scene's path for ``default``)."""
    from .scene import default_scene_path

    return os.fspath(default_scene_path()) if text == "default" else text


def _load_scene_arg(text: str, cells: int | None, spacing: float | None, arm: str | None = None):
    """The scene of a SCENE argument, with the --cells/--spacing/--arm overrides applied and checked."""
    from .scene import default_scene_path, load_default_scene, load_scene, scene_from_dict

    if text == "default":
        scene, source = load_default_scene(), os.fspath(default_scene_path())
    else:
        scene, source = load_scene(text), text
    if cells is not None or spacing is not None:
        data = scene.to_dict()
        grid = dict(data.get("grid") or {})
        if cells is not None:
            grid["cells"] = cells
        if spacing is not None:
            grid["spacing"] = spacing
        scene = scene_from_dict({**data, "grid": grid}, source=source)
    return scene.with_arm(arm)


def _check_arm(scene, source: str | None = None) -> None:
    """Load the scene's arm now (models, hulls, IK, home), so that a bad arm file is one line here
    rather than an error in a worker process; with ``source`` (the scene's file), check that its
    targets fit the arm's open hand too. (The estimate checks that itself from its model's recorded
    opening, without loading the arm: :func:`~ease_of_reach.estimate.estimator`.)"""
    from .arm.model import load_arm
    from .arm.opening import check_target_fits

    load_arm(scene.arm.name)
    if source is not None:
        check_target_fits(scene, source)


def _check_out_dir(out: Path) -> None:
    """Fail early (before the long computation) if ``out`` cannot become an output folder."""
    if out.exists() and not out.is_dir():
        raise ErsError(f"{out}: --out: exists and is not a directory")
    probe = out
    while not probe.exists():
        parent = probe.parent
        if parent == probe:
            break
        probe = parent
    if probe.exists() and not probe.is_dir():
        raise ErsError(f"{out}: --out: {probe} is not a directory")
    if probe.exists() and not os.access(probe, os.W_OK | os.X_OK):
        raise ErsError(f"{out}: --out: {probe} is not writable")
    import tempfile

    try:  # what root may not write either (/proc, a read-only mount): found now, not after the computation
        with tempfile.NamedTemporaryFile(dir=probe, prefix=".ers-probe-"):
            pass
    except OSError as exc:
        raise ErsError(f"{out}: --out: cannot create a file in {probe} ({exc.strerror or type(exc).__name__})") from None


def _remove_stale_out_temps(out: Path | None) -> None:
    """The temporaries a run killed while writing (``kill -9``) left: in the ``--out`` folder, or those
    of the ``--out`` file beside it (:func:`~ease_of_reach.fileio.remove_stale_temps`)."""
    from .fileio import remove_stale_temps

    if out is None:
        return
    if out.is_dir():
        remove_stale_temps(out)
    elif out.parent.is_dir():
        remove_stale_temps(out.parent, names=(out.name,))


def _write_outputs(out: Path, result, scene) -> dict[str, Path]:
    """Write map.json, grasps.jsonl and heatmap.png: all to temporary names first, then rename."""
    import json

    from .fileio import atomic_paths
    from .plots import plot_heatmap

    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ErsError(f"{out}: --out: cannot create directory: {exc.strerror or exc}") from None
    final = {"map": out / "map.json", "grasps": out / "grasps.jsonl", "heatmap": out / "heatmap.png"}
    try:
        with atomic_paths(*final.values()) as (map_tmp, grasps_tmp, heatmap_tmp):
            map_tmp.write_text(json.dumps(result.map.to_dict(), indent=1) + "\n", encoding="utf-8")
            grasps_tmp.write_text(result.grasps_jsonl(), encoding="utf-8")
            plot_heatmap(result.map, scene, heatmap_tmp)
    except OSError as exc:
        raise ErsError(f"{out}: cannot write output: {exc.strerror or exc}") from None
    return final


def _write_target_outputs(out: Path, tm, scene) -> dict:
    """A scene of several targets (:class:`~ease_of_reach.targets.TargetMaps` ``tm``): ``out/map.json``
    and ``out/heatmap.png`` of the combined map, and ``out/target-<i>/`` each target's ``map.json``,
    ``heatmap.png`` (and ``grasps.jsonl`` for an exact map): all to temporary names first, then renamed;
    on a failure nothing is left (nor the folders this made)."""
    import json
    import shutil

    from .fileio import atomic_paths
    from .plots import plot_heatmap
    from .targets import target_dir_name

    jobs: list[tuple[Path, Callable[[Path], object]]] = []

    def text(obj) -> Callable[[Path], object]:
        return lambda tmp: tmp.write_text(obj if isinstance(obj, str) else json.dumps(obj, indent=1) + "\n",
                                          encoding="utf-8")

    paths: dict = {"map": out / "map.json", "heatmap": out / "heatmap.png", "targets": []}
    jobs.append((paths["map"], text(tm.combined.to_dict())))
    jobs.append((paths["heatmap"], lambda tmp: plot_heatmap(tm.combined, scene, tmp,
                                                              title=f"ERS ({tm.combined.kind}), weighted mean of "
                                                              f"{len(tm.maps)} targets")))
    for i, m in enumerate(tm.maps):
        d = out / target_dir_name(i)
        mine = {"map": d / "map.json", "heatmap": d / "heatmap.png"}
        sc = scene.for_target(i)
        jobs.append((mine["map"], text(m.to_dict())))
        jobs.append((mine["heatmap"], lambda tmp, m=m, sc=sc, i=i: plot_heatmap(m, sc, tmp, title=f"ERS ({m.kind}), "
                                                                                 f"target {i}")))
        if tm.results is not None:
            mine["grasps"] = d / "grasps.jsonl"
            jobs.append((mine["grasps"], text(tm.results[i].grasps_jsonl())))
        paths["targets"].append(mine)
    made = [p for p in [out, *(out / target_dir_name(i) for i in range(len(tm.maps)))] if not p.exists()]
    try:
        with atomic_paths(*(p for p, _ in jobs)) as temps:
            for (_, write), tmp in zip(jobs, temps):
                write(tmp)
    except BaseException as exc:
        for d in reversed(made):  # the folders this made, empty again
            shutil.rmtree(d, ignore_errors=True) if d.is_dir() and not any(d.iterdir()) else None
        if isinstance(exc, OSError):
            raise ErsError(f"{out}: cannot write output: {exc.strerror or exc}") from None
        raise
    return paths


def _targets_summary(tm, paths: dict) -> str:
    """What ``ers exact`` / ``ers estimate`` print of a scene of several targets."""
    c = tm.combined
    lines = []
    for i, (m, mine) in enumerate(zip(tm.maps, paths["targets"])):
        bx, by = m.argmax_xy()
        cd = (f", max CDGT {int(m.cdgt.max())} (empty scene: {m.cdgt_max_empty})" if m.cdgt is not None else "")
        lines.append(f"target {i} (weight {tm.scene.targets[i].weight:g}): best cell x = {bx:.3f} m, y = {by:.3f} m, "
                     f"ERS = {float(m.ers.max()):.3f}{cd}; map: {mine['map']}")
    bx, by = c.argmax_xy()
    iy, ix = np.unravel_index(int(np.argmax(tm.minimum)), tm.minimum.shape)
    lines.append(f"combined (weighted mean): best cell x = {bx:.3f} m, y = {by:.3f} m, ERS = {float(c.ers.max()):.3f}; "
                 f"minimum over the targets: best x = {float(c.x[ix]):.3f} m, y = {float(c.y[iy]):.3f} m, "
                 f"ERS = {float(tm.minimum[iy, ix]):.3f}")
    lines.append(f"seconds: {c.seconds:.2f}; map: {paths['map']}; heatmap: {paths['heatmap']}")
    return "\n".join(lines)


def _summary(result, paths: dict[str, Path]) -> str:
    import numpy as np

    m = result.map
    ny, nx = m.shape
    iy, ix = np.unravel_index(int(np.argmax(m.ers)), m.ers.shape)
    cdgt_max = int(m.cdgt.max()) if m.cdgt is not None and m.cdgt.size else 0
    lines = [
        f"cells:        {nx} x {ny}",
        f"max CDGT:     {cdgt_max} (empty scene: {m.cdgt_max_empty})",
        f"best cell:    x = {float(m.x[ix]):.3f} m, y = {float(m.y[iy]):.3f} m, ERS = {float(m.ers[iy, ix]):.3f}",
        f"seconds:      {m.seconds:.1f}" + (" (empty-scene map from cache)" if result.empty_from_cache else ""),
        f"map:          {paths['map']}",
        f"grasps:       {paths['grasps']}",
        f"heatmap:      {paths['heatmap']}",
    ]
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------------
# Commands.
# ---------------------------------------------------------------------------------------------


def _cmd_exact(args: argparse.Namespace) -> int:
    from .exact import ExactOptions, compute_exact

    scene = _load_scene_arg(args.scene, args.cells, args.spacing, args.arm)
    _check_out_dir(args.out)
    _check_arm(scene, _source(args.scene))
    options = ExactOptions()
    if args.planning_time is not None:
        options = replace(options, planning_time=args.planning_time)
    if args.planning_iterations is not None:
        options = replace(options, planning_iterations=args.planning_iterations)
    bars = not args.no_progress and sys.stderr.isatty()  # on a pipe or a log file, no bar's carriage returns
    if len(scene.targets) > 1:
        from .targets import compute_exact_targets

        tm = compute_exact_targets(scene, options, args.seed, args.workers, bars, args.cache_dir)
        paths = _write_target_outputs(args.out, tm, scene)
        print(_targets_summary(tm, paths))
        return 0
    result = compute_exact(
        scene,
        options=options,
        seed=args.seed,
        workers=args.workers,
        progress=bars,
        cache_dir=args.cache_dir,
    )
    if result.map.cdgt_max_empty == 0:
        _warn_no_base(_source(args.scene), scene, "ERS")
    _warn_ring_cut(_source(args.scene), scene, result.empty_cdgt)
    paths = _write_outputs(args.out, result, scene)
    print(_summary(result, paths))
    return 0




def _warn_ring_cut(source: str, scene, empty_cdgt, what: str = "empty-scene CDGT", fmt: str = "{:.0f}") -> str | None:
    """Print :func:`~ease_of_reach.estimate.ring_cut_warning` of these (a ``warning:`` line after the scene's
    file ``source``) and return it, or None."""
    from .estimate import ring_cut_warning

    line = ring_cut_warning(scene, empty_cdgt, what, fmt)
    if line is not None:
        print(f"{PROG}: warning: {source}: {line}", file=sys.stderr)
    return line


def _warn_no_base(source: str, scene, what: str) -> None:
    """The ``warning:`` line of a map (``what``: "ERS" or "ERS_est") that is 0 everywhere because no base of
    the grid reaches the target, even with nothing on the table."""
    from .estimate import grid_reach_words

    print(f"{PROG}: warning: {source}: grid.cells, grid.spacing, arm.base_height: from no base of the grid does the "
          f"arm reach the target, even with nothing on the table: every {what} is 0 ({grid_reach_words(scene)}); a wider "
          "grid, or another arm.base_height", file=sys.stderr)


def _warn_grid_below_verify(source: str, scene, checks: list[dict]) -> None:
    """A ``warning:`` line for each exact check (``verify``'s dicts, one per target) whose CDGT at the chosen
    base exceeds the ERS's denominator, the empty scene's largest CDGT at the bases of the grid's spacing
    within the arm's reach (:func:`~ease_of_reach.exact.engine.reach_grid`): the chosen base, between those
    bases, reaches more than any of them, so that ERS is above 1 (or, with a denominator of 0, none)."""
    for c in checks:
        if c["cdgt"] > c["cdgt_max_empty"]:
            what = "" if c.get("index") is None else f"target {c['index']}: "
            print(f"{PROG}: warning: {source}: grid.cells, grid.spacing: {what}the exact check finds CDGT {c['cdgt']} "
                  f"at the chosen base, more than the empty scene's largest ({c['cdgt_max_empty']}, the ERS's "
                  f"denominator) at the bases {scene.grid.spacing:g} m apart within the arm's reach of the target "
                  "(the grid's cells and, where the grid is smaller than the reach, the same lattice beyond it), "
                  "so the ERS printed is not the paper's; a finer grid.spacing", file=sys.stderr)


def _verify_line(prefix: str, v: dict) -> str:
    """``verify: ... exact CDGT c of m (ERS e)``, or, where the denominator is 0 (the empty scene reaches
    the target from no base of the grid's spacing within the arm's reach), the CDGT and no ERS."""
    if not v["cdgt_max_empty"]:
        return (f"{prefix}exact CDGT {v['cdgt']}, no ERS: the empty scene reaches the target from no base of the "
                "grid's spacing (grid.spacing) within the arm's reach")
    return f"{prefix}exact CDGT {v['cdgt']} of {v['cdgt_max_empty']} (ERS {v['ers']:.2f})"


def _cmd_dataset(args: argparse.Namespace) -> int:
    from .blocking.dataset import DatasetConfig, run_dataset
    from .exact import ExactOptions

    from .training import min_samples

    if args.samples < min_samples():  # the fewest `ers train` learns from: checked here, where N is chosen
        raise ErsError(f"--samples: {args.samples}: a dataset needs at least {min_samples()} samples to train a "
                       f"model on ({min_samples('eq4')} for the paper's Eq. 4, ers train --kind eq4)")
    _check_out_dir(args.out)
    options = ExactOptions()
    if args.planning_time is not None:
        options = replace(options, planning_time=args.planning_time)
    config = DatasetConfig(samples=args.samples, seed=args.seed, cells=args.cells, spacing=args.spacing,
                           options=options, arm=_arm_value(args.arm))
    try:
        base = config.base_scene()  # a grid the scene model rejects fails here, naming the field
    except ErsError as exc:
        raise ErsError(f"--cells/--spacing: {exc}") from None
    _check_arm(base)
    from .arm.catalog import describe_arm
    from .arm.opening import check_target_fits, hand_opening
    from .training import training_target

    target = training_target(base.arm.name)  # a hand the training cup does not fit: a narrower cup
    if target is not None:
        config = replace(config, target=target)
        base = config.base_scene()
        if not args.no_progress:
            print(f"ers: the training cup (0.08 m across) does not fit the {describe_arm(base.arm.name).name} arm's "
                  f"open hand ({hand_opening(base.arm.name):.3g} m): the samples stand around a cup of radius "
                  f"{float(target['radius']):g} m", file=sys.stderr)
    check_target_fits(base, "dataset")  # the dataset's cup fits the arm's hand
    cache_dir = os.fspath(args.cache_dir.resolve()) if args.cache_dir is not None else None
    result = run_dataset(args.out, config, workers=args.workers, scheduler=args.scheduler,
                         resume=args.resume, progress=not args.no_progress, cache_dir=cache_dir)
    where = "local processes" if args.scheduler is None else (
        "a local Dask cluster" if args.scheduler == "local" else f"the Dask cluster at {args.scheduler}")
    out = Path(result["out"])
    print(f"dataset: {result['done']} of {result['samples']} samples done in {out} "
          f"({result['computed']} computed now in {result['seconds']:.1f} s on {where}; "
          f"{result['done'] - result['computed']} were already there); "
          f"samples in {out / 'samples'}, settings and index in {out / 'manifest.json'}.")
    return 0


def _model_arg(path, scene=None, source: str | None = None):
    """The model of ``--model``: a file, or ``recheck`` / ``eq4`` for one shipped for the scene's arm
    (None or ``recheck``: the arm's default, for an arm with no shipped model the one
    :func:`~ease_of_reach.training.model_for_arm` trains on first use). With ``source`` (the scene's file), the model is made ready for each of
    the scene's targets now (its own empty map computed if needed), a problem named after that file."""
    from .estimate import MODEL_WORDS, estimator, load_model, shipped_model_path

    arm = scene.arm.name if scene is not None else None
    # 'recheck' (or 'directional') names the default estimator, as no --model does (README): for an arm
    # with no shipped model that is the model trained on first use, not a refusal
    default = path is None or (MODEL_WORDS.get(str(path)) == "recheck" and not Path(path).exists())
    if default and arm is not None and not shipped_model_path(arm).is_file():
        from .training import model_for_arm

        path = model_for_arm(arm)  # an arm with no model: trained once on first use, then cached
    model = load_model(path, arm=arm)  # also 'recheck' / 'eq4' (estimate.MODEL_WORDS): the arm's shipped one
    if scene is not None and source is not None:
        for sc in ([scene] if len(scene.targets) == 1 else [scene.for_target(i) for i in range(len(scene.targets))]):
            try:
                estimator(model, scene=sc)
            except ErsError as exc:
                msg = str(exc)
                raise ErsError(msg if msg.startswith(("--model", "/")) else f"{source}: {msg}") from None
    return model


def _write_json_atomic(path: Path, obj) -> None:
    import json

    from .fileio import atomic_write_text

    atomic_write_text(path, json.dumps(obj, indent=1) + "\n")


def _warn_training_mismatch(scene, source: str | None = None) -> None:
    """One ``warning:`` line on stderr per way the scene leaves the models' training geometry, after the
    scene's file ``source`` (None: none), as every other warning about a scene's field."""
    from .estimate import training_mismatch

    for w in training_mismatch(scene):
        print(f"{PROG}: warning: " + ("" if source is None else f"{source}: ") + w, file=sys.stderr)


def _cmd_estimate(args: argparse.Namespace) -> int:
    from .estimate import estimate, off_cells_warning
    from .plots import plot_heatmap

    t0 = time.perf_counter()
    scene = _load_scene_arg(args.scene, args.cells, args.spacing, args.arm)
    _check_out_dir(args.out)
    model = _model_arg(args.model, scene, _source(args.scene))  # a refusal first, alone
    _warn_training_mismatch(scene, _source(args.scene))
    if len(scene.targets) > 1:
        from .targets import estimate_targets

        tm = estimate_targets(scene, model, provenance=True)
        print(_targets_summary(tm, _write_target_outputs(args.out, tm, scene)))
        return 0
    m = estimate(scene, model, provenance=True)
    cut = _warn_ring_cut(_source(args.scene), scene, m.ers, "ERS_est", "{:.2f}")
    if cut is not None:  # map.json's warnings: every warning of the scene printed
        m.meta["warnings"] = [*m.meta.get("warnings", []), cut]
    # every ERS_est 0, and not for the obstacles (the empty scene's too): no base of the grid reaches the target
    if float(m.ers.max()) == 0.0 and (not scene.obstacles or float(estimate(scene.empty(), model).ers.max()) == 0.0):
        _warn_no_base(_source(args.scene), scene, "ERS_est")
    elif (off := off_cells_warning(scene, model)) is not None:  # (a grid no base of which reaches: said above)
        print(f"{PROG}: warning: {_source(args.scene)}: {off}", file=sys.stderr)
        m.meta["warnings"] = [*m.meta.get("warnings", []), off]
    args.out.mkdir(parents=True, exist_ok=True)
    m.save(args.out / "map.json")
    plot_heatmap(m, scene, args.out / "heatmap.png")
    bx, by = m.argmax_xy()
    total = time.perf_counter() - t0
    # the estimate's own time, and what this command paid in all where it is more (the model read, a new
    # target's own empty map computed once and cached, the figure)
    took = f"{m.seconds * 1e3:.2f} ms" + (f" ({total:.2f} s in all)" if total > 2 * m.seconds + 0.5 else "")
    print(f"estimate: best cell x = {bx:.3f} m, y = {by:.3f} m, ERS_est = {float(m.ers.max()):.3f}; "
          f"{took}; map: {args.out / 'map.json'}; heatmap: {args.out / 'heatmap.png'}")
    return 0


def _cmd_place(args: argparse.Namespace) -> int:
    from .estimate import estimate
    from .placement import PlacementOptions, place_report
    from .plots import plot_placement

    scene = _load_scene_arg(args.scene, args.cells, args.spacing, args.arm)
    _check_out_dir(args.out)
    model = _model_arg(args.model, scene, _source(args.scene))  # a refusal first, alone
    _warn_training_mismatch(scene, _source(args.scene))
    opts = PlacementOptions() if args.sigma is None else replace(PlacementOptions(), localisation_sigma=args.sigma)
    if args.distance_weight is not None:
        if scene.wheelchair.start is None:
            raise ErsError("place: --distance-weight: the scene has no wheelchair.start (nothing to drive from)")
        opts = replace(opts, distance_weight=args.distance_weight)
    try:
        report = place_report(scene, opts, model, verify=args.verify, rerank=args.rerank, seed=args.seed,
                              objective=args.objective)
    except ErsError as exc:  # a problem of the scene's start pose or room: named after the scene's file
        msg = str(exc)
        raise ErsError(f"{_source(args.scene)}: {msg}" if msg.startswith(("wheelchair.", "room.")) else msg) from None
    result = report.placement
    multi = len(scene.targets) > 1
    if multi:
        from .targets import estimate_targets

        tm = estimate_targets(scene, model)
        est = tm.combined if args.objective == "weighted" else replace(tm.combined, ers=tm.minimum)
    else:
        est = estimate(scene, model)
        if report.ring_cut is not None:
            print(f"{PROG}: warning: {_source(args.scene)}: {report.ring_cut}", file=sys.stderr)
    args.out.mkdir(parents=True, exist_ok=True)
    _write_json_atomic(args.out / "place.json", report.to_dict())  # with the warnings printed above
    plot_placement(est, scene, result, args.out / "placement.png")
    if result.best is None and result.drive is not None:
        u = result.best_without_drive
        what = ("no pose reaches the cup at all" if u is None else
                f"the best pose, x = {u.x:.3f} m, y = {u.y:.3f} m, yaw = {u.yaw:.3f} rad (ERS_est {u.ers:.2f}), "
                "is not reachable")
        print(f"place: no pose the wheelchair can drive to from wheelchair.start reaches the cup ({what}); "
              f"see {args.out / 'placement.png'}")
        return 1
    if result.best is None:
        print(f"place: no wheelchair pose can reach the cup in this scene (infeasible); "
              f"see {args.out / 'placement.png'}")
        return 1
    b = result.best
    print(f"place: park the wheelchair at x = {b.x:.3f} m, y = {b.y:.3f} m, yaw = {b.yaw:.3f} rad "
          f"({np.degrees(b.yaw):.0f} deg); arm base at ({b.base_xy[0]:.3f}, {b.base_xy[1]:.3f}) m, "
          f"ERS_est {b.ers:.2f} (robust {b.robust_ers:.2f})"
          + (f", feasible with probability {b.p_feasible:.2f}" if b.p_feasible is not None else ""))
    if multi:
        for t in b.per_target["targets"]:
            print(f"  target {t['index']} (weight {t['weight']:g}): ERS_est {t['ers']:.2f} (robust {t['robust_ers']:.2f})")
        print(f"  objective {args.objective}: weighted ERS_est {b.per_target['ers_weighted']:.2f}, "
              f"minimum {b.per_target['ers_min']:.2f}")
    if report.verify is not None:
        _warn_grid_below_verify(_source(args.scene), scene,
                                report.verify["targets"] if multi else [report.verify])
    if report.verify is not None and multi:
        v = report.verify
        for t in v["targets"]:
            print(_verify_line(f"verify: target {t['index']}: ", t))
        print(f"verify: exact weighted ERS {v['ers_weighted']:.2f}, minimum {v['ers_min']:.2f} at the arm base")
    elif report.verify is not None:
        v = report.verify
        print(_verify_line("verify: ", v) + " at the arm base")
    if result.path is not None:
        print(f"drive: {result.path_length:.2f} m and {np.degrees(result.path_turn):.0f} deg of turning from the start "
              f"({len(result.path)} poses in place.json)")
    for i, p in enumerate(result.runners_up, start=2):
        print(f"  #{i}: x = {p.x:.3f}, y = {p.y:.3f}, yaw = {p.yaw:.3f}; base ({p.base_xy[0]:.3f}, {p.base_xy[1]:.3f}), "
              f"ERS_est {p.ers:.2f} (robust {p.robust_ers:.2f})")  # the robust score ranks them
    print(f"files: {args.out / 'place.json'}, {args.out / 'placement.png'}")
    return 0


def _cmd_train(args: argparse.Namespace) -> int:
    from .training import train

    if args.out.exists() and args.out.is_dir():
        raise ErsError(f"{args.out}: --out: is a directory (give the model file's path)")
    r = train(args.dataset, args.out, span=args.span, centre=args.centre, kind=args.kind, arm=args.arm,
              fine=args.fine, workers=args.workers, progress=not args.no_progress,
              log=None if args.no_progress else (lambda line: print(f"train: {line}", file=sys.stderr, flush=True)))
    for note in r.get("notes", []):
        print(f"train: {note}", file=sys.stderr)
    c = r["comparison"]
    print(f"train: {r['samples']} samples -> {r['model']} ({r['kind']}, {r['seconds']['total']:.1f} s); "
          f"per-sample table {r['samples_csv']}")
    print(f"  Gaussian centre: obstacle rmse {c['mean_rmse_obstacle']:.3f}, cup rmse {c['mean_rmse_cup']:.3f}; "
          f"obstacle-centred fits better in {100 * c['fraction_obstacle_better']:.0f} % of samples")
    return 0


def _cmd_plot_model(args: argparse.Namespace) -> int:
    from .training import plot_model

    notes: list = []
    paths = plot_model(args.model, args.out, args.dataset, notes=notes)
    for n in notes:
        print(f"plot-model: {n}")
    print("plot-model: wrote " + ", ".join(str(p) for p in paths))
    return 0


def _cmd_evaluate(args: argparse.Namespace) -> int:
    from .estimate import training_mismatch
    from .evaluate import evaluate
    from .scene import load_scene

    from .estimate import estimator

    scenes = [load_scene(s).with_arm(args.arm) for s in args.scenes]  # every scene loads before the long work
    from .arm.opening import check_target_fits

    for s, sc in zip(args.scenes, scenes):
        if len(sc.targets) > 1:
            raise ErsError(f"{s}: target: ers evaluate compares one target's maps; this scene has "
                           f"{len(sc.targets)} (evaluate each target's scene, Scene.for_target(i))")
        check_target_fits(sc, s)
    for s, sc in zip(args.scenes, scenes):
        for w in training_mismatch(sc):
            print(f"{PROG}: warning: {s}: {w}", file=sys.stderr)
    _check_out_dir(args.out)
    model = _model_arg(args.model, scenes[0])
    for s, sc in zip(args.scenes, scenes):  # each scene's arm loads, and the model is its arm's
        _check_arm(sc)
        try:
            estimator(model, scene=sc)
        except ErsError as exc:
            raise ErsError(f"{s}: {exc}") from None
    evaluate(args.scenes, args.out, seed=args.seed, workers=args.workers, model=model,
             progress=not args.no_progress, arm=args.arm)
    print((args.out / "summary.md").read_text(), end="")
    print(f"files: {args.out / 'summary.json'}, {args.out / 'summary.md'} and one folder per scene")
    return 0


def _cmd_view(args: argparse.Namespace) -> int:
    from .viewer import serve

    scene = _load_scene_arg(args.scene, None, None, args.arm)
    serve(scene, args.host, args.port, block=not args.no_block, allow_remote=args.allow_remote, seed=args.seed,
          exact_at_start=not args.no_exact, duration=args.duration, log=lambda msg: print(f"view: {msg}", flush=True),
          model=_model_arg(args.model, scene, _source(args.scene)))
    return 0


def _cmd_arms(args: argparse.Namespace) -> int:
    from .arm.catalog import shipped_arm_names
    from .arm.model import get_arm
    from .arm.opening import opening_reading
    from .estimate import shipped_models

    rows = []
    for name in [*shipped_arm_names(), *args.files]:
        arm = get_arm(name)
        arm.load()  # the hulls, and the home's limits and self-collision: a bad file is one line here
        ik = arm.ik()
        models = ", ".join(shipped_models(name))
        if not models:
            from .training import arm_model_path

            models = ("recheck (trained on first use, cached)" if arm_model_path(name).is_file() else
                      "none shipped (ers estimate and ers place train one on first use: docs/ARMS.md)")
        opening, how = opening_reading(name)
        hand = f"hand opening {opening:.3f} m ({how})" if opening is not None else f"hand opening {how}"
        kind, why = arm.ik_choice
        r = arm.spec.redundancy
        searched = ""
        if r is not None:
            also = (", with " + ", ".join(f"{v:.4g}" for v in r.include) + " rad") if r.include else ""
            searched = f", {r.joint} searched every {r.step:g} rad{also}, refined to {r.refine:g}"
        if kind == "analytical":
            solver = "IK analytical (EAIK)"
        else:
            s = arm.spec.ik
            solver = (f"IK numerical ({s.restarts} restarts, seed {s.seed}, up to {s.branches} branches"
                      f"{'; auto: ' + why if why else ''})")
        locked = len(arm.locked) if kind == "analytical" else 0
        rows.append(f"{arm.name}: {arm.dof} joints ({locked} locked for IK{searched}), {solver}, reach <= {ik.reach_radius:.2f} m, "
                    f"{hand}, models: {models}; {arm.spec.description or arm.source}")
    print("\n".join(rows))
    return 0


def _cmd_scene_from_points(args: argparse.Namespace) -> int:
    from .scan import ScanOptions, write_scan_scene

    if args.resolution < 0.002 or args.resolution > 0.1:
        raise ErsError(f"--resolution: must be in [0.002, 0.1] m (got {args.resolution:g})")
    if args.out.exists() and args.out.is_dir():
        raise ErsError(f"{args.out}: --out: is a folder (a scene file name is expected)")
    r = write_scan_scene(args.scan, args.out, args.target, args.obstacles, ScanOptions(resolution=args.resolution))
    t = r.scene["target"]
    print(f"table: top at {r.table_height:.3f} m ({r.table_points} points); target: radius {t['radius']:.3f} m, "
          f"height {t['height']:.3f} m at ({t['position'][0]:.3f}, {t['position'][1]:.3f}) ({r.target_points} points); "
          f"{r.clusters - 1} other object(s) as {args.obstacles}")
    print(f"scene: {args.out}")
    return 0


def _cmd_report(args: argparse.Namespace) -> int:
    from .report import write_report

    out = write_report(args.run_dir, args.out)
    print(f"report: {out}")
    return 0


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread as Ctrl-C is: every ``finally`` runs (temporary files are
    removed, worker processes stopped), and ``except Exception`` does not swallow it."""


def _on_sigterm(signum, frame):
    raise Terminated()


def _catch_sigterm():
    """Handle SIGTERM as :class:`Terminated` (main thread only); returns the previous handler."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        return None
    return signal.signal(signal.SIGTERM, _on_sigterm)


def _restore_sigterm(previous) -> None:
    import signal

    if previous is not None:
        signal.signal(signal.SIGTERM, previous)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``ers`` console script; returns the exit code."""
    parser = build_parser()
    try:
        # bad arguments: argparse prints usage + message naming the option (an unknown option: the command's usage)
        args, extra = parser.parse_known_args(argv)
        if extra:
            commands = getattr(args, "_commands", None) or {}
            words = list(sys.argv[1:] if argv is None else argv)
            cmd = getattr(args, "command", None)
            # the command's usage when every unknown word follows the command's name, else the top level's
            after = cmd in words and all(w in words[words.index(cmd) + 1:] for w in extra)
            ((commands.get(cmd) if after else None) or parser).error(f"unrecognized arguments: {' '.join(extra)}")
    except SystemExit as exc:  # --help/--version (0) or a usage error (2); return it instead of exiting
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
    import warnings

    def _one_line_warning(message, category, filename, lineno, file=None, line=None):
        print(f"{PROG}: warning: {_one_line(message)}", file=sys.stderr)

    previous = _catch_sigterm()
    cache_env = os.environ.get("ERS_CACHE_DIR")
    try:
        _remove_stale_out_temps(getattr(args, "out", None))
        if getattr(args, "cache_dir", None) is not None and args.command in ("estimate", "place"):
            os.environ["ERS_CACHE_DIR"] = os.fspath(args.cache_dir.resolve())  # this command's and its workers'
        from .exact.executor import bars_drawn

        # --no-progress: no bar anywhere in the command (a first use's training, a new target's maps)
        with warnings.catch_warnings(), bars_drawn(not getattr(args, "no_progress", False)):
            warnings.showwarning = _one_line_warning  # e.g. a large point cloud downsampled
            return args.func(args)
    except ErsError as exc:
        print(f"{PROG}: error: {_one_line(exc)}", file=sys.stderr)
        return 2
    except Terminated:
        print(f"{PROG}: terminated (SIGTERM)", file=sys.stderr)
        return 143
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130
    finally:
        _restore_sigterm(previous)
        if getattr(args, "cache_dir", None) is not None and args.command in ("estimate", "place"):
            if cache_env is None:  # (main called in a process that goes on: its own setting back)
                os.environ.pop("ERS_CACHE_DIR", None)
            else:
                os.environ["ERS_CACHE_DIR"] = cache_env


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
