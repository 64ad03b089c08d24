"""Write docs/RESULTS.md from `ers evaluate` runs: Table 1 with both shipped estimators, and the
held-out family and the validation families when their runs are given.

    .venv/bin/ers evaluate benchmarks/scenes/scene?.yaml --out runs/eval
    mkdir -p runs/eval-eq4 && for d in runs/eval/scene*; do mkdir -p runs/eval-eq4/$(basename $d); \
        cp $d/exact.json runs/eval-eq4/$(basename $d)/; done     # the same exact maps, reused
    .venv/bin/ers evaluate benchmarks/scenes/scene?.yaml --out runs/eval-eq4 --model eq4
    .venv/bin/python benchmarks/write_results.py runs/eval runs/eval-eq4 [runs/eval-val runs/eval-val-eq4]
        [--heldout runs/eval-heldout/per-direction runs/eval-heldout/eq4]
        [--heldout2 runs/eval-heldout2/per-direction runs/eval-heldout2/eq4]
        [--around runs/eval-around runs/eval-around-eq4] [--mixed runs/eval-mixed runs/eval-mixed-eq4]

The optional third and fourth folders are `ers evaluate` runs of benchmarks/scenes/validation/*.yaml
with each model (copy the exact maps of a first run, or of `ers exact`, to reuse them); the held-out
runs are benchmarks/evaluate_heldout.py's. A section not regenerated (no run given, or written by
another script) is kept from the current file; the history of the figures is CHANGELOG.md's.
"""

from __future__ import annotations

import json
import os
import platform
import sys
from datetime import date
from pathlib import Path


def family_table(run: Path, run_eq4: Path) -> tuple[str, list, dict]:
    """Markdown table of both models on a family's scenes (their `ers evaluate` runs); and the rows."""
    import numpy as np

    rows = json.loads((run / "summary.json").read_text())["scenes"]
    rows4 = {r["scene"]: r for r in json.loads((run_eq4 / "summary.json").read_text())["scenes"]}
    lines = ["| scene | obstacles | ARE, re-check (default) | Type 1/2/3 | placement quality | ARE, Eq. 4 | Type 1/2/3 | "
             "placement quality |", "|---|---|---|---|---|---|---|---|"]

    def q(r):
        return f"{r['placement_quality']:.2f}" if r.get("placement_quality") is not None else "infeasible"

    for r in rows:
        r4 = rows4[r["scene"]]
        lines.append(f"| {r['scene']} | {r['obstacles']} | {r['are']:.3f} | {r['type1']}/{r['type2']}/{r['type3']} | "
                     f"{q(r)} | {r4['are']:.3f} | {r4['type1']}/{r4['type2']}/{r4['type3']} | {q(r4)} |")
    lines.append(f"| mean | | {np.mean([r['are'] for r in rows]):.3f} | | | "
                 f"{np.mean([r['are'] for r in rows4.values()]):.3f} | | |")
    return "\n".join(lines), rows, rows4


def family_section(title: str, intro: str, run: Path, run_eq4: Path) -> str:
    """A ``## title`` section: ``intro``, the table of :func:`family_table`, and the placement summary."""
    import numpy as np

    table, rows, rows4 = family_table(run, run_eq4)
    qs = [r["placement_quality"] for r in rows if r.get("placement_quality") is not None]
    q4s = [r["placement_quality"] for r in rows4.values() if r.get("placement_quality") is not None]
    rq = [r["reranked_quality"] for r in rows if r.get("reranked_quality") is not None]
    infeasible = [r["scene"] for r in rows if r.get("placement_quality") is None]
    are = [r["are"] for r in rows]
    return (f"## {title}\n\n{intro}\n\n{table}\n\n"
            f"Geometric re-check (default): mean ARE {np.mean(are):.3f}, largest {max(are):.3f} "
            f"({sum(a > 0.07 for a in are)} scene(s) above 0.07). Placement quality from the estimate alone: at least "
            f"{min(qs):.2f} ({sum(v >= 0.95 for v in qs)} of {len(qs)} scenes at 0.95 or more), with Eq. 4 at least "
            f"{min(q4s):.2f} ({sum(v >= 0.95 for v in q4s)} of {len(q4s)}); after `--rerank` at least {min(rq):.2f}"
            + (f". Infeasible (no wheelchair pose reaches the target, the exact map agrees): {', '.join(infeasible)}"
               if infeasible else "") + ".\n\n")


def validation_table(run: Path, run_eq4: Path) -> str:
    """Markdown: both models on the validation scenes, from their `ers evaluate` runs."""
    from ease_of_reach.estimate import default_empty

    cmax = default_empty().cdgt_max_empty
    table, rows, rows4 = family_table(run, run_eq4)
    qs = [r["placement_quality"] for r in rows if r.get("placement_quality") is not None]
    q4s = [r["placement_quality"] for r in rows4.values() if r.get("placement_quality") is not None]
    rq = [r["reranked_quality"] for r in rows if r.get("reranked_quality") is not None]
    return ("## Validation: the validation scenes\n\nTwelve scenes drawn like Table 1's from other seeds "
            "(`benchmarks/scenes/validation/`). **Chosen on them**: the estimator and its settings "
            "([BLOCKING.md](BLOCKING.md#the-per-direction-estimate)), the calibration (fitted on them alone). "
            "`ers evaluate` with each model, the same exact maps.\n\n" + table + "\n\n"
            f"Placement quality from the estimate alone: at least {min(qs):.2f} with the geometric re-check "
            f"({sum(v >= 0.95 for v in qs)} of {len(qs)} scenes at 0.95 or more), at least {min(q4s):.2f} with Eq. 4 "
            f"({sum(v >= 0.95 for v in q4s)} of {len(q4s)}); after `--rerank` at least {min(rq):.2f}."
            + "".join(f" In {r['scene']} the chosen base has {round(r['chosen_ers_exact'] * cmax)} of {cmax} "
                      f"directions where the best has {round(r['best_feasible_exact'] * cmax)}."
                      for r in rows if (r.get("placement_quality") or 1.0) < 0.95)
            + "\n\n")


def keep_other_sections(text: str, old_path: Path) -> str:
    """``text`` with the sections of the old file that this script does not write (``## ...`` headings
    it lacks: per-arm results, scans, other families, written by other runs) put back before the
    timings, in their old order."""
    import re

    if not old_path.exists():
        return text
    sections = re.split(r"(?m)^(?=## )", old_path.read_text())
    mine = {line for line in text.splitlines() if line.startswith("## ")}
    kept = [sec for sec in sections if sec.startswith("## ") and sec.splitlines()[0] not in mine]
    if not kept:
        return text
    at = text.index("## Timings, next to the paper's")
    return text[:at] + "".join(sec if sec.endswith("\n\n") else sec.rstrip("\n") + "\n\n" for sec in kept) + text[at:]


def main() -> int:
    from ease_of_reach.estimate import load_model
    from ease_of_reach.evaluate import PAPER_ARE, summary_markdown

    argv = list(sys.argv)
    extra = {}
    for flag in ("--heldout2", "--heldout", "--around", "--mixed"):
        if flag in argv:
            i = argv.index(flag)
            extra[flag] = (Path(argv[i + 1]), Path(argv[i + 2]))
            del argv[i:i + 3]
    sys.argv = argv
    run = Path(sys.argv[1] if len(sys.argv) > 1 else "runs/eval")
    run_eq4 = Path(sys.argv[2] if len(sys.argv) > 2 else "runs/eval-eq4")
    summary = json.loads((run / "summary.json").read_text())
    rows = summary["scenes"]
    eq4 = json.loads((run_eq4 / "summary.json").read_text())
    rows4 = eq4["scenes"]
    q4 = [r["placement_quality"] for r in rows4 if r.get("placement_quality") is not None]
    val_text = validation_table(Path(sys.argv[3]), Path(sys.argv[4])) if len(sys.argv) > 4 else ""
    if "--around" in extra:
        val_text += family_section(
            'Validation: the "around" family',
            "Twelve scenes (`benchmarks/scenes/around/`, `benchmarks/make_scenes.py`'s `make_around`, seeds "
            "3001–3012): obstacles at every bearing around the cup, 0.15–1.0 m from it (some between the cup and the "
            "wheelchair, some beyond 0.75 m), boxes of unequal sides and cylinders 0.10–0.32 m across, 2 to 8 of them, "
            "on a table whose near edge is 0.25 m from the cup. **Chosen on them**: the hand sweep's 2.5 mm lattice "
            "and the placement's preference for the estimate's cells (`cell_preference`). The JACO, default engine "
            "settings, seed 0, `ers evaluate` with each model.",
            *extra["--around"])
    if "--mixed" in extra:
        val_text += family_section(
            'Validation: the "mixed" family (other targets and mounts)',
            "Twelve scenes (`benchmarks/scenes/mixed/`, `make_scenes.py`'s `make_mixed`, seeds 4001–4012): the "
            "\"around\" family's obstacles with a cup, a bottle (r 3 cm, 18 cm), a wide mug (r 5 cm, 10 cm) or a "
            "6 x 6 x 15 cm box as the target, and the arm base on the table plane or 0.10 / 0.20 m below the table "
            "top (the table a 4 cm slab); each scene's header says which. The estimate starts from each scene's own "
            "exact empty map (docs/SCENES.md, \"Targets and mounts\"). **Chosen on them**: the placement's "
            "`cell_preference`, the fine map (accepted on mixed06), placement variants (rejected on mixed04/05). "
            "The JACO.",
            *extra["--mixed"])
    model = load_model()
    prov = model.provenance_ or {}
    mean_are = summary["mean_are"]
    paper_mean = sum(PAPER_ARE) / len(PAPER_ARE)

    def med(rs, key):
        v = sorted(r[key] for r in rs if r.get(key) is not None)
        return f"{v[len(v) // 2] * 1e3:.2f} ms" if v else "not timed"

    ex_s = [r["exact_seconds"] for r in rows]
    q = [r["placement_quality"] for r in rows if r.get("placement_quality") is not None]
    chosen = [r.get("chosen_ers_exact") for r in rows]
    machine = f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}"
    mean4 = eq4["mean_are"]
    heldout = ""
    if "--heldout2" in extra:
        heldout += family_section(
            "The second held-out family: the headline",
            "Twelve scenes no choice ever saw (`benchmarks/scenes/heldout2/`, `benchmarks/make_heldout.py --seed-base "
            "6000`, seeds 6001–6012, drawn and frozen on 2026-12-24 before any map of them was computed; its README "
            "says why): the first held-out family's generator with new seeds, drawn when that family had served to "
            "choose how the estimate reads a mesh. Obstacles at every bearing 0.15–1.0 m from the target (boxes, "
            "cylinders and four meshes), the \"mixed\" family's four targets, the arm base on the table plane or "
            "0.10 / 0.20 m below the table top, and in heldout03, 06, 09 and 12 a second target (scored on the "
            "combined maps, the targets' weighted mean). The JACO, default engine settings, seed 0, `nice -n 10 "
            ".venv/bin/python benchmarks/evaluate_heldout.py --family benchmarks/scenes/heldout2 --out "
            "runs/eval-heldout2` (both estimators on the same exact maps).",
            *extra["--heldout2"])
    if "--heldout" in extra:
        heldout += family_section(
            "The first held-out family (a validation family since the meshes' towers)",
            "Twelve scenes (`benchmarks/scenes/heldout/`, `benchmarks/make_heldout.py`, seeds 5001–5012, drawn and "
            "frozen on 2026-12-24; its README says at which commit): held out until the per-direction estimate's "
            "reading of a mesh (its hull's towers instead of its bounding box) was chosen because of its heldout05 "
            "and heldout10; since then a validation family. The same kinds of scenes as the second family. The "
            "JACO, default engine settings, seed 0, `nice -n 10 .venv/bin/python benchmarks/evaluate_heldout.py "
            "--out runs/eval-heldout` (both estimators on the same exact maps).",
            *extra["--heldout"])
    text = f"""# Results: how accurate each estimator is

The state of {date.today()}: each table says how it was made and the command that reproduces it;
how the figures came to be is in [CHANGELOG.md](../CHANGELOG.md). Machine: {machine}. The JACO,
default engine settings (`ExactOptions()`), seed 0. Tables 1 and the held-out family are written by
`benchmarks/write_results.py`.

## The two estimators

- **The default: the grasp re-check** (`--model recheck`, kind `recheck`, `data/models/jaco.json`, {model.n_samples_}
  training samples, dataset hash `{str(prov.get('dataset_hash', ''))[:12]}`): the exact engine's cached
  empty-scene grasps (pre-grasp, approach steps, the other IK branches, the home) checked against each
  obstacle with the engine's own collision test, and the hand's sweep near the target; no motion
  planning. Nothing in it is learned: the learned plateau and "rescue" and "alternative" chances it
  carried until model-file version 2 changed not one map cell of 55 scenes and were removed
  ([BLOCKING.md](BLOCKING.md#what-each-part-of-the-grasp-re-check-is-worth-ablation)); every map,
  ARE, error count and placement quality below is the same without them (two placements moved to
  the mirror-image base of equal exact ERS: mixed01, mixed12; CHANGELOG.md).
- **The paper's Eq. 4** (`--model eq4`, `data/models/jaco-eq4.json`, the same 1300 obstacles, their
  maps by engine 3): learned Gaussians, the empty map minus one Gaussian per obstacle.

## Which scenes were used to choose what

| scenes | what was chosen or fitted on them |
|---|---|
| the 1300 single-obstacle samples (`ers dataset`) | Eq. 4's learned terms and LOESS span (5-fold cross-validation); the re-check's empty map and grid (nothing learned) |
| validation (`benchmarks/scenes/validation/`) | the estimator and its settings; the calibration (fitted on it alone) |
| "around" (`benchmarks/scenes/around/`) | the hand sweep's 2.5 mm lattice; the placement's `cell_preference` |
| "mixed" (`benchmarks/scenes/mixed/`) | `cell_preference`; the fine map (accepted on mixed06); placement variants (rejected on mixed04/05) |
| targets and mounts, `below10` (`benchmarks/scenes/targets/`) | `cell_preference` |
| Table 1 (`benchmarks/scenes/scene1..7.yaml`) | nothing (reported only) |
| the first held-out family (`benchmarks/scenes/heldout/`) | how the estimate reads a mesh (its hull's towers, on heldout05 and heldout10); held out until then |
| the second held-out family (`benchmarks/scenes/heldout2/`) | nothing, ever: frozen on 2026-12-24 before any map of it, only reported on |

So the validation, "around", "mixed" and first held-out figures below are not held out; Table 1's and
the second held-out family's are.

{heldout}## Table 1, the geometric re-check (default)

`ers evaluate benchmarks/scenes/scene?.yaml --out runs/eval` on the seven scenes of
`benchmarks/scenes/` (made by `benchmarks/make_scenes.py`: the paper's obstacle counts 3, 3, 2, 2,
4, 4, 8; boxes and cylinders 0.10–0.30 m, 0.2–0.75 m from the cup, all on the table). "estimate ms":
one estimate of a scene no memo has seen ("new scene"), of the previous scene with one obstacle moved,
and of the same scene again, every memo warm (`evaluate.estimate_timings`, medians of five).

{summary_markdown(rows)}
## Table 1, the paper's Eq. 4 (`--model eq4`)

The same exact maps (copied into `runs/eval-eq4`, then `ers evaluate ... --model eq4`).

{summary_markdown(rows4)}
- **ARE**: mean {mean_are:.3f} with the geometric re-check, {mean4:.3f} with Eq. 4, against the
  paper's {paper_mean:.3f}. Unlike the paper's, our error does not grow with the number of obstacles
  (their 8-obstacle scene: 0.206): these scenes keep every obstacle on the table, on one side of the
  cup, so more obstacles mostly block bases that are blocked anyway.
- **Error types** (Figure 7 of each scene, `runs/eval/<scene>/figure7.png`): the geometric re-check
  has {sum(r["type2"] for r in rows)} Type 2 and {sum(r["type3"] for r in rows)} Type 3 cells in all (Eq. 4:
  {sum(r["type2"] for r in rows4)} and {sum(r["type3"] for r in rows4)}); its error is Type 1, a count off by a
  fraction of a direction. Eq. 4's, as in the paper, sits at the boundaries of the feasible region.
- **Placement quality** (exact ERS at the arm base chosen from the estimate over the best exact ERS of
  the grid cells where the wheelchair can put its arm base; above 1 when the chosen base, between
  cells, beats every cell): {min(q):.2f} at worst with the geometric re-check, the chosen base's exact
  ERS > 0 in every scene (lowest {min(c for c in chosen if c is not None):.2f}); {min(q4):.2f} with Eq. 4;
  after `ers place --rerank` (the best pose and three runners-up checked exactly)
  {min(r['reranked_quality'] for r in rows if r.get('reranked_quality') is not None):.2f} at worst.

{val_text}## Timings, next to the paper's

| one 20 x 20 map (median over the seven scenes, this run) | this machine | the paper |
|---|---|---|
| ERS_est, geometric re-check (default), a new scene | {med(rows, "estimate_seconds")} | 0.82 s |
| ERS_est, geometric re-check (default), one obstacle moved | {med(rows, "estimate_seconds_moved")} | |
| ERS_est, geometric re-check (default), the same scene again | {med(rows, "estimate_seconds_same")} | |
| ERS_est, Eq. 4, a new scene | {med(rows4, "estimate_seconds")} | 0.82 s |
| ERS_est, Eq. 4, one obstacle moved | {med(rows4, "estimate_seconds_moved")} | |
| ERS_est, Eq. 4, the same scene again | {med(rows4, "estimate_seconds_same")} | |
| ERS_act, one 20 x 20 x 17 map (as computed for this run) | {sorted(ex_s)[len(ex_s) // 2]:.1f} s | 26 minutes |

"A new scene" is a scene no memo of the estimate has seen (every obstacle moved by 0.1 µm,
`evaluate.estimate_timings`), in a process that has estimated once (model loaded, grasp checker
built); "one obstacle moved" the previous scene with one obstacle moved; "the same scene again" every
memo warm. The first call of a process and `ers estimate`'s wall time are in
[BENCHMARKS.md](BENCHMARKS.md) (`benchmarks/bench_user_cost.py`).
The exact times are those of this run; `benchmarks/bench_exact.py` measures them alone.
"""
    text = keep_other_sections(text, Path("docs/RESULTS.md"))
    Path("docs/RESULTS.md").write_text(text)
    print("wrote docs/RESULTS.md")
    return 0


if __name__ == "__main__":
    sys.exit(main())
