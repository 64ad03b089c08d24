"""How complete the Panda's exact map is in joint 7 (its redundancy): the old lock at four values, the
search of the arm file's ``redundancy`` at a few steps, and a dense reference (docs/MODEL.md, "The
Panda's joint 7").

The shipped Panda arm file under other names, each with one joint-7 rule (``locked`` at the old four
values, at n evenly spread values, ``redundancy`` with a step and refine, or the shipped file's own
``redundancy`` line, its ``include`` of the old four values and all: ``--shipped``), and the exact engine's
map of the empty default scene on a small grid for each, computed in this process (one worker, so
that ``time.process_time`` is the map's CPU time). The reference locks joint 7 at values
``--reference-step`` apart over its whole range (0.5° by default: 666 values, 5,328 branches a pose).
For each map: its CDGT sum, the grasps ((cell, direction) pairs ``ok``) the reference has and it
misses (the miss rate: of the reference's grasps), those it has and the reference misses, the cells
below the reference, and its CPU time.

The whole reference map is slow (``--reference whole``: 306 CPU-s on 8 x 8 cells, 27 minutes wall at load
11-22); ``--reference missed``
evaluates the reference only at the records none of the other maps found ``ok`` (the same evaluator,
those directions alone) and takes as the reference's grasps the union of the other maps' and those
it finds (about 80 CPU-seconds): it cannot show a grasp the reference misses and another map finds.

    PYTHONPATH=src python benchmarks/panda_joint7.py [--cells 8] [--spacing 0.18]
        [--search 0.4:0.0125 0.2:0.0125 0.2:0.2 0.1:0.0125] [--locked 26] [--no-shipped]
        [--reference-step 0.00873] [--reference whole|missed]

Writes nothing but a temporary folder (its arm files and the empty-map cache). Lengths in metres,
angles in radians.
"""

from __future__ import annotations

import argparse
import os
import re
import tempfile
import time
from pathlib import Path

import numpy as np

OLD_FOUR = "[-0.7853981633974483, 0.0, 0.7853981633974483, 1.5707963267948966]"


def arm_text(src: str, name: str, rule: str) -> str:
    """The shipped Panda file renamed ``name`` with joint 7's rule line replaced by ``rule``."""
    text = re.sub(r"^(locked|redundancy): .*$", rule, src, flags=re.M)
    assert rule in text, "the shipped panda.yaml has no locked/redundancy line to replace"
    return re.sub(r"^name: panda$", f"name: {name}", text, flags=re.M)


def reference_at_missed(scene, maps: dict) -> tuple[np.ndarray, float, float]:
    """(ok (17, ny, nx), CPU s, wall s) of the reference arm's ``scene``: the union of ``maps``' grasps
    and those the exact engine's evaluator finds at every other record of a cell within reach."""
    from ease_of_reach.exact.evaluator import CellEvaluator, reach_bound
    from ease_of_reach.exact.records import ExactOptions, OK
    from ease_of_reach.grasps import grasp_point

    union = np.zeros_like(next(iter(maps.values()))[1])
    for _, ok, *_ in maps.values():
        union |= ok
    t0, w0 = time.process_time(), time.perf_counter()
    ev = CellEvaluator(scene)
    bound, p_grasp = reach_bound(ev.ik, ExactOptions().standoff), grasp_point(scene)
    x, y = scene.grid_xy()
    out = union.copy()
    for iy in range(len(y)):
        for ix in range(len(x)):
            ks = [k for k in range(union.shape[0]) if not union[k, iy, ix]]
            p = ev.base_world(x[ix], y[iy])
            if ks and np.linalg.norm(p_grasp - (p + ev.ik.reach_centre)) <= bound:
                for r in ev.evaluate(ix, iy, p, 0, ks):  # seed 0, as compute_exact's
                    out[r.direction, iy, ix] |= r.status == OK
    return out, time.process_time() - t0, time.perf_counter() - w0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cells", type=int, default=8)
    ap.add_argument("--spacing", type=float, default=0.18)
    ap.add_argument("--search", nargs="*", default=["0.4:0.0125", "0.2:0.0125", "0.1:0.0125"],
                    help="redundancy step:refine pairs (rad)")
    ap.add_argument("--locked", type=int, nargs="*", default=[26], help="evenly spread locked value counts")
    ap.add_argument("--shipped", action=argparse.BooleanOptionalAction, default=True,
                    help="also the shipped arm file's own rule (its redundancy line as it is, include and all)")
    ap.add_argument("--reference-step", type=float, default=np.deg2rad(0.5), help="rad; 0: no reference")
    ap.add_argument("--reference", choices=["whole", "missed"], default="missed",
                    help="the reference's whole map, or only the records no other map found")
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="panda-joint7-"))
    os.environ["ERS_CACHE_DIR"] = str(tmp / "cache")

    from ease_of_reach.arm.catalog import describe_arm
    from ease_of_reach.arm.model import get_arm
    from ease_of_reach.exact import compute_exact
    from ease_of_reach.exact.records import OK
    from ease_of_reach.scene import load_default_scene, scene_from_dict

    src = describe_arm("panda").source.read_text()
    i = get_arm("panda").spec.joints.index("panda_joint7")
    m = get_arm("panda").kinematic_model
    lo, hi = float(m.lowerPositionLimit[i]), float(m.upperPositionLimit[i])
    d = load_default_scene().empty().to_dict()
    d["grid"] = {"cells": args.cells, "spacing": args.spacing}

    def values(v) -> str:
        return "[" + ", ".join(repr(round(float(x), 6)) for x in v) + "]"

    rules = [("lock4", "old four values", f"locked: {{panda_joint7: {OLD_FOUR}}}")]
    for n in args.locked:
        rules.append((f"lock{n}", f"{n} locked values", f"locked: {{panda_joint7: {values(np.linspace(lo, hi, n + 2)[1:-1])}}}"))
    for sr in args.search:
        step, refine = (float(x) for x in sr.split(":"))
        rules.append((f"search{step:g}-{refine:g}".replace(".", "p"), f"search step {step:g} refine {refine:g}",
                      f"redundancy: {{joint: panda_joint7, step: {step!r}, refine: {refine!r}}}"))
    if args.shipped:
        line = re.search(r"^redundancy: .*$", src, flags=re.M)
        assert line, "the shipped panda.yaml searches no joint (no redundancy line)"
        r = describe_arm("panda").spec.redundancy
        rules.append(("shipped", f"shipped: search step {r.step:g} refine {r.refine:g}, "
                      f"{len(r.include)} values included", line.group(0)))
    if args.reference_step > 0:
        n = int(np.ceil((hi - lo) / args.reference_step))
        rules.append(("reference", f"reference: {n + 1} values {np.rad2deg((hi - lo) / n):.2f} deg apart",
                      f"locked: {{panda_joint7: {values(np.linspace(lo, hi, n + 1))}}}"))
    print(f"empty default scene, {args.cells} x {args.cells} cells {args.spacing} m apart; joint 7 in "
          f"[{lo:.4f}, {hi:.4f}] rad; load average {os.getloadavg()[0]:.1f} at the start")
    maps = {}
    for name, label, rule in rules:
        f = tmp / f"{name}.yaml"
        f.write_text(arm_text(src, name, rule))
        scene = scene_from_dict({**d, "arm": {"name": str(f)}})
        if name == "reference" and args.reference == "missed":
            maps[name] = (label + " (at the records no other map found)", *reference_at_missed(scene, maps))
            print(f"  {maps[name][0]}: {int(maps[name][1].sum())} grasps; {maps[name][2]:.1f} s CPU", flush=True)
            continue
        t0, w0 = time.process_time(), time.perf_counter()
        res = compute_exact(scene, workers=1, progress=False)
        cpu, wall = time.process_time() - t0, time.perf_counter() - w0
        ok = np.zeros((17, args.cells, args.cells), dtype=bool)
        for r in res.records:
            ok[r.direction, r.iy, r.ix] |= r.status == OK
        maps[name] = (label, ok, cpu, wall)
        np.save(tmp / f"{name}-ok.npy", ok)  # (17, ny, nx): which (direction, cell) is ok
        print(f"  {label}: CDGT sum {int(ok.sum())}, max {int(ok.sum(axis=0).max())}; {cpu:.1f} s CPU "
              f"({wall:.1f} s wall, load {os.getloadavg()[0]:.1f})", flush=True)
    ref = maps.get("reference", maps[rules[-1][0]])[1]
    print(f"\n(the ok arrays: {tmp}/*-ok.npy)")
    print(f"against the {rules[-1][1]} ({int(ref.sum())} grasps):")
    four = maps["lock4"][1]
    print("| joint-7 rule | CDGT sum | missed (of the reference's) | found beyond it | cells below | "
          "the four values' grasps missed | cells below the four values | CPU s |")
    print("|---|---|---|---|---|---|---|---|")
    for name, (label, ok, cpu, _) in maps.items():
        miss, extra = int((ref & ~ok).sum()), int((ok & ~ref).sum())
        below = int((ok.sum(axis=0) < ref.sum(axis=0)).sum())
        lost, below4 = int((four & ~ok).sum()), int((ok.sum(axis=0) < four.sum(axis=0)).sum())
        print(f"| {label} | {int(ok.sum())} | {miss} ({100 * miss / max(1, ref.sum()):.1f} %) | {extra} | {below} | "
              f"{lost} | {below4} | {cpu:.1f} |")
    for name, (label, ok, *_) in maps.items():
        gone = [(int(k), int(ix), int(iy)) for k, iy, ix in zip(*np.nonzero(ref & ~ok))]
        if name != "reference" and gone:
            print(f"{label}: missed (direction, ix, iy) {gone}")


if __name__ == "__main__":
    main()
