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
line ``ers: error: ...`` on stderr, no traceback), 130 interrupted (Ctrl-C).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import tempfile
from dataclasses import replace
from pathlib import Path
from typing import Callable, Sequence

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


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number (got {text!r})") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be a finite number (got {text!r})")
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


def build_parser() -> argparse.ArgumentParser:
    """The ``ers`` argument parser."""
    parser = argparse.ArgumentParser(
        prog=PROG,
        description="Ease-of-Reach Score (ERS) of a wheelchair-mounted Kinova JACO "
        "(Abolghasemi, Rahmatizadeh, Behal and Bölöni, AAAI).",
    )
    parser.add_argument("--version", action="version", version=f"{PROG} {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True

    from .exact import ExactOptions

    default_planning_time = ExactOptions().planning_time
    p = sub.add_parser(
        "exact",
        help="brute-force CDGT/ERS map of a scene (the paper's ground truth)",
        description="Compute the exact CDGT and ERS over the scene's grid of arm base positions and write "
        "DIR/map.json, DIR/grasps.jsonl and DIR/heatmap.png (only once everything succeeded).",
    )
    p.add_argument("scene", metavar="SCENE",
                   help="scene file (.yaml/.yml/.json), or the word 'default' for the embedded default scene")
    p.add_argument("--out", required=True, metavar="DIR", type=Path, help="output folder (created if missing)")
    p.add_argument("--workers", type=positive_int, default=None, metavar="N",
                   help="worker processes (default: all cores)")
    p.add_argument("--seed", type=nonnegative_int, default=0, metavar="S", help="planner seed (default: 0)")
    p.add_argument("--planning-time", type=_positive_float, default=None, metavar="SECONDS",
                   help=f"RRT-Connect budget per query in seconds (default: {default_planning_time:g})")
    p.add_argument("--cells", type=positive_int, default=None, metavar="N",
                   help="override the scene's grid.cells (cells along x and along y)")
    p.add_argument("--spacing", type=_positive_float, default=None, metavar="M",
                   help="override the scene's grid.spacing (m between cell centres)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    p.add_argument("--cache-dir", type=Path, default=None, metavar="DIR",
                   help="cache of empty-scene maps (default: $ERS_CACHE_DIR or ~/.cache/ease_of_reach)")
    p.set_defaults(func=_cmd_exact)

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
    d.add_argument("--samples", type=positive_int, required=True, metavar="N", help="number of samples")
    d.add_argument("--out", required=True, metavar="DIR", type=Path,
                   help="dataset folder (created if missing; written by this process, also with --scheduler)")
    d.add_argument("--workers", type=positive_int, default=None, metavar="W",
                   help="local worker processes, or the workers of --scheduler local (default: all cores)")
    d.add_argument("--scheduler", type=_scheduler_address, default=None, metavar="ADDRESS",
                   help="run on Dask: 'local' (a LocalCluster of W single-threaded workers) or the address "
                   "of a running scheduler, e.g. tcp://host:8786 (default: local processes, no Dask)")
    d.add_argument("--resume", action="store_true",
                   help="continue the dataset in DIR (same settings), computing only the missing samples")
    d.add_argument("--seed", type=nonnegative_int, default=dflt.seed, metavar="S",
                   help=f"seed of the obstacles and the planner (default: {dflt.seed})")
    d.add_argument("--cells", type=positive_int, default=dflt.cells, metavar="C",
                   help=f"grid cells along x and along y (default: {dflt.cells})")
    d.add_argument("--spacing", type=_positive_float, default=dflt.spacing, metavar="M",
                   help=f"m between cell centres (default: {dflt.spacing:g})")
    d.add_argument("--planning-time", type=_positive_float, default=None, metavar="SECONDS",
                   help=f"RRT-Connect budget per query in seconds (default: {default_planning_time:g})")
    d.add_argument("--cache-dir", type=Path, default=None, metavar="DIR",
                   help="cache of empty-scene maps, read by every worker (default: $ERS_CACHE_DIR or "
                   "~/.cache/ease_of_reach)")
    d.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    d.set_defaults(func=_cmd_dataset)
    return parser


# ---------------------------------------------------------------------------------------------
# Helpers.
# ---------------------------------------------------------------------------------------------


def _load_scene_arg(text: str, cells: int | None, spacing: float | None):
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
    return scene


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


def _file_mode() -> int:
    """The mode a plain ``open(path, "w")`` would give a new file under the current umask."""
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


def _write_outputs(out: Path, result, scene) -> dict[str, Path]:
    """Write map.json, grasps.jsonl and heatmap.png: all to temporary names first, then rename."""
    import json

    from .plots import plot_heatmap

    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ErsError(f"{out}: --out: cannot create directory: {exc.strerror or exc}") from None
    final = {
        "map": out / "map.json",
        "grasps": out / "grasps.jsonl",
        "heatmap": out / "heatmap.png",
    }
    temps: dict[str, Path] = {}
    try:
        try:
            for key, path in final.items():
                fd, tmp = tempfile.mkstemp(dir=out, prefix=f".{path.stem}.", suffix=f".tmp{path.suffix}")
                os.close(fd)
                temps[key] = Path(tmp)
            temps["map"].write_text(json.dumps(result.map.to_dict(), indent=1) + "\n", encoding="utf-8")
            temps["grasps"].write_text(result.grasps_jsonl(), encoding="utf-8")
            plot_heatmap(result.map, scene, temps["heatmap"])
            mode = _file_mode()
            for key in final:
                os.chmod(temps[key], mode)  # mkstemp creates 0600; give the usual umask-based mode
            for key in final:
                os.replace(temps[key], final[key])
        except OSError as exc:
            raise ErsError(f"{out}: cannot write output: {exc.strerror or exc}") from None
    finally:
        for tmp in temps.values():
            try:
                tmp.unlink()
            except FileNotFoundError:
                pass
            except OSError:
                pass
    return final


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

    scene = _load_scene_arg(args.scene, args.cells, args.spacing)
    _check_out_dir(args.out)
    options = ExactOptions()
    if args.planning_time is not None:
        options = replace(options, planning_time=args.planning_time)
    result = compute_exact(
        scene,
        options=options,
        seed=args.seed,
        workers=args.workers,
        progress=not args.no_progress,
        cache_dir=args.cache_dir,
    )
    paths = _write_outputs(args.out, result, scene)
    print(_summary(result, paths))
    return 0


def _cmd_dataset(args: argparse.Namespace) -> int:
    from .blocking.dataset import DatasetConfig, run_dataset
    from .exact import ExactOptions

    _check_out_dir(args.out)
    options = ExactOptions()
    if args.planning_time is not None:
        options = replace(options, planning_time=args.planning_time)
    config = DatasetConfig(samples=args.samples, seed=args.seed, cells=args.cells, spacing=args.spacing,
                           options=options)
    try:
        config.base_scene()  # a grid the scene model rejects fails here, naming the field
    except ErsError as exc:
        raise ErsError(f"--cells/--spacing: {exc}") from None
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


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``ers`` console script; returns the exit code."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)  # bad arguments: argparse prints usage + message naming the option
    except SystemExit as exc:  # --help/--version (0) or a usage error (2); return it instead of exiting
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
    try:
        return args.func(args)
    except ErsError as exc:
        print(f"{PROG}: error: {_one_line(exc)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
