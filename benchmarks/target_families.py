"""The validation scenes with other targets and mounts (issue 12): the same obstacles, another target.

    python benchmarks/target_families.py make              # writes benchmarks/scenes/targets/<family>/valNN.yaml
    python benchmarks/target_families.py table ROOT        # the Markdown table of ROOT/<family>{,-eq4}/summary.json
    python benchmarks/target_families.py compare ROOT      # per-direction ARE on the family's own empty map vs the cup's

Families (from the 12 validation scenes, ``benchmarks/scenes/validation``): ``cup`` (the scenes as they
are), ``bottle`` (radius 3 cm, height 18 cm), ``mug`` (radius 5 cm, height 10 cm), ``box`` (6 x 6 x 15 cm),
``below10`` and ``below20`` (the cup, the arm base 0.10 / 0.20 m below the table top: the table is then a
slab, 4 cm thick, of the scene's footprint). An obstacle the new target would overlap is left out (the
count is in each file's header). Run ``ers evaluate`` on each family, per-direction into ROOT/<family>
and, on the same exact maps, Eq. 4 into ROOT/<family>-eq4. Lengths are metres.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import yaml

HERE = Path(__file__).resolve().parent
VALIDATION = HERE / "scenes" / "validation"
OUT = HERE / "scenes" / "targets"

FAMILIES = {
    "bottle": {"target": {"radius": 0.03, "height": 0.18}},
    "mug": {"target": {"radius": 0.05, "height": 0.10}},
    "box": {"target": {"shape": "box", "size": [0.06, 0.06, 0.15]}},
    "below10": {"below": 0.10},
    "below20": {"below": 0.20},
}


def variant(scene: dict, spec: dict) -> tuple[dict, int]:
    """``scene`` (a scene dict) with the family's target or mount; and how many obstacles were left out."""
    from ease_of_reach.scene import Target, shapes_overlap, scene_from_dict

    d = json.loads(json.dumps(scene))
    if "target" in spec:
        t = {"position": d["target"]["position"], **spec["target"]}
        d["target"] = t
        target = Target(**t)
        kept = []
        for o in d["obstacles"]:
            ob = scene_from_dict({**d, "obstacles": [o], "target": scene["target"]}).obstacles[0]
            if not shapes_overlap(ob, target):
                kept.append(o)
        dropped = len(d["obstacles"]) - len(kept)
        d["obstacles"] = kept
    else:
        d["arm"] = {**d.get("arm", {}), "base_height": round(d["table"]["height"] - spec["below"], 6)}
        dropped = 0
    scene_from_dict(d)  # valid
    return d, dropped


def make() -> None:
    for fam, spec in FAMILIES.items():
        folder = OUT / fam
        folder.mkdir(parents=True, exist_ok=True)
        for src in sorted(VALIDATION.glob("val*.yaml")):
            scene = yaml.safe_load(src.read_text())
            d, dropped = variant(scene, spec)
            head = (f"# {src.stem} with the '{fam}' target/mount (benchmarks/target_families.py); "
                    f"{dropped} obstacle(s) left out that the target would overlap\n")
            (folder / src.name).write_text(head + yaml.safe_dump(d, sort_keys=False))
        print(folder)


def table(root: Path) -> None:
    print("| family (scenes) | estimator | mean ARE | largest ARE | Type 1/2/3 | placement quality min / mean |")
    print("|---|---|---|---|---|---|")
    for fam in ("cup", *FAMILIES):
        for kind, suffix in (("per-direction", ""), ("Eq. 4", "-eq4")):
            f = root / f"{fam}{suffix}" / "summary.json"
            if not f.exists():
                continue
            rows = json.loads(f.read_text())["scenes"]
            are = np.array([r["are"] for r in rows])
            q = [r["placement_quality"] for r in rows if r.get("placement_quality") is not None]
            t = [sum(r[k] for r in rows) for k in ("type1", "type2", "type3")]
            qs = f"{min(q):.2f} / {np.mean(q):.2f}" if q else "-"
            print(f"| {fam} ({len(rows)}) | {kind} | {are.mean():.3f} | {are.max():.3f} | {t[0]}/{t[1]}/{t[2]} | {qs} |")


def compare(root: Path) -> None:
    """Mean per-direction ARE of each family with the estimate on its own exact empty map (what
    ``ers estimate`` does) and on the trained cup's (the model's own map: the extrapolation before)."""
    from ease_of_reach.estimate import load_model, rounded_count
    from ease_of_reach.grid import ErsMap
    from ease_of_reach.metrics import are
    from ease_of_reach.scene import load_scene

    print("| family | mean ARE, own empty map | mean ARE, the cup's empty map |")
    print("|---|---|---|")
    model = load_model()
    for fam in FAMILIES:
        own, cup = [], []
        for src in sorted((OUT / fam).glob("val*.yaml")):
            d = root / fam / src.stem
            if not (d / "exact.json").exists():
                continue
            exact = ErsMap.load(d / "exact.json")
            est = ErsMap.load(d / "estimate.json")
            scene = load_scene(src)
            X, Y = np.meshgrid(exact.x, exact.y)
            trained = rounded_count(model, model.ers_at(scene, np.column_stack([X.ravel(), Y.ravel()])).reshape(X.shape))
            own.append(are(np.asarray(est.ers), np.asarray(exact.ers)))
            cup.append(are(trained, np.asarray(exact.ers)))
        if own:
            print(f"| {fam} ({len(own)}) | {np.mean(own):.3f} | {np.mean(cup):.3f} |")


if __name__ == "__main__":
    if sys.argv[1:2] == ["make"]:
        make()
    elif sys.argv[1:2] == ["table"] and len(sys.argv) == 3:
        table(Path(sys.argv[2]))
    elif sys.argv[1:2] == ["compare"] and len(sys.argv) == 3:
        compare(Path(sys.argv[2]))
    else:
        sys.exit(__doc__)
