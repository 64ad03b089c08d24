"""The apartment of docs/SCENES.md ("A room and a start pose"): a 10 x 10 m occupancy map (5 cm cells,
Nav2 format) with walls, a door, a sofa and the default scene's table against a wall, and the time of
``ers place`` in it (the drive search from the start in the bedroom, through the door, to the table).

Usage: ``python benchmarks/room_apartment.py OUT_DIR [--runs N]``: writes OUT_DIR/apartment.pgm,
apartment.yaml and scene.yaml (the default scene with ``room`` and ``wheelchair.start``), then times
``place`` with and without the room (the median of N runs, default 5) and prints the chosen poses.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
from pathlib import Path

import numpy as np

RESOLUTION = 0.05  # m
ORIGIN = (-5.0, -5.0)  # world xy of the map's lower-left corner (m)
SIZE = 10.0  # m
START = (-3.5, -3.5, 1.5707963)  # the wheelchair in the bedroom, facing north (x, y m, yaw rad)

# (x0, x1, y0, y1) world rectangles (m) that are occupied
WALLS = [
    (-5.0, 5.0, -5.0, -4.9), (-5.0, 5.0, 4.9, 5.0), (-5.0, -4.9, -5.0, 5.0), (4.9, 5.0, -5.0, 5.0),  # outer
    (-5.0, 5.0, 0.75, 0.85),  # the living room's north wall: the table stands against it
    (-2.05, -1.95, -5.0, -3.6), (-2.05, -1.95, -2.6, 0.75),  # the bedroom's east wall, a 1 m door at y -3.6..-2.6
]
SOFA = (-1.95, -0.3, -1.85, -1.0)  # a sofa shutting the nook west of the table (a 0.39 m gap at its corner)


def make_map(out: Path) -> Path:
    """Write OUT/apartment.pgm (P5) and OUT/apartment.yaml; return the YAML's path."""
    n = int(round(SIZE / RESOLUTION))
    occ = np.zeros((n, n), dtype=bool)  # row 0 at the bottom (y = ORIGIN[1])
    centres = ORIGIN[0] + (np.arange(n) + 0.5) * RESOLUTION
    X, Y = np.meshgrid(centres, ORIGIN[1] + (np.arange(n) + 0.5) * RESOLUTION)
    for x0, x1, y0, y1 in WALLS + [SOFA]:
        occ |= (X > x0) & (X < x1) & (Y > y0) & (Y < y1)
    img = np.where(occ, 0, 254).astype(np.uint8)[::-1]  # image row 0 is the top
    out.mkdir(parents=True, exist_ok=True)
    (out / "apartment.pgm").write_bytes(b"P5\n# ease_of_reach apartment\n%d %d\n255\n" % (n, n) + img.tobytes())
    (out / "apartment.yaml").write_text(
        "image: apartment.pgm\nmode: trinary\nresolution: %g\norigin: [%g, %g, 0.0]\nnegate: 0\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.25\n" % (RESOLUTION, *ORIGIN))
    return out / "apartment.yaml"


def make_scene(out: Path) -> Path:
    """OUT/scene.yaml: the default scene in the apartment, the wheelchair at START."""
    import yaml

    from ease_of_reach.scene import load_default_scene

    make_map(out)
    d = load_default_scene().to_dict()
    d["room"] = {"map": "apartment.yaml"}
    d["wheelchair"]["start"] = list(START)
    (out / "scene.yaml").write_text(yaml.safe_dump(d, sort_keys=False, default_flow_style=None))
    return out / "scene.yaml"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("out", type=Path)
    ap.add_argument("--runs", type=int, default=5)
    args = ap.parse_args()
    from ease_of_reach.placement import place
    from ease_of_reach.scene import load_scene

    path = make_scene(args.out)
    scene = load_scene(path)
    bare = scene.model_copy(update={"room": None, "wheelchair": scene.wheelchair.model_copy(update={"start": None})})
    out = {}
    for name, sc in (("without room", bare), ("with room", scene)):
        times, cpu = [], []
        place(sc)  # the estimate's model and the map read once, outside the timing
        for _ in range(args.runs):
            t0, c0 = time.perf_counter(), time.process_time()
            res = place(sc)
            times.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - c0)
        b = res.best
        out[name] = {"median_s": round(statistics.median(times), 4), "min_s": round(min(times), 4),
                     "cpu_median_s": round(statistics.median(cpu), 4),
                     "best": None if b is None else [round(b.x, 3), round(b.y, 3), round(b.yaw, 3), round(b.ers, 3)],
                     "path_length": getattr(res, "path_length", None),
                     "drive_s": None if getattr(res, "drive", None) is None else res.drive.seconds}
        print(name, json.dumps(out[name]))
    print("load average:", " ".join(f"{v:.2f}" for v in os.getloadavg()))


if __name__ == "__main__":
    main()
