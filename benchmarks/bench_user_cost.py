"""What one ERS estimate costs a user: both shipped estimators timed the same way, and the CLI's wall time.

    nice -n 10 .venv/bin/python benchmarks/bench_user_cost.py [--scene benchmarks/scenes/scene7.yaml]
                                                             [--repeat 20] [--cli-repeat 3] [--out FILE.json]

For the per-direction estimate (the default) and the paper's Eq. 4 (``--model eq4``), on one scene
(default: Table 1's scene 7, 8 obstacles, 20 x 20 cells), the seconds of one ``estimate()``:

* **first call of a process**: a fresh Python process that has imported the package calls
  ``estimate()`` once (it loads the model file and, per-direction, builds the arm's grasp checker);
* **new scene**: a scene no memo of the estimate has seen (every obstacle moved by 0.1 µm,
  ``evaluate.shifted``), in a process that has estimated once;
* **one obstacle moved**: the previous scene with one obstacle moved (the others memoised);
* **same scene again**: every memo warm (what ``ers evaluate`` reported before);
* **``ers estimate`` wall time**: the command end to end (Python start, imports, model, map.json and
  heatmap.png written), in a fresh process each time.

The in-process rows are the median of ``--repeat`` calls (the first-call row of three fresh processes,
the CLI of ``--cli-repeat``). Prints a Markdown table (for docs/BENCHMARKS.md) with the machine, the
date and the load average; ``--out`` also writes the raw times as JSON. About a minute.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from datetime import date
from pathlib import Path

DEFAULT_SCENE = Path(__file__).resolve().parent / "scenes" / "scene7.yaml"

FIRST_CALL = """
import sys, time
from ease_of_reach.estimate import estimate, load_model, shipped_model_path
from ease_of_reach.scene import load_scene
scene = load_scene(sys.argv[1])
t = time.perf_counter()
model = None if sys.argv[2] == "recheck" else load_model(shipped_model_path(kind="eq4"))
estimate(scene, model)
print(time.perf_counter() - t)
"""


def fmt(seconds: float) -> str:
    if seconds >= 1.0:
        return f"{seconds:.2f} s"
    if seconds >= 1e-3:
        return f"{seconds * 1e3:.1f} ms"
    return f"{seconds * 1e3:.2f} ms"


def ers_command() -> list[str]:
    """The ``ers`` console script of this interpreter's environment (else ``python -m ease_of_reach.cli``)."""
    ers = Path(sys.executable).with_name("ers")
    return [str(ers)] if ers.is_file() else [sys.executable, "-m", "ease_of_reach.cli"]


def main(argv=None) -> int:
    from ease_of_reach.estimate import load_model, shipped_model_path
    from ease_of_reach.evaluate import estimate_timings
    from ease_of_reach.scene import load_scene

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scene", type=Path, default=DEFAULT_SCENE, help="scene file (default: scene7, 8 obstacles)")
    ap.add_argument("--repeat", type=int, default=20, help="timed calls per in-process row (default 20)")
    ap.add_argument("--cli-repeat", type=int, default=3, help="runs of `ers estimate` (default 3)")
    ap.add_argument("--out", type=Path, default=None, metavar="FILE.json", help="also write the raw times here")
    args = ap.parse_args(argv)
    scene = load_scene(args.scene)

    env = dict(os.environ)
    results = {}
    for kind in ("recheck", "eq4"):
        first = [float(subprocess.run([sys.executable, "-c", FIRST_CALL, str(args.scene), kind], check=True,
                                      capture_output=True, text=True, env=env).stdout.split()[-1])
                 for _ in range(3)]
        model = None if kind == "recheck" else load_model(shipped_model_path(kind="eq4"))
        t = estimate_timings(scene, model, repeat=args.repeat)
        cli = []
        for _ in range(args.cli_repeat):
            with tempfile.TemporaryDirectory() as out:
                cmd = ers_command() + ["estimate", str(args.scene), "--out", out] + (["--model", "eq4"] if kind == "eq4"
                                                                                      else [])
                s = time.perf_counter()
                subprocess.run(cmd, check=True, capture_output=True, env=env)
                cli.append(time.perf_counter() - s)
        results[kind] = {"first_call": first, "new_scene": t["new_scene"], "one_moved": t["one_moved"],
                         "same_scene": t["same_scene"], "cli_wall": cli}

    machine = {"platform": platform.platform(), "processor": platform.processor() or platform.machine(),
               "cores": os.cpu_count(), "python": platform.python_version()}
    load = os.getloadavg()
    cells = scene.grid.cells
    print(f"ERS_est, what a user pays; scene {args.scene.name} ({len(scene.obstacles)} obstacles, {cells} x {cells} "
          f"cells); {machine['platform']}, {machine['processor']}, {machine['cores']} cores, Python "
          f"{machine['python']}; {date.today()}; load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")
    print()
    print("| one estimate | grasp re-check (default) | Eq. 4 (`--model eq4`) |")
    print("|---|---|---|")
    d, e = results["recheck"], results["eq4"]
    rows = [("first call of a process (model loaded, checker built)", "first_call", f"median of 3 processes"),
            ("a new scene (no memo of it or its obstacles)", "new_scene", f"median of {args.repeat}"),
            ("one obstacle moved (the others memoised)", "one_moved", f"median of {args.repeat}"),
            ("the same scene again (every memo warm)", "same_scene", f"median of {args.repeat}"),
            ("`ers estimate` wall time, end to end", "cli_wall", f"median of {args.cli_repeat} runs")]
    for name, key, how in rows:
        def cell(r):
            v = r[key]
            if v is None:
                return "n/a"
            return fmt(statistics.median(v) if isinstance(v, list) else v)
        print(f"| {name} ({how}) | {cell(d)} | {cell(e)} |")
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps({"date": str(date.today()), "machine": machine, "load_average": load,
                                        "scene": str(args.scene), "results": results}, indent=1) + "\n")
        print(f"\nraw times: {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
