"""Write docs/RESULTS.md from `ers evaluate` runs of the Table 1 scenes: the shipped model and Eq. 4.

    .venv/bin/ers evaluate benchmarks/scenes/*.yaml --out runs/eval
    mkdir -p runs/eval-eq4 && for d in runs/eval/scene*; do mkdir -p runs/eval-eq4/$(basename $d); \
        cp $d/exact.json runs/eval-eq4/$(basename $d)/; done     # the same exact maps, reused
    .venv/bin/ers evaluate benchmarks/scenes/*.yaml --out runs/eval-eq4 --model eq4
    .venv/bin/python benchmarks/write_results.py runs/eval runs/eval-eq4 [runs/eval-val runs/eval-val-eq4]
        [--around runs/eval-around runs/eval-around-eq4] [--mixed runs/eval-mixed runs/eval-mixed-eq4]

The optional third and fourth folders are `ers evaluate` runs of benchmarks/scenes/validation/*.yaml
with each model (copy the exact maps of a first run, or of `ers exact`, to reuse them); they add a
second table.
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
    lines = ["| scene | obstacles | ARE, per-direction | Type 1/2/3 | placement quality | ARE, Eq. 4 | Type 1/2/3 | "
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
            f"Per-direction estimate: mean ARE {np.mean(are):.3f}, largest {max(are):.3f} "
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
    return ("## The validation scenes\n\nTwelve scenes drawn like Table 1's from other seeds "
            "(`benchmarks/scenes/validation/`), used to choose the estimator and its settings "
            "([BLOCKING.md](BLOCKING.md#the-per-direction-estimate)); same engine settings, `ers evaluate` with "
            "each model.\n\n" + table + "\n\n"
            f"Placement quality from the estimate alone: at least {min(qs):.2f} with the per-direction estimate "
            f"({sum(v >= 0.95 for v in qs)} of {len(qs)} scenes at 0.95 or more), at least {min(q4s):.2f} with Eq. 4 "
            f"({sum(v >= 0.95 for v in q4s)} of {len(q4s)}); after `--rerank` at least {min(rq):.2f}."
            + "".join(f" In {r['scene']} the chosen base has {round(r['chosen_ers_exact'] * cmax)} of {cmax} "
                      f"directions where the best has {round(r['best_feasible_exact'] * cmax)}."
                      for r in rows if (r.get("placement_quality") or 1.0) < 0.95)
            + "\n\n")


def keep_change_entries(text: str, old_path: Path) -> str:
    """``text`` with the entries of the old file's "What changed" section (``- **...`` paragraphs) that
    the template lacks (written by hand since, for the changes of other runs) put back first, in their
    old order: regenerating the tables must not lose the record of why they changed."""
    import re

    head = "## What changed, and why\n"
    if not old_path.exists() or head not in text:
        return text
    old = old_path.read_text()
    if head not in old:
        return text
    sec = old.split(head, 1)[1]
    sec = re.split(r"(?m)^## ", sec, maxsplit=1)[0]
    entries = [e.strip("\n") for e in re.split(r"(?m)^(?=- \*\*)", sec) if e.startswith("- **")]
    i = text.index(head) + len(head)
    rest = text[i:]
    body = re.split(r"(?m)^## ", rest, maxsplit=1)[0]
    missing = [e for e in entries if e not in body]
    if not missing:
        return text
    return text[:i] + "\n" + "\n\n".join(missing) + "\n" + rest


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
    for flag in ("--around", "--mixed"):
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
            'The "around" family (a second validation family)',
            "Twelve scenes drawn differently from every other family (`benchmarks/scenes/around/`, "
            "`benchmarks/make_scenes.py`'s `make_around`, seeds 3001–3012): obstacles at every bearing around the "
            "cup, 0.15–1.0 m from it (some between the cup and the wheelchair, some beyond 0.75 m), boxes of unequal "
            "sides and cylinders 0.10–0.32 m across, 2 to 8 of them, on a table whose near edge is 0.25 m from the "
            "cup. Nothing was chosen on them; the JACO, default engine settings, seed 0, `ers evaluate` with each model.",
            *extra["--around"])
    if "--mixed" in extra:
        val_text += family_section(
            'The "mixed" family (a third validation family: other targets and mounts)',
            "Twelve scenes (`benchmarks/scenes/mixed/`, `make_scenes.py`'s `make_mixed`, seeds 4001–4012): the "
            "\"around\" family's obstacles with a cup, a bottle (r 3 cm, 18 cm), a wide mug (r 5 cm, 10 cm) or a "
            "6 x 6 x 15 cm box as the target, and the arm base on the table plane or 0.10 / 0.20 m below the table "
            "top (the table a 4 cm slab); each scene's header says which. The estimate starts from each scene's own "
            "exact empty map (docs/SCENES.md, \"Targets and mounts\"). Nothing was chosen on them; the JACO.",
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
    text = f"""# Results: the paper's Table 1, reproduced

`ers evaluate benchmarks/scenes/*.yaml --out runs/eval` on the seven scenes of
`benchmarks/scenes/` (made by `benchmarks/make_scenes.py`: the paper's obstacle counts 3, 3, 2, 2,
4, 4, 8; boxes and cylinders 0.10–0.30 m, 0.2–0.75 m from the cup, all on the table), default engine
settings, seed 0, with the two shipped estimators on the same exact maps:

- the **per-direction estimate** (the default, `data/models/jaco.json`, {model.n_samples_} training
  samples, dataset hash `{str(prov.get('dataset_hash', ''))[:12]}`): the approach directions each
  obstacle leaves, counted like the exact map ([BLOCKING.md](BLOCKING.md#the-per-direction-estimate));
- the **paper's Eq. 4** (`--model eq4`, `data/models/jaco-eq4.json`, the same 1300 obstacles, their maps by engine 3): the empty map
  minus one Gaussian per obstacle.

Machine: {machine}; {date.today()}. Written by `benchmarks/write_results.py`.

## The per-direction estimate (shipped default)

{summary_markdown(rows)}
## The paper's Eq. 4 (`--model eq4`)

{summary_markdown(rows4)}
- **ARE**: mean {mean_are:.3f} with the per-direction estimate, {mean4:.3f} with Eq. 4, against the
  paper's {paper_mean:.3f} (target: no worse). The per-direction estimate was chosen, and its settings
  fixed, on the single-obstacle dataset (5-fold cross-validation) and on twelve validation scenes drawn
  like these from other seeds (`benchmarks/scenes/validation/`), never on these seven (their results:
  below; the choice: [BLOCKING.md](BLOCKING.md#the-per-direction-estimate)). Unlike the
  paper's, our error does not grow with the number of obstacles (their 8-obstacle scene: 0.206): our
  scenes keep every obstacle on the table, on one side of the cup, so more obstacles mostly block
  bases that are blocked anyway.
- **Error types** (Figure 7 of each scene, `runs/eval/<scene>/figure7.png`). With Eq. 4, as in the
  paper, at the boundaries of the feasible region: Type 3 (an infeasible base believed feasible) on the
  outer rim of the reachable ring, where an obstacle removes the only directions left from every base
  on its side, and Type 2 (a feasible base overlooked) between the obstacles, where the sum of Gaussians
  blanks gaps the exact engine finds. The per-direction estimate has {sum(r["type2"] for r in rows)} Type 2
  and {sum(r["type3"] for r in rows)} Type 3 cells in all (Eq. 4: {sum(r["type2"] for r in rows4)} and
  {sum(r["type3"] for r in rows4)}); since it checks the arm's body at the cached grasps (2026-12-18) and
  at the other IK branches (2026-12-21) most of its error is Type 1, a count off by a fraction of a
  direction: a direction whose only clear grasp is another branch, kept with that case's learned chance.
- **Placement quality** (exact ERS at the arm base chosen from the estimate, over the best exact ERS of
  the grid cells where the wheelchair can put its arm base): with the per-direction estimate
  {min(q):.2f} at worst (target ≥ 0.9), and the chosen base's exact ERS is > 0 in every scene (lowest
  {min(c for c in chosen if c is not None):.2f}); with Eq. 4 {min(q4):.2f} at worst. A quality above 1
  means the chosen base, which lies between grid cells, beats every cell. `ers place --rerank` (the
  estimate's best pose and its three runners-up checked by the exact engine at their arm bases, about
  1 s each, the best exact one kept) reaches
  {min(r['reranked_quality'] for r in rows if r.get('reranked_quality') is not None):.2f} at worst with either model.

{val_text}## Timings, next to the paper's

| one 20 x 20 map (median over the seven scenes, this run) | this machine | the paper |
|---|---|---|
| ERS_est, per-direction (default), a new scene | {med(rows, "estimate_seconds")} | 0.82 s |
| ERS_est, per-direction (default), the same scene again | {med(rows, "estimate_seconds_same")} | |
| ERS_est, Eq. 4, a new scene | {med(rows4, "estimate_seconds")} | 0.82 s |
| ERS_est, Eq. 4, the same scene again | {med(rows4, "estimate_seconds_same")} | |
| ERS_act, one 20 x 20 x 17 map (as computed for this run) | {sorted(ex_s)[len(ex_s) // 2]:.1f} s | 26 minutes |

"A new scene" is a scene no memo of the estimate has seen (every obstacle moved by 0.1 µm,
`evaluate.estimate_timings`), in a process that has estimated once (model loaded, grasp checker
built); "the same scene again" is every memo warm. One obstacle moved, the first call of a process and
`ers estimate`'s wall time are in [BENCHMARKS.md](BENCHMARKS.md) (`benchmarks/bench_user_cost.py`).
The exact times are those of this run; `benchmarks/bench_exact.py` measures them on an idle machine.

## What changed, and why

- **2026-12-16, the per-direction map rounds its count** (issue 13): the map (`estimate()`,
  `map.json`, `ers evaluate`) gives the estimated count of directions rounded to a whole number over
  CDGT_max; placement and the calibration read the unrounded count, so no placement changed. Chosen on
  the validation scenes (mean ARE 0.041 → 0.038) and checked on the other families (figures above).
  Also measured and not kept: the JACO's models retrained on a dataset recomputed by engine 4 (1300
  samples, 51 min on 2 cores). On the validation families they were no better than the shipped models
  with engine 4's empty maps and sweeps: validation 0.0375 against 0.0378 but its worst scene 0.073
  against 0.068, "around" 0.034 against 0.033. The shipped models stay.

- **2026-12-16, engine 4: grasps a robot can execute** (issue 12). Every exact map changed, on
  purpose: the approach now stops at the open hand's first contact with the target instead of putting
  the grasp frame on the cup's axis (where the palm was 2.8 cm inside the cup), the cup counts for every
  link during the approach (before, any link could pass through it), the approach is checked every
  0.01 rad of joint motion (before, only at its 1 cm IK steps), the top grasp tries four rolls, a base
  whose home configuration collides is `in_collision` (not `no_path`), and a target wider than the open
  hand cannot be grasped. On the JACO's Table 1 scenes the CDGT changed in 585 of 2,800 cells (310 up,
  275 down; feasible cells 1,430 → 1,489), on the validation scenes in 864 of 4,800 (feasible 2,378 →
  2,580), on the "around" family in 1,203 of 4,800 (2,450 → 2,593). The shipped models' empty maps and
  hand sweeps were recomputed by engine 4 (`benchmarks/refresh_models.py`; the learned terms are the
  engine-3 datasets'), and the estimate's top grasp survives when any of the four rolls clears. Mean ARE
  of the per-direction estimate against the new exact maps: Table 1 0.040 (0.040 before), validation
  0.041 (0.042), "around" 0.033 (0.040); the calibration was refitted on the new validation maps. The
  UR5's plates open 5.5 cm: it cannot grasp the 8 cm cup of these scenes, so its rows are gone (Per arm).

- **2026-12-16, the base link's rule** (issue 13): an estimate is now 0 at a base whose arm base
  link stands in a padded box or cylinder, as the exact map always is there (every configuration
  collides). The rule reads the base link's lowest 2 cm (its "ring", shipped in the model's
  provenance; the learned terms are untouched). On the JACO's exact maps it zeroes 209 cells of the
  Table 1 scenes, 419 of the validation scenes and 380 of the "around" family, and the exact CDGT is 0
  at every one of them. It removes Type 3 errors only: the per-direction estimate's mean ARE on Table 1
  went from 0.047 to 0.040, on the validation scenes from 0.050 to 0.042; the placements are the same.

- **2026-12-16, the analytical IK from EAIK** (the arm as data): the exact maps of the seven Table 1
  scenes, the twelve validation scenes and the default scene are the same as before, cell by cell
  (every status, CDGT and path length); the joint values written to `grasps.jsonl` differ by at most
  7.3e-13 rad in the 23,373 of 136,000 records with a configuration (the shipped empty map was
  recomputed too: EAIK's arithmetic instead of the former hand-written solver's). The estimates and the placements are
  identical (to the last bit), so every figure above stands. Other arms (`ers arms`) have exact maps
  but no trained estimate yet: their rows come with their datasets (docs/ARMS.md).
"""
    text = keep_change_entries(keep_other_sections(text, Path("docs/RESULTS.md")), Path("docs/RESULTS.md"))
    Path("docs/RESULTS.md").write_text(text)
    print("wrote docs/RESULTS.md")
    return 0


if __name__ == "__main__":
    sys.exit(main())
