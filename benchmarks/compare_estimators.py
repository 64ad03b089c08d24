"""Compare blocking models on multi-obstacle scenes whose exact maps are already computed.

    .venv/bin/python benchmarks/compare_estimators.py EXACT_DIR MODEL.json [MODEL.json ...]

EXACT_DIR holds one folder per scene with the ``map.json`` of ``ers exact`` (its scene is read from
the map's metadata), e.g. the validation scenes::

    for f in benchmarks/scenes/validation/*.yaml; do
        .venv/bin/ers exact $f --out runs/val/$(basename $f .yaml); done

Prints, per scene and model, the ARE (Eq. 11) and the Type 1/2/3 counts, then each model's mean ARE.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from ease_of_reach.estimate import estimate, load_model  # noqa: E402
from ease_of_reach.grid import ErsMap  # noqa: E402
from ease_of_reach.metrics import accuracy  # noqa: E402
from ease_of_reach.scene import scene_from_dict  # noqa: E402


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) < 2:
        print(__doc__, file=sys.stderr)
        return 2
    root, models = Path(argv[0]), [(Path(p).stem, load_model(p)) for p in argv[1:]]
    maps = sorted(root.glob("*/map.json"))
    res = {name: [] for name, _ in models}
    for mp in maps:
        exact = ErsMap.load(mp)
        scene = scene_from_dict(exact.meta["scene"])
        line = [f"{mp.parent.name:10s} {len(scene.obstacles)} obst"]
        for name, m in models:
            a = accuracy(estimate(scene, m).ers, exact.ers)
            res[name].append(a.are)
            line.append(f"{name}: ARE {a.are:.3f} T1/T2/T3 {a.type1}/{a.type2}/{a.type3}")
        print(" | ".join(line))
    for name, v in res.items():
        print(f"mean ARE {name}: {np.mean(v):.4f} over {len(v)} scenes")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
