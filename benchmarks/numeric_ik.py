"""How much of the analytical answer the numerical IK recovers, on the arms where EAIK is complete.

    nice -n 10 .venv/bin/python benchmarks/numeric_ik.py [--arms jaco ur5] [--poses 200] [--cells 8]
        [--spacing 0.2] [--workers 1] [--restarts 64] [--xarm7] [--no-map]

For each arm (JACO, UR5), the shipped arm file and a copy of it with ``ik: numeric`` (the numerical IK
of :mod:`ease_of_reach.arm.numeric_ik`, ``--restarts`` random starts, seed 0):

1. Branches: on ``--poses`` FK poses of random configurations within the limits, and on the grasp
   poses (pre-grasp and approach steps of the 17 directions, the top grasp's 4 rolls) of
   ``--branch-cells`` x ``--branch-cells`` cells over the map's extent, the share of the analytical
   IK's branches the numerical one finds (the same configuration within 1e-4 rad; a joint of range
   ≥ 2π modulo 2π, see :func:`same`), the share of poses with an analytical
   solution where it finds none, the numerical solutions no analytical branch matches, and the time a
   pose (``solve`` on one cell's 220 poses at a time, the engine's batch).
2. The map: the exact map of an empty scene (the JACO: the default cup; the UR5: a 5 cm bottle its
   plates fit) on ``--cells`` x ``--cells`` cells ``--spacing`` m apart, by both IKs: the CDGT sum, the
   share of it the numerical map recovers, the cells where they differ, the records whose status
   differs, and each map's time (no cache, ``--workers`` processes; in this one by default).

``--xarm7``: the same empty map for the shipped xArm7 (numerical only), printed as a CDGT grid.
Prints Markdown tables (docs/BENCHMARKS.md, "The numerical IK").
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from ease_of_reach.arm.catalog import shipped_arms_dir  # noqa: E402
from ease_of_reach.arm.model import get_arm  # noqa: E402

BOTTLE = {"radius": 0.025, "height": 0.15}


def numeric_copy(name: str, folder: Path, restarts: int) -> Path:
    """A copy of the shipped arm file ``name`` named ``<name>_numeric`` with ``ik: numeric`` (its hand's
    fingers are read from its geometries, as the shipped arm's: the same contact stops)."""
    text = (shipped_arms_dir() / f"{name}.yaml").read_text()
    text = text.replace(f"name: {name}\n", f"name: {name}_numeric\n", 1)
    path = folder / f"{name}_numeric.yaml"
    path.write_text(text + f"ik: {{solver: numeric, restarts: {restarts}, seed: 0}}\n")
    return path


def empty_scene(arm: str, cells: int, spacing: float):
    from ease_of_reach.scene import load_default_scene, scene_from_dict

    d = load_default_scene().to_dict()
    d["obstacles"] = []
    d["grid"] = {"cells": cells, "spacing": spacing}
    d["arm"] = {**d["arm"], "name": arm}
    if "ur5" in arm:
        d["target"] = {**d["target"], **BOTTLE}
    return scene_from_dict(d, source="<benchmark>")


def cell_poses(scene) -> list[np.ndarray]:
    """Every cell's IK poses, base frame, as the engine asks for them: (220, 4, 4) a cell."""
    from ease_of_reach.exact import ExactOptions
    from ease_of_reach.exact.evaluator import CellEvaluator

    ev = CellEvaluator(scene, ExactOptions())
    x, y = scene.grid_xy()
    out = []
    for yy in y:
        for xx in x:
            p = ev.base_world(float(xx), float(yy))
            T = ev.column_poses(p).copy()
            T[..., :3, 3] -= p
            out.append(T.reshape(-1, 4, 4))
    return out


def same(A: np.ndarray, q: np.ndarray, wide: np.ndarray) -> np.ndarray:
    """Which rows of ``A`` are configuration ``q`` (within 1e-4 rad), a joint of range ≥ 2π modulo 2π
    (where ``q_ref`` is π from both values, either 2π-shift is nearest: a tie the IKs may break apart)."""
    d = np.abs(A - q)
    d = np.where(wide, np.minimum(d, np.abs(d - 2 * np.pi)), d)
    return np.sqrt((d ** 2).sum(axis=-1)) < 1e-4


def compare_branches(ana, num, T_batches, q_ref, top_from=None):
    """(analytical branches, recovered, poses with some analytical solution, of them none numerical,
    numerical solutions matching no analytical branch, of them at the top grasp's poses (index in the
    batch ≥ ``top_from``), numerical solutions, s a pose)."""
    tot = rec = poses = lost = extra = extra_top = nsol = 0
    seconds = 0.0
    wide = (ana.upper - ana.lower) >= 2 * np.pi - 1e-9
    for T in T_batches:
        a = ana.solve(T, q_ref=q_ref)
        t0 = time.perf_counter()
        b = num.solve(T, q_ref=q_ref)
        seconds += time.perf_counter() - t0
        for i in range(len(T)):
            A, B = a.q[i][a.ok[i]], b.q[i][b.ok[i]]
            tot += len(A)
            nsol += len(B)
            if len(A):
                poses += 1
                lost += not len(B)
            for qa in A:
                rec += bool(len(B)) and same(B, qa, wide).any()
            for qb in B:
                new = not (len(A) and same(A, qb, wide).any())
                extra += new
                extra_top += new and top_from is not None and i >= top_from
    n = sum(len(T) for T in T_batches)
    return tot, rec, poses, lost, extra, extra_top, nsol, seconds / n


def exact_map(scene, workers: int):
    from ease_of_reach.exact import ExactOptions, compute_exact

    t0 = time.perf_counter()
    r = compute_exact(scene, ExactOptions(), seed=0, workers=workers, use_cache=False, packaged=False)
    status = {(rec.ix, rec.iy, rec.direction): rec.status for rec in r.records}
    return np.asarray(r.map.cdgt), time.perf_counter() - t0, status


def transitions(a: dict, b: dict) -> str:
    """The records whose status differs between two maps' records, as 'from → to: count'."""
    from collections import Counter

    from ease_of_reach.exact.records import STATUSES

    n = Counter((STATUSES[a[k]], STATUSES[b[k]]) for k in a if a[k] != b.get(k))
    return ", ".join(f"{x} → {y} {c}" for (x, y), c in sorted(n.items(), key=lambda kv: -kv[1])) or "none"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--arms", nargs="+", default=["jaco", "ur5"])
    ap.add_argument("--poses", type=int, default=200)
    ap.add_argument("--cells", type=int, default=8)
    ap.add_argument("--spacing", type=float, default=0.2)
    ap.add_argument("--branch-cells", type=int, default=4, help="the grid of the grasp poses of part 1 (the "
                    "map's extent)")
    ap.add_argument("--workers", type=int, default=1, help="worker processes of the exact maps")
    ap.add_argument("--restarts", type=int, default=64)
    ap.add_argument("--no-map", action="store_true", help="branches only")
    ap.add_argument("--xarm7", action="store_true")
    args = ap.parse_args(argv)
    os.environ.setdefault("ERS_CACHE_DIR", tempfile.mkdtemp(prefix="ers-numik-"))
    folder = Path(tempfile.mkdtemp(prefix="numeric-arms-"))
    rows_b, rows_m, moves = [], [], []
    for name in args.arms:
        arm, num_arm = get_arm(name), get_arm(numeric_copy(name, folder, args.restarts))
        model = arm.load()
        ana, num = arm.ik(), num_arm.ik()
        rng = np.random.default_rng(0)
        Q = rng.uniform(model.lower, model.upper, size=(args.poses, arm.dof))
        T_fk = ana.fk(Q)
        sets = {"random configurations": [T_fk[i:i + 220] for i in range(0, len(T_fk), 220)]}
        scene = empty_scene(name, args.cells, args.spacing)
        bc = args.branch_cells
        sets[f"grasp poses, {bc}x{bc} cells"] = cell_poses(empty_scene(name, bc, args.spacing * args.cells / bc))
        for label, batches in sets.items():
            top = 16 * 11 if label.startswith("grasp") else None  # columns 16.. are the top grasp's rolls
            tot, rec, poses, lost, extra, extra_top, nsol, spp = compare_branches(ana, num, batches, arm.home_q, top)
            where = f" ({extra_top} at the top grasp)" if top is not None else ""
            rows_b.append(f"| {name} | {label} | {sum(len(b) for b in batches)} | {tot} | {rec / max(tot, 1):.1%} | "
                          f"{lost} of {poses} | {extra} of {nsol}{where} | {spp * 1e3:.1f} ms |")
            print(rows_b[-1], flush=True)
        if args.no_map:
            continue
        c_a, s_a, st_a = exact_map(scene, args.workers)
        c_n, s_n, st_n = exact_map(empty_scene(str(folder / f"{name}_numeric.yaml"), args.cells, args.spacing),
                                   args.workers)
        d = c_n - c_a
        moves.append(f"{name}: records whose status differs (analytical → numerical): {transitions(st_a, st_n)}")
        print(moves[-1], flush=True)
        rows_m.append(f"| {name} | {int(c_a.sum())} | {int(c_n.sum())} | {c_n.sum() / max(c_a.sum(), 1):.1%} | "
                      f"{int((d < 0).sum())} down ({int(-d[d < 0].sum())}), {int((d > 0).sum())} up ({int(d[d > 0].sum())}) "
                      f"of {d.size} | {int(c_a.max())} / {int(c_n.max())} | {s_a:.1f} s | {s_n:.1f} s |")
        print(rows_m[-1], flush=True)
    print(f"\nload average at the end: {os.getloadavg()}")
    print("\n| arm | poses | count | analytical branches | recovered | poses with a solution, none found | "
          "numerical solutions no analytical branch has | time a pose |\n|---|---|---|---|---|---|---|---|")
    print("\n".join(rows_b))
    if rows_m:
        print("\n| arm | CDGT sum, analytical | numerical | recovered | cells that differ | CDGT max | "
              "time, analytical | numerical |\n|---|---|---|---|---|---|---|---|")
        print("\n".join(rows_m))
        print("\n".join(moves))
    if args.xarm7:
        c, s, st = exact_map(empty_scene("xarm7", args.cells, args.spacing), args.workers)
        print(f"\nxarm7: empty map {args.cells}x{args.cells} cells {args.spacing} m apart, {s:.1f} s, CDGT max "
              f"{int(c.max())}, sum {int(c.sum())}:")
        print(np.array2string(c[::-1]))  # y up
    return 0


if __name__ == "__main__":
    sys.exit(main())
