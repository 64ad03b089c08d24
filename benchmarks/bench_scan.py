"""Fidelity of ``ers scene-from-points``: scans sampled from the benchmark scenes, turned back into scenes.

For each scene: a synthetic scan (:func:`ease_of_reach.scan.sample_scan`: table top, floor, every
surface of the cup and obstacles about every 5 mm, Gaussian noise of 2 mm per axis), the recovered
scene (obstacles as their points, and as boxes), and the exact maps of both compared with the
original's: the recovered table and cup, the ARE of the recovered map against the original's (Eqs.
10-11, the recovered map in the estimate's place), the cells where the recovered map is above the
original (never expected: the recovered obstacles contain the true ones), and the placement quality
(the original's exact ERS at the recovered map's best base over the original's best).

    python benchmarks/bench_scan.py [--scenes benchmarks/scenes/scene*.yaml] [--workers 2] [--out runs/bench_scan.json]

``--timing``: what a user waits for, a scan to a checked placement (docs/BENCHMARKS.md, "A depth
camera's view, then a placement"). Views of one scene (seeds 1, 2, ...), each run end to end as two
commands, ``ers scene-from-points VIEW.ply --target X,Y`` then ``ers place VIEW.yaml --verify``, an
empty cache (``ERS_CACHE_DIR``) at the first view, the wall and CPU time of each command (its
processes and their children); with ``--old-src DIR`` the same for another checkout's code (its
``src``), the two codes interleaved round by round, and their outputs compared (scene, cloud,
``place.json`` without its timings, the placement's figure pixel by pixel). Then the same views in one
Python process (``write_scan_scene`` -> ``load_scene`` -> ``place_report(verify=True)``, no figure), as
a robot calls it: the time of each view. ``--prime``: the empty cache first given what any earlier run
of the arm leaves in it (``ers place default --verify``, untimed: the arm's hulls and bounds; the
default cup's map is shipped, and a scan's cup is another key), so that the first view pays only for
its new table and cup.

    nice -n 10 python benchmarks/bench_scan.py --timing [--views 2] [--rounds 3] [--old-src ../main/src] [--prime]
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


#: One process, the views one after the other: the Python API a robot calls (argv: src, then VIEW.ply ...).
IN_PROCESS = """
import json, sys, time
t0, c0 = time.perf_counter(), time.process_time()
from ease_of_reach.scan import write_scan_scene
from ease_of_reach.scene import load_scene
from ease_of_reach.placement import place_report
rows = [{"view": "imports", "wall_s": time.perf_counter() - t0, "cpu_s": time.process_time() - c0}]
for ply in sys.argv[1:]:
    t0, c0 = time.perf_counter(), time.process_time()
    out = ply[:-4] + "-api.yaml"
    write_scan_scene(ply, out, target_xy=(TX, TY))
    report = place_report(load_scene(out), verify=True)
    b, v = report.placement.best, report.verify
    rows.append({"view": ply, "wall_s": time.perf_counter() - t0, "cpu_s": time.process_time() - c0,
                 "base": [round(float(c), 3) for c in b.base_xy], "ers_est": round(b.ers, 4),
                 "cdgt": v["cdgt"], "cdgt_max_empty": v["cdgt_max_empty"]})
print(json.dumps(rows))
"""


def _timed(cmd: list[str], env: dict) -> tuple[float, float, str]:
    """Run ``cmd``; its wall time (s), the CPU time (s, user + system) of it and its children, stdout."""
    import resource
    import subprocess

    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    r = subprocess.run(cmd, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if r.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)}: exit {r.returncode}: {r.stderr.strip()}")
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime), r.stdout


def _same_outputs(a: Path, b: Path, views: int) -> list[str]:
    """What differs between two runs' outputs (folders of ``viewK.yaml``, clouds, ``placeK/``)."""
    import re

    from PIL import Image

    def norm(x):
        if isinstance(x, dict):
            return {k: norm(v) for k, v in x.items() if "seconds" not in k}
        if isinstance(x, list):
            return [norm(v) for v in x]
        return re.sub(r"/(old|new)/", "/X/", x) if isinstance(x, str) else x

    diffs = []
    for v in range(1, views + 1):
        for f in (f"view{v}.yaml", f"view{v}-obstacles.ply"):
            fa, fb = ((d / f).read_bytes() if (d / f).exists() else b"" for d in (a, b))
            strip = lambda t: re.sub(rb"comment [^\n]*\n", b"", t)  # noqa: E731 - the writer's name
            if strip(fa) != strip(fb):
                diffs.append(f)
        ja, jb = (norm(json.loads((d / f"place{v}" / "place.json").read_text())) for d in (a, b))
        if ja != jb:
            diffs.append(f"place{v}/place.json")
        ia, ib = (np.asarray(Image.open(d / f"place{v}" / "placement.png").convert("RGB")) for d in (a, b))
        if ia.shape != ib.shape or (ia != ib).any():
            diffs.append(f"place{v}/placement.png")
    return diffs


def timing(args) -> None:
    """The ``--timing`` mode (the module's docstring)."""
    import shutil
    import sys

    scene = load_scene(args.scenes[0] if args.scenes else "benchmarks/scenes/scene2.yaml")
    tx, ty = scene.target.position
    ers = str(Path(sys.executable).with_name("ers"))
    codes = {"new": str(Path(__file__).resolve().parents[1] / "src")}
    if args.old_src:
        codes = {"old": str(Path(args.old_src).resolve()), **codes}
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        plys = []
        for v in range(1, args.views + 1):
            plys.append(tmp / f"view{v}.ply")
            trimesh.PointCloud(sample_scan(scene, noise=args.noise, seed=v)).export(plys[-1])
        for rnd in range(args.rounds):
            for name, src in codes.items():
                out = tmp / name
                shutil.rmtree(out, ignore_errors=True)
                out.mkdir()
                env = {**os.environ, "PYTHONPATH": src, "ERS_CACHE_DIR": str(tmp / f"cache-{name}")}
                shutil.rmtree(env["ERS_CACHE_DIR"], ignore_errors=True)
                if args.prime:
                    _timed([ers, "place", "default", "--verify", "--out", str(out / "prime")], env)
                for v, ply in enumerate(plys, start=1):
                    w1, c1, _ = _timed([ers, "scene-from-points", str(ply), "--target", f"{tx},{ty}",
                                        "--out", str(out / f"view{v}.yaml")], env)
                    w2, c2, _ = _timed([ers, "place", str(out / f"view{v}.yaml"), "--verify",
                                        "--out", str(out / f"place{v}")], env)
                    row = {"round": rnd, "code": name, "view": v, "scan_wall_s": round(w1, 2), "scan_cpu_s": round(c1, 2),
                           "place_wall_s": round(w2, 2), "place_cpu_s": round(c2, 2),
                           "total_wall_s": round(w1 + w2, 2), "total_cpu_s": round(c1 + c2, 2),
                           "load": round(os.getloadavg()[0], 1)}
                    rows.append(row)
                    print(json.dumps(row), flush=True)
            if "old" in codes:
                diffs = _same_outputs(tmp / "old", tmp / "new", args.views)
                print(f"round {rnd}: outputs of the two codes: " + ("the same" if not diffs else "DIFFER: " + ", ".join(diffs)),
                      flush=True)
        api = []
        for name, src in codes.items():
            env = {**os.environ, "PYTHONPATH": src, "ERS_CACHE_DIR": str(tmp / f"cache-api-{name}")}
            if args.prime:
                _timed([ers, "place", "default", "--verify", "--out", str(tmp / f"prime-api-{name}")], env)
            w, c, out = _timed([sys.executable, "-c", IN_PROCESS.replace("TX", repr(tx)).replace("TY", repr(ty)),
                                *map(str, plys)], env)
            for r in json.loads(out.strip().splitlines()[-1]):
                r = {"code": name, **{k: (round(x, 2) if isinstance(x, float) else x) for k, x in r.items()}}
                r["view"] = Path(r["view"]).name if r["view"] != "imports" else r["view"]
                api.append(r)
                print(json.dumps(r), flush=True)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    meta = {"date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "machine": platform.processor() or platform.machine(),
            "cores": os.cpu_count(), "noise_m": args.noise, "codes": codes, "primed": args.prime}
    args.out.write_text(json.dumps({"meta": meta, "commands": rows, "in_process": api}, indent=1) + "\n")
    print("| code | view | scene-from-points wall / CPU s | place --verify wall / CPU s | total wall / CPU s | load |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['code']} | {r['view']} | {r['scan_wall_s']} / {r['scan_cpu_s']} | {r['place_wall_s']} / "
              f"{r['place_cpu_s']} | {r['total_wall_s']} / {r['total_cpu_s']} | {r['load']} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", nargs="*", default=sorted(glob.glob("benchmarks/scenes/scene*.yaml")))
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--noise", type=float, default=0.002)
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--timing", action="store_true", help="time a scan's two commands (the docstring)")
    ap.add_argument("--views", type=int, default=2, help="--timing: views of the scene (seeds 1, 2, ...)")
    ap.add_argument("--rounds", type=int, default=3, help="--timing: rounds (each code once a round)")
    ap.add_argument("--old-src", default=None, help="--timing: another checkout's src folder to compare with")
    ap.add_argument("--prime", action="store_true", help="--timing: the arm's own caches filled first (the docstring)")
    args = ap.parse_args()
    if args.timing:
        if args.scenes == sorted(glob.glob("benchmarks/scenes/scene*.yaml")):
            args.scenes = ["benchmarks/scenes/scene2.yaml"]
        args.out = args.out or Path("runs/bench_scan_timing.json")
        return timing(args)
    args.out = args.out or Path("runs/bench_scan.json")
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
