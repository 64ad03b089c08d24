"""Write benchmarks/scenes/scene1..7.yaml: the paper's Table 1 scene collection, reproducibly.

Also benchmarks/scenes/validation/val01..12.yaml: twelve more scenes drawn the same way from other
seeds (2, 3, 4, 5, 6 and 8 obstacles, twice each), for choosing between estimators without looking at
the Table 1 scenes (docs/BLOCKING.md); and benchmarks/scenes/around/around01..12.yaml, a second
validation family drawn differently (obstacles at every bearing, 0.15-1.0 m from the cup, some between
it and the wheelchair; :func:`make_around`); and benchmarks/scenes/mixed/mixed01..12.yaml, a third one
with other targets and mounts (:func:`make_mixed`).

Obstacle counts as in the paper's Table 1 (3, 3, 2, 2, 4, 4, 8). Every obstacle stands on the table
(inside its footprint), its centre 0.2–0.75 m from the cup and its size 0.10–0.30 m (inside the
training range of 0.10–0.50 m; smaller, so that eight fit on the table), mostly cubes, some
cylinders, with random yaw; none overlaps the cup or another. The cup stands 0.10 m inside the
table's near edge (x = -0.10 is the edge), as in the default scene.

    .venv/bin/python benchmarks/make_scenes.py
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

COUNTS = (3, 3, 2, 2, 4, 4, 8)
TABLE = {"height": 0.75, "footprint": {"center": [0.6, 0.0], "size": [1.4, 1.6], "yaw": 0.0}}
TARGET = {"position": [0.0, 0.0], "radius": 0.04, "height": 0.12}


VALIDATION_COUNTS = (2, 3, 4, 5, 6, 8, 2, 3, 4, 5, 6, 8)


def _fill(rng, count: int, table: dict, draw, tries: int, target: dict = TARGET, extra: dict | None = None) -> dict:
    """A scene on ``table`` with ``count`` obstacles, each ``draw(rng)`` (a dict, or None when it falls
    off the table) kept when the scene stays valid (no overlap), ``tries`` draws a round; ``extra``:
    more scene fields (e.g. ``arm``)."""
    from ease_of_reach.scene import scene_from_dict

    extra = extra or {}
    while True:
        obstacles = []
        for _ in range(tries):
            if len(obstacles) == count:
                break
            o = draw(rng)
            if o is None:
                continue
            try:
                scene_from_dict({"table": table, "target": target, "obstacles": obstacles + [o], **extra})
            except Exception:
                continue
            obstacles.append(o)
        if len(obstacles) == count:
            return {"table": table, "target": target, "obstacles": obstacles, **extra}


def make(i: int, count: int, seed_base: int = 1000) -> dict:
    x0 = TABLE["footprint"]["center"][0] - TABLE["footprint"]["size"][0] / 2
    y1 = TABLE["footprint"]["size"][1] / 2

    def draw(rng):
        d = rng.uniform(0.2, 0.75)
        b = rng.uniform(-np.pi / 2 - 0.3, np.pi / 2 + 0.3)
        s = rng.uniform(0.10, 0.30)
        x, y = d * np.cos(b), d * np.sin(b)
        if x - s / 2 < x0 or abs(y) + s / 2 > y1:
            return None  # must stand on the table
        if rng.random() < 0.7:
            return {"shape": "box", "position": [round(float(x), 3), round(float(y), 3)], "size": [round(float(s), 3)] * 2 + [round(float(rng.uniform(0.1, 0.35)), 3)],
                    "yaw": round(float(rng.uniform(-np.pi / 4, np.pi / 4)), 3)}
        return {"shape": "cylinder", "position": [round(float(x), 3), round(float(y), 3)], "radius": round(float(s) / 2, 3),
                "height": round(float(rng.uniform(0.1, 0.35)), 3)}

    return _fill(np.random.default_rng(seed_base + i), count, TABLE, draw, 2000)


#: The second validation family (issue 13): obstacles at every bearing around the cup, some between
#: the cup and the wheelchair, some beyond 0.75 m; 2 to 8 of them, sizes 0.10-0.32 m. The table's near
#: edge is 0.25 m from the cup (x = -0.25), so that obstacles fit on the wheelchair's side of the cup.
AROUND_TABLE = {"height": 0.75, "footprint": {"center": [0.45, 0.0], "size": [1.4, 1.8], "yaw": 0.0}}
AROUND_COUNTS = (2, 3, 4, 5, 6, 8, 2, 3, 4, 5, 6, 8)


def make_around(i: int, count: int, seed_base: int = 3000, target: dict = TARGET, extra: dict | None = None,
                rng=None) -> dict:
    """Scene ``i`` of the "around" family: seeds 3001.. (Table 1: 1001.., validation: 2001..)."""
    fp = AROUND_TABLE["footprint"]
    x0, x1 = fp["center"][0] - fp["size"][0] / 2, fp["center"][0] + fp["size"][0] / 2
    y1 = fp["size"][1] / 2

    def draw(rng):
        d = rng.uniform(0.15, 1.0)
        b = rng.uniform(-np.pi, np.pi)
        s = rng.uniform(0.10, 0.32)
        x, y = d * np.cos(b), d * np.sin(b)
        if x - s / 2 < x0 or x + s / 2 > x1 or abs(y) + s / 2 > y1:
            return None  # must stand on the table
        h = round(float(rng.uniform(0.08, 0.35)), 3)
        if rng.random() < 0.6:
            return {"shape": "box", "position": [round(float(x), 3), round(float(y), 3)],
                    "size": [round(float(s), 3), round(float(s * rng.uniform(0.5, 1.0)), 3), h],
                    "yaw": round(float(rng.uniform(-np.pi / 2, np.pi / 2)), 3)}
        return {"shape": "cylinder", "position": [round(float(x), 3), round(float(y), 3)],
                "radius": round(float(s) / 2, 3), "height": h}

    return _fill(rng if rng is not None else np.random.default_rng(seed_base + i), count, AROUND_TABLE, draw, 4000,
                 target, extra)


#: The third validation family (issues 12 and 13): the "around" family's obstacles with the targets and
#: mounts of the "real targets" issue: a cup, a bottle, a wide mug or a box, and the arm base on the
#: table plane or 0.10 / 0.20 m below the table top (the table is then a 4 cm slab).
MIXED_TARGETS = (
    {"radius": 0.04, "height": 0.12},
    {"radius": 0.03, "height": 0.18},
    {"radius": 0.05, "height": 0.10},
    {"shape": "box", "size": [0.06, 0.06, 0.15]},
)
MIXED_BELOW = (0.0, 0.10, 0.20)


def make_mixed(i: int, count: int, seed_base: int = 4000) -> dict:
    """Scene ``i`` of the "mixed" family: seeds 4001..; its target and mount drawn first."""
    rng = np.random.default_rng(seed_base + i)
    target = {"position": [0.0, 0.0], **MIXED_TARGETS[int(rng.integers(len(MIXED_TARGETS)))]}
    if target.get("shape") == "box":
        target["yaw"] = round(float(rng.uniform(-np.pi / 4, np.pi / 4)), 3)
    below = MIXED_BELOW[int(rng.integers(len(MIXED_BELOW)))]
    extra = {"arm": {"base_height": round(AROUND_TABLE["height"] - below, 3)}} if below else None
    return make_around(i, count, target=target, extra=extra, rng=rng)


def main() -> None:
    import yaml

    out = Path(__file__).parent / "scenes"
    out.mkdir(exist_ok=True)
    for i, n in enumerate(COUNTS, start=1):
        scene = make(i, n)
        text = f"# Table 1, scene {i}: {n} obstacles (generated by benchmarks/make_scenes.py)\n" + yaml.safe_dump(scene, sort_keys=False)
        (out / f"scene{i}.yaml").write_text(text)
        print(f"scene{i}.yaml: {n} obstacles")
    val = out / "validation"
    val.mkdir(exist_ok=True)
    for i, n in enumerate(VALIDATION_COUNTS, start=1):
        scene = make(i, n, seed_base=2000)
        text = (f"# validation scene {i}: {n} obstacles (generated by benchmarks/make_scenes.py; not a Table 1 scene)\n"
                + yaml.safe_dump(scene, sort_keys=False))
        (val / f"val{i:02d}.yaml").write_text(text)
        print(f"validation/val{i:02d}.yaml: {n} obstacles")
    around = out / "around"
    around.mkdir(exist_ok=True)
    for i, n in enumerate(AROUND_COUNTS, start=1):
        scene = make_around(i, n)
        text = (f"# 'around' validation scene {i}: {n} obstacles at every bearing, 0.15-1.0 m from the cup "
                f"(generated by benchmarks/make_scenes.py; not a Table 1 scene)\n" + yaml.safe_dump(scene, sort_keys=False))
        (around / f"around{i:02d}.yaml").write_text(text)
        print(f"around/around{i:02d}.yaml: {n} obstacles")
    mixed = out / "mixed"
    mixed.mkdir(exist_ok=True)
    for i, n in enumerate(AROUND_COUNTS, start=1):
        scene = make_mixed(i, n)
        t = scene["target"]
        what = f"a {t['size'][0]:g} x {t['size'][1]:g} x {t['size'][2]:g} m box" if t.get("shape") == "box" else \
            f"a cylinder of radius {t['radius']:g} m, height {t['height']:g} m"
        below = round(AROUND_TABLE["height"] - scene.get("arm", {}).get("base_height", AROUND_TABLE["height"]), 3)
        text = (f"# 'mixed' validation scene {i}: {what}, the arm base {below:g} m below the table top, {n} obstacles "
                f"at every bearing (generated by benchmarks/make_scenes.py; not a Table 1 scene)\n"
                + yaml.safe_dump(scene, sort_keys=False))
        (mixed / f"mixed{i:02d}.yaml").write_text(text)
        print(f"mixed/mixed{i:02d}.yaml: {n} obstacles")


if __name__ == "__main__":
    main()
