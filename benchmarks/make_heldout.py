"""Write benchmarks/scenes/heldout/: the held-out family, which no choice of the estimate ever saw.

Twelve scenes (seeds 5001-5012; Table 1 1001.., validation 2001.., "around" 3001.., "mixed" 4001..),
drawn once and frozen (their README says at which commit): on the "around" family's table (its near
edge 0.25 m from the primary target), with

* a target drawn from the "mixed" family's four (the 8 cm cup, a bottle, a wide mug, a box), the arm
  base on the table plane or 0.10 / 0.20 m below the table top (a 4 cm slab), and in four scenes of
  twelve a second target (a cup or a bottle, weight 0.5 or 1) 0.3-0.6 m from the first;
* 2 to 8 obstacles at every bearing, 0.15-1.0 m from the primary target: boxes of unequal sides,
  cylinders, and meshes (a cone, a capsule, an L-shaped block, a wedge; STL files in ``meshes/``, each
  checked by the exact engine as its convex hull).

    .venv/bin/python benchmarks/make_heldout.py        # rewrites the family: do not, once results are on it
    .venv/bin/python benchmarks/make_heldout.py --out benchmarks/scenes/heldout2 --seed-base 6000   # a new one

A family for another arm (issue 29: the UR5, whose 5.5 cm plates fit none of the mixed family's targets
but the bottle): ``--arm NAME`` writes ``arm: {name: NAME}`` in each scene, ``--narrow`` draws the targets
from :data:`NARROW_TARGETS` (bottles, a can and a box at most 5 cm across) instead, ``--cells N`` writes
the grid (N x N cells 0.1 m apart) into each scene; the same seeds give the same obstacles' draws only
while the targets' draws agree, so a narrow family is a family of its own:

    .venv/bin/python benchmarks/make_heldout.py --out benchmarks/scenes/heldout_ur5 --seed-base 7000 --arm ur5 --narrow --cells 12

A family is held out until a choice is made because of a figure on it; then a new one is drawn with new
seeds (the second, ``heldout2``, seeds 6001-6012, when the first had served to choose how the estimate
reads a mesh: docs/RESULTS.md).

Evaluate it (the exact maps and both estimators; the Eq. 4 run reuses the first run's exact maps):

    ers evaluate benchmarks/scenes/heldout/*.yaml --out runs/eval-heldout
    mkdir -p runs/eval-heldout-eq4 && for d in runs/eval-heldout/h*; do mkdir -p runs/eval-heldout-eq4/$(basename $d); \\
        cp $d/exact.json runs/eval-heldout-eq4/$(basename $d)/; done
    ers evaluate benchmarks/scenes/heldout/*.yaml --out runs/eval-heldout-eq4 --model eq4
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from make_scenes import AROUND_TABLE, MIXED_BELOW, MIXED_TARGETS, _fill

SEED_BASE = 5000
COUNTS = (2, 3, 4, 5, 6, 8, 2, 3, 4, 5, 6, 8)
#: The scenes (1-based) with a second target.
TWO_TARGETS = (3, 6, 9, 12)
OUT = Path(__file__).resolve().parent / "scenes" / "heldout"
MESHES = ("cone.stl", "capsule.stl", "lblock.stl", "wedge.stl")
#: Targets a 5.5 cm hand fits (the UR5's and UR3's plates; ``--narrow``), four as the mixed family's: the
#: bottle of benchmarks/ur5_bottle_are.py (5 cm across, 15 cm tall), a can (4 cm, 10 cm), a tall bottle
#: (4.5 cm, 18 cm) and a 4.5 x 4.5 x 12 cm box (its yaw drawn as the mixed family's box's); m.
NARROW_TARGETS = (
    {"radius": 0.025, "height": 0.15},
    {"radius": 0.02, "height": 0.10},
    {"radius": 0.0225, "height": 0.18},
    {"shape": "box", "size": [0.045, 0.045, 0.12]},
)


def prism(polygon, height: float):
    """A closed triangle mesh: the polygon (counter-clockwise, star-shaped from its first vertex; m)
    extruded from z = 0 to ``height`` (m)."""
    import trimesh

    p = np.asarray(polygon, dtype=float)
    n = len(p)
    v = np.vstack([np.column_stack([p, np.zeros(n)]), np.column_stack([p, np.full(n, height)])])
    faces = [[0, k + 1, k] for k in range(1, n - 1)] + [[n, n + k, n + k + 1] for k in range(1, n - 1)]
    for k in range(n):
        j = (k + 1) % n
        faces += [[k, j, n + j], [k, n + j, n + k]]
    m = trimesh.Trimesh(v, np.array(faces), process=True)
    m.fix_normals()
    return m


def write_meshes(folder: Path) -> None:
    """The four mesh obstacles (metres, their frame's origin at their footprint's middle)."""
    import trimesh

    folder.mkdir(parents=True, exist_ok=True)
    trimesh.creation.cone(radius=0.07, height=0.22, sections=24).export(folder / "cone.stl")
    trimesh.creation.capsule(height=0.16, radius=0.04, count=[12, 12]).export(folder / "capsule.stl")
    # an L-shaped block (concave: the engine checks its hull), listed from its inner corner
    prism([(-0.04, -0.02), (-0.04, 0.08), (-0.1, 0.08), (-0.1, -0.08), (0.1, -0.08), (0.1, -0.02)],
          0.12).export(folder / "lblock.stl")
    # a wedge: a right triangle 0.2 m long and 0.12 m high, 0.12 m thick, standing on its long side
    w = prism([(-0.1, -0.06), (0.1, -0.06), (-0.1, 0.06)], 0.12)
    w.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
    w.apply_translation(-w.bounds.mean(axis=0) * [1, 1, 0])
    w.export(folder / "wedge.stl")


def make_heldout(i: int, count: int, seed_base: int = SEED_BASE, out: Path = OUT, arm: str | None = None,
                 narrow: bool = False, cells: int | None = None) -> tuple[dict, str]:
    """Scene ``i`` (1-based) of the family drawn from seeds ``seed_base + i`` (its meshes in ``out``) and its
    header line; ``arm``: the scene's arm (a name; None: the default arm, no ``name`` written); ``narrow``:
    its targets from :data:`NARROW_TARGETS`; ``cells``: a grid of that many cells a side, 0.1 m apart
    (None: the default grid, no ``grid`` written)."""
    rng = np.random.default_rng(seed_base + i)
    targets_from = NARROW_TARGETS if narrow else MIXED_TARGETS
    target = {"position": [0.0, 0.0], **targets_from[int(rng.integers(len(targets_from)))]}
    if target.get("shape") == "box":
        target["yaw"] = round(float(rng.uniform(-np.pi / 4, np.pi / 4)), 3)
    below = MIXED_BELOW[int(rng.integers(len(MIXED_BELOW)))]
    mount = ({"name": arm} if arm else {}) | ({"base_height": round(AROUND_TABLE["height"] - below, 3)} if below else {})
    extra = {"arm": mount} if mount else {}
    targets = [target]
    if i in TWO_TARGETS:
        while True:
            d, b = rng.uniform(0.3, 0.6), rng.uniform(-np.pi / 2, np.pi / 2)
            x, y = d * np.cos(b), d * np.sin(b)
            if 0.0 < x < 1.0 and abs(y) < 0.8:
                break
        second = {"position": [round(float(x), 3), round(float(y), 3)],
                  **targets_from[int(rng.integers(2))], "weight": float(rng.choice([0.5, 1.0]))}
        targets = [dict(target, weight=1.0), second]
    fp = AROUND_TABLE["footprint"]
    x0, x1 = fp["center"][0] - fp["size"][0] / 2, fp["center"][0] + fp["size"][0] / 2
    y1 = fp["size"][1] / 2

    def draw(rng):
        d, b, s = rng.uniform(0.15, 1.0), rng.uniform(-np.pi, np.pi), rng.uniform(0.10, 0.32)
        x, y = d * np.cos(b), d * np.sin(b)
        if x - s / 2 < x0 or x + s / 2 > x1 or abs(y) + s / 2 > y1:
            return None  # must stand on the table
        h = round(float(rng.uniform(0.08, 0.35)), 3)
        pos = [round(float(x), 3), round(float(y), 3)]
        yaw = round(float(rng.uniform(-np.pi, np.pi)), 3)
        u = rng.random()
        if u < 0.4:
            return {"shape": "box", "position": pos, "size": [round(float(s), 3), round(float(s * rng.uniform(0.5, 1.0)), 3), h],
                    "yaw": yaw}
        if u < 0.7:
            return {"shape": "cylinder", "position": pos, "radius": round(float(s) / 2, 3), "height": h}
        return {"shape": "mesh", "file": str(out / "meshes" / MESHES[int(rng.integers(len(MESHES)))]),
                "position": pos, "yaw": yaw}

    scene = _fill(rng, count, AROUND_TABLE, draw, 4000, targets if len(targets) > 1 else target, extra or None)
    if cells is not None:
        scene["grid"] = {"cells": int(cells), "spacing": 0.1}
    for o in scene["obstacles"]:
        if o["shape"] == "mesh":
            o["file"] = "meshes/" + Path(o["file"]).name  # relative to the scene file's folder
    kinds = ", ".join(f"{sum(o['shape'] == k for o in scene['obstacles'])} {k}" for k in ("box", "cylinder", "mesh"))
    what = ("a box" if target.get("shape") == "box" else f"a cylinder r {target['radius']:g} m h {target['height']:g} m")
    header = (f"# held-out scene {i}" + (f" for the {arm}" if arm else "") + f": {what}" + (" and a second target" if len(targets) > 1 else "")
              + f", the arm base {below:g} m below the table top, {count} obstacles at every bearing ({kinds}); "
              "generated by benchmarks/make_heldout.py, seed " + str(seed_base + i))
    return scene, header


def main(argv=None) -> None:
    import argparse

    import yaml

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=OUT, help="the family's folder (default: benchmarks/scenes/heldout)")
    ap.add_argument("--seed-base", type=int, default=SEED_BASE, help="scene i's seed is this + i (default 5000)")
    ap.add_argument("--arm", default=None, help="the scenes' arm, a name (default: none written, the default arm)")
    ap.add_argument("--narrow", action="store_true",
                    help="targets a 5.5 cm hand fits (bottles, a can, a box; NARROW_TARGETS) instead of the mixed family's")
    ap.add_argument("--cells", type=int, default=None,
                    help="write a grid of this many cells a side, 0.1 m apart (default: none written, the default grid)")
    args = ap.parse_args(argv)
    out = args.out.resolve()
    write_meshes(out / "meshes")
    for i, n in enumerate(COUNTS, start=1):
        scene, header = make_heldout(i, n, args.seed_base, out, args.arm, args.narrow, args.cells)
        (out / f"heldout{i:02d}.yaml").write_text(header + "\n" + yaml.safe_dump(scene, sort_keys=False))
        print(header)


if __name__ == "__main__":
    main()
