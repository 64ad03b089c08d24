"""ARE of the estimate with and without the re-check of each cached grasp's path home -> pre-grasp.

    ERS_CACHE_DIR=/tmp/ers-cache-x .venv/bin/python benchmarks/recheck_path.py EXACT.npz SCENE ... [--path]
        [--workers 2]

SCENE: a scene file, or ``ur5:bottle1`` .. ``ur5:bottle3`` (the UR5 bottle scenes of
``benchmarks/ur5_bottle_are.py``, 12 x 12 cells). The exact maps (default engine settings, seed 0) are
computed once and kept in EXACT.npz (by scene name); each run prints every scene's ARE (Eq. 11) and
Type 1/2/3 counts, and each family's (the scene file's folder) mean ARE. ``--path``: the body check
also re-checks the cached path of each cached grasp (``RecheckOptions(max_joint_step, path=True)``,
the exact engine's resolution) instead of the approach configurations alone (the default,
:data:`ease_of_reach.blocking.body.RECHECK`). Run it once with and once without.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path


def load(spec: str):
    from ease_of_reach.scene import load_scene, scene_from_dict

    if spec.startswith("ur5:"):
        sys.path.insert(0, str(Path(__file__).resolve().parent))
        from ur5_bottle_are import scene_dict

        return "ur5-bottle", spec[4:], scene_from_dict(scene_dict(spec[4:], "ur5"))
    p = Path(spec)
    return p.parent.name, p.stem, load_scene(p)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("exact")
    ap.add_argument("scenes", nargs="+")
    ap.add_argument("--path", action="store_true")
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()

    import numpy as np

    from ease_of_reach.arm.recheck import RecheckOptions
    from ease_of_reach.blocking import body
    from ease_of_reach.estimate import estimate
    from ease_of_reach.exact import ExactOptions, compute_exact
    from ease_of_reach.metrics import accuracy
    from ease_of_reach.planning import silence_leak_warnings

    silence_leak_warnings()
    if args.path:
        body.RECHECK = RecheckOptions(max_joint_step=ExactOptions().max_joint_step, path=True)
    exact = dict(np.load(args.exact)) if os.path.exists(args.exact) else {}
    families: dict = {}
    for spec in args.scenes:
        family, name, scene = load(spec)
        key = f"{family}/{name}"
        if key not in exact:
            exact[key] = compute_exact(scene, ExactOptions(), seed=0, workers=args.workers).map.ers
            np.savez(args.exact, **exact)
        t = time.perf_counter()
        est = estimate(scene)
        acc = accuracy(est.ers, exact[key])
        families.setdefault(family, []).append(acc.are)
        print(f"{key}: ARE {acc.are:.4f} over {acc.relevant} cells, Type 1/2/3 {acc.type1}/{acc.type2}/{acc.type3} "
              f"({time.perf_counter() - t:.1f} s)", flush=True)
    for family, ares in families.items():
        print(f"{family}: mean ARE {np.mean(ares):.4f} over {len(ares)} scenes ({'path' if args.path else 'no path'})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
