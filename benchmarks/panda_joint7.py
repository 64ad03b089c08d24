"""How many grasps the Panda's exact map misses by locking joint 7 at four values (docs/MODEL.md).

The shipped Panda arm file under other names, joint 7 locked at n values evenly spread over its range
(the ends left out), and the exact engine's map of the empty default scene on a small grid for each:
the CDGT sum per n, the cells that rise against the shipped four values, and none that fall.

    PYTHONPATH=src python benchmarks/panda_joint7.py [--cells 10] [--spacing 0.15] [--values 12 26 52]

Writes nothing but a temporary folder (its arm files, and the empty-map cache when ``ERS_CACHE_DIR``
is not set). Lengths in metres, angles in radians.
"""

from __future__ import annotations

import argparse
import os
import re
import tempfile
import time
from pathlib import Path

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cells", type=int, default=10)
    ap.add_argument("--spacing", type=float, default=0.15)
    ap.add_argument("--values", type=int, nargs="+", default=[12, 26, 52])
    ap.add_argument("--workers", type=int, default=None)
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="panda-joint7-"))
    os.environ.setdefault("ERS_CACHE_DIR", str(tmp / "cache"))

    from ease_of_reach.arm.catalog import describe_arm
    from ease_of_reach.arm.model import get_arm
    from ease_of_reach.exact import compute_exact
    from ease_of_reach.scene import load_default_scene, scene_from_dict

    src = describe_arm("panda").source.read_text()
    i = get_arm("panda").spec.joints.index("panda_joint7")
    m = get_arm("panda").kinematic_model
    lo, hi = float(m.lowerPositionLimit[i]), float(m.upperPositionLimit[i])
    d = load_default_scene().empty().to_dict()
    d["grid"] = {"cells": args.cells, "spacing": args.spacing}
    arms = [("panda", "panda")]
    for n in args.values:
        vals = np.linspace(lo, hi, n + 2)[1:-1]
        text = re.sub(r"locked: \{panda_joint7: \[.*\]\}",
                      "locked: {panda_joint7: [" + ", ".join(repr(round(float(v), 6)) for v in vals) + "]}",
                      src.replace("name: panda", f"name: panda{n}"))
        f = tmp / f"panda{n}.yaml"
        f.write_text(text)
        arms.append((f"panda{n}", str(f)))
    base = None
    print(f"empty default scene, {args.cells} x {args.cells} cells {args.spacing} m apart; joint 7 in "
          f"[{lo:.4f}, {hi:.4f}] rad")
    for name, path in arms:
        scene = scene_from_dict({**d, "arm": {"name": path}})
        t0 = time.perf_counter()
        c = compute_exact(scene, workers=args.workers, progress=False).map.cdgt
        dt = time.perf_counter() - t0
        base = c if base is None else base
        print(f"{name:8s} CDGT sum {int(c.sum()):5d} ({100 * (c.sum() / base.sum() - 1):+.1f} %), max {int(c.max())}, "
              f"cells up {int((c > base).sum())}, down {int((c < base).sum())}, largest rise {int((c - base).max())}; "
              f"{dt:.1f} s")


if __name__ == "__main__":
    main()
