"""Fidelity of ``ers scene-from-points``: scans sampled from the benchmark scenes, turned back into scenes.

For each scene: a synthetic scan (:func:`ease_of_reach.scan.sample_scan`: table top, floor, every
surface of the cup and obstacles about every 5 mm, Gaussian noise of 2 mm per axis), the recovered
scene (obstacles as their points, and as boxes), and the exact maps of both compared with the
original's: the recovered table and cup, the ARE of the recovered map against the original's (Eqs.
10-11, the recovered map in the estimate's place), the cells where the recovered map is above the
original (never expected: the recovered obstacles contain the true ones), and the placement quality
(the original's exact ERS at the recovered map's best base over the original's best).

    python benchmarks/bench_scan.py [--scenes benchmarks/scenes/scene*.yaml] [--workers 2] [--out runs/bench_scan.json]
"""

from __future__ import annotations

import argparse
import glob
import json
import os
import platform
import tempfile
import time
from pathlib import Path

import numpy as np
import trimesh

from ease_of_reach.exact import compute_exact
from ease_of_reach.metrics import accuracy
from ease_of_reach.scan import sample_scan, write_scan_scene
from ease_of_reach.scene import load_scene


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", nargs="*", default=sorted(glob.glob("benchmarks/scenes/scene*.yaml")))
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--noise", type=float, default=0.002)
    ap.add_argument("--out", type=Path, default=Path("runs/bench_scan.json"))
    args = ap.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for path in args.scenes:
            sc = load_scene(path)
            name = Path(path).stem
            pts = sample_scan(sc, noise=args.noise, seed=1)
            scan = Path(tmp) / f"{name}.ply"
            trimesh.PointCloud(pts).export(scan)
            orig = compute_exact(sc, workers=args.workers).map
            for mode in ("points", "boxes"):
                t0 = time.perf_counter()
                out = Path(tmp) / f"{name}-{mode}.yaml"
                write_scan_scene(scan, out, target_xy=sc.target.position, obstacles=mode)
                t_scan = time.perf_counter() - t0
                rec = load_scene(out)
                t0 = time.perf_counter()
                m = compute_exact(rec, workers=args.workers).map
                t_exact = time.perf_counter() - t0
                acc = accuracy(m.ers, orig.ers)
                iy, ix = np.unravel_index(int(np.argmax(m.ers)), m.ers.shape)
                quality = float(orig.ers[iy, ix] / orig.ers.max()) if orig.ers.max() > 0 else float("nan")
                row = {"scene": name, "mode": mode, "points": int(len(pts)), "scan_s": round(t_scan, 2),
                       "exact_s": round(t_exact, 1),
                       "table_dz_mm": round(1000 * (rec.table.height - sc.table.height), 1),
                       "target_dxy_mm": round(1000 * float(np.hypot(*np.subtract(rec.target.position, sc.target.position))), 1),
                       "target_dr_mm": round(1000 * (rec.target.radius - sc.target.radius), 1),
                       "target_dh_mm": round(1000 * (rec.target.height - sc.target.height), 1),
                       "obstacles": len(rec.primitive_obstacles), "true_obstacles": len(sc.obstacles),
                       "are": round(acc.are, 4), "cells_above": int((m.cdgt > orig.cdgt).sum()),
                       "cdgt_sum": int(m.cdgt.sum()), "true_cdgt_sum": int(orig.cdgt.sum()),
                       "placement_quality": round(quality, 3)}
                rows.append(row)
                print(json.dumps(row), flush=True)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    meta = {"date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "machine": platform.processor() or platform.machine(),
            "cores": os.cpu_count(), "noise_m": args.noise}
    args.out.write_text(json.dumps({"meta": meta, "rows": rows}, indent=1) + "\n")
    print("| scene | obstacles as | table Δz (mm) | cup Δxy / Δr / Δh (mm) | objects found | ARE | cells above | placement quality | scan s | exact s |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['scene']} | {r['mode']} | {r['table_dz_mm']} | {r['target_dxy_mm']} / {r['target_dr_mm']} / "
              f"{r['target_dh_mm']} | {r['obstacles']} ({r['true_obstacles']}) | {r['are']:.3f} | {r['cells_above']} | "
              f"{r['placement_quality']:.2f} | {r['scan_s']} | {r['exact_s']} |")


if __name__ == "__main__":
    main()
