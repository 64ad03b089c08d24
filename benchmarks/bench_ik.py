"""Benchmark of the analytical IK (ArmIK, EAIK) on the JACO, the UR5 and the Panda (joint 7 locked).

    .venv/bin/python benchmarks/bench_ik.py [--poses N] [--seeds S] [--repeat R]

1. Cost of ``solve`` a pose, batched as the exact engine calls it (a cell's 17 directions x 11 approach
   steps = 187 poses): the default scene's poses at four bases for the JACO, FK poses of random
   configurations for every arm; and EAIK's own call alone.
2. Completeness against pinocchio's damped least squares from many seeds, on N random reachable poses
   per arm (the test suite's check, bigger): numeric solutions ArmIK misses (must be 0), and ArmIK
   solutions the numeric search never found.
Prints Markdown tables. Arms and the numeric solver are the test suite's (tests/test_ik.py).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from test_ik import ARMS, JACO_HOME, fk_poses, lower_upper, make_case, numeric_ik, singular, wrap_diff  # noqa: E402

CELL = 17 * 11  # poses a cell asks for at once


def jaco_cell_poses() -> list[np.ndarray]:
    """The default scene's pre-grasp and approach poses (base frame) at four bases: (187, 4, 4) each."""
    from ease_of_reach.exact import ExactOptions
    from ease_of_reach.grasps import approach_offsets, grasp_poses
    from ease_of_reach.scene import load_default_scene

    sc, opt = load_default_scene(), ExactOptions()
    t = sc.target
    p_grasp = np.array([t.position[0], t.position[1], sc.table.height + t.height / 2])
    out = []
    for bx, by in ((-0.35, -0.25), (-0.45, 0.1), (0.3, -0.4), (-0.2, 0.45)):
        p_base = np.array([bx, by, sc.base_height])
        d = p_base[:2] - p_grasp[:2]
        T = grasp_poses(p_grasp, float(np.arctan2(d[1], d[0])), opt.standoff,
                        approach_offsets(opt.standoff, opt.approach_step)).copy()
        T[..., :3, 3] -= p_base
        out.append(T.reshape(-1, 4, 4))
    return out


def per_pose_us(fn, batches: list[np.ndarray], repeat: int) -> float:
    """Best-of-``repeat`` cost (µs) of ``fn`` a pose over ``batches``."""
    n = sum(len(b) for b in batches)
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(10):
            for b in batches:
                fn(b)
        best = min(best, (time.perf_counter() - t0) / (10 * n))
    return best * 1e6


def timing(repeat: int) -> None:
    print("| arm | poses | ArmIK.solve, µs a pose | EAIK call alone, µs a pose | ok branches a pose |")
    print("|---|---|---|---|---|")
    rng = np.random.default_rng(0)
    for name in ARMS:
        arm = make_case(name)
        sets = [("random FK", [fk_poses(arm, arm.random_configs(rng, CELL)) for _ in range(4)], None)]
        if name == "jaco":
            sets.insert(0, ("default scene cells", jaco_cell_poses(), JACO_HOME))
        for label, batches, q_ref in sets:
            robot = arm.ik._robots[0]
            t_solve = per_pose_us(lambda b: arm.ik.solve(b, q_ref=q_ref), batches, repeat)
            t_eaik = per_pose_us(lambda b: robot.calculate_IK_batched(b, 1), batches, repeat)
            ok = np.mean([arm.ik.solve(b, q_ref=q_ref).ok.sum(axis=1).mean() for b in batches])
            print(f"| {name} | {label} | {t_solve:.1f} | {t_eaik:.1f} | {ok:.2f} |")


def completeness(n_poses: int, n_seeds: int) -> None:
    print("\n| arm | poses | seeds | converged | distinct numeric solutions | missed by ArmIK | "
          "unmatched at a singularity | ArmIK solutions not found numerically | time, s |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name in ARMS:
        arm = make_case(name)
        rng = np.random.default_rng(11)
        data = arm.model6.createData()
        lo6, hi6 = lower_upper(arm.model6)
        t0 = time.perf_counter()
        conv_total = distinct = missed = at_singular = extra = 0
        for T in fk_poses(arm, arm.random_configs(rng, n_poses)):
            conv = numeric_ik(arm.model6, data, arm.fid6, pin.SE3(T), rng.uniform(lo6, hi6, size=(n_seeds, 6)))
            conv_total += len(conv)
            sol = arm.ik.solve(T)
            qa = sol.q[0][sol.ok[0]][:, arm.free]
            found = np.zeros(len(qa), dtype=bool)
            uniq: list[np.ndarray] = []
            for qn in conv:
                if uniq and np.abs(wrap_diff(np.array(uniq), qn[None])).max(axis=-1).min() < 1e-6:
                    continue
                uniq.append(qn)
                d = np.abs(wrap_diff(qa, qn[None])).max(axis=-1)
                found |= d < 1e-4
                if not len(d) or d.min() >= 1e-4:
                    if singular(arm.model6, data, arm.fid6, qn):
                        at_singular += 1
                    else:
                        missed += 1
            distinct += len(uniq)
            extra += int((~found).sum())
        print(f"| {name} | {n_poses} | {n_seeds} | {conv_total} | {distinct} | {missed} | {at_singular} | {extra} | "
              f"{time.perf_counter() - t0:.0f} |")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--poses", type=int, default=200, help="random reachable poses per arm for completeness")
    ap.add_argument("--seeds", type=int, default=20, help="numeric IK seeds per pose")
    ap.add_argument("--repeat", type=int, default=5, help="timing repetitions (best is kept)")
    args = ap.parse_args()
    timing(args.repeat)
    completeness(args.poses, args.seeds)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
