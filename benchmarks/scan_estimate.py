"""The estimate of a scanned scene against the exact map of that scene, with this code and another's.

    nice -n 5 .venv/bin/python benchmarks/scan_estimate.py [--scenes benchmarks/scenes/scene*.yaml] [--workers 2]
        [--old-src ../other/src]

For each scene: a synthetic scan (:func:`ease_of_reach.scan.sample_scan`, seed 1, 2 mm noise), the scene
``ers scene-from-points`` makes of it (its obstacles a ``points`` cloud), that scene's exact map (the
ground truth: the engine checks the cloud's voxels) and the default estimate of it, with this code and,
with ``--old-src``, another checkout's (its ``src``, in a process of its own): ARE (Eq. 11), Type 1/2/3
cells, the CDGT summed over the cells (estimate and exact) and the shapes the estimate read. Prints a
Markdown table and the means.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ONE = """
import json, sys
from ease_of_reach.estimate import estimate
from ease_of_reach.scene import load_scene
scan = load_scene(sys.argv[1])
est = estimate(scan, None)
json.dump({"ers": est.ers.tolist(), "cmax": est.cdgt_max_empty, "shapes": len(scan.for_estimate().obstacles)},
          open(sys.argv[2], "w"))
"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", nargs="+", default=sorted(str(p) for p in (HERE / "scenes").glob("scene[1-7].yaml")))
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--old-src", default=None)
    args = ap.parse_args()
    import trimesh

    from ease_of_reach.errors import ErsError
    from ease_of_reach.exact import compute_exact
    from ease_of_reach.metrics import accuracy
    from ease_of_reach.scan import sample_scan, write_scan_scene
    from ease_of_reach.scene import load_scene

    codes = {"this": str(HERE.parent / "src")}
    if args.old_src:
        codes = {"old": str(Path(args.old_src).resolve()), **codes}
    print(f"{platform.platform()}, {os.cpu_count()} cores; {datetime.now(timezone.utc):%Y-%m-%d %H:%M} UTC; "
          f"load {os.getloadavg()[0]:.2f}\n")
    print("| scene | exact CDGT sum | " + " | ".join(f"{c}: shapes, est sum, ARE, T1/T2/T3" for c in codes) + " |")
    print("|---|---|" + "---|" * len(codes))
    ares = {c: [] for c in codes}
    with tempfile.TemporaryDirectory() as tmp:
        for path in args.scenes:
            scene = load_scene(path)
            ply, out = Path(tmp) / f"{Path(path).stem}.ply", Path(tmp) / f"{Path(path).stem}.yaml"
            trimesh.PointCloud(sample_scan(scene, noise=0.002, seed=1)).export(ply)
            try:
                write_scan_scene(ply, out, tuple(scene.target.position))
            except ErsError as exc:  # the scan turned into no valid scene: say so, go on
                print(f"| {Path(path).stem} | not a scene: {exc} |" + " |" * len(codes))
                continue
            exact = compute_exact(load_scene(out), workers=args.workers).map
            row = []
            for c, src in codes.items():
                res = Path(tmp) / f"{c}.json"
                subprocess.run([sys.executable, "-c", ONE, str(out), str(res)], check=True,
                               env={**os.environ, "PYTHONPATH": src}, stderr=subprocess.DEVNULL)
                got = json.loads(res.read_text())
                ers = np.array(got["ers"])
                a = accuracy(ers, exact.ers)
                ares[c].append(a.are)
                row.append(f"{got['shapes']}, {(ers * got['cmax']).sum():.0f}, {a.are:.4f}, {a.type1}/{a.type2}/{a.type3}")
            print(f"| {Path(path).stem} | {exact.cdgt.sum():.0f} | " + " | ".join(row) + " |", flush=True)
    print("\nmean ARE: " + ", ".join(f"{c} {np.mean(v):.4f}" for c, v in ares.items()))


if __name__ == "__main__":
    main()
