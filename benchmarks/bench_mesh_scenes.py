"""CPU time of a new scene's estimate, and of one mesh moved, on every scene of a family (meshes among the
obstacles), to compare two versions of the body check's reading of a mesh.

    nice -n 10 .venv/bin/python benchmarks/bench_mesh_scenes.py --family benchmarks/scenes/heldout_ur5c [--repeat 7] [--json F]
    PYTHONPATH=/path/to/other/checkout/src .venv/bin/python benchmarks/bench_mesh_scenes.py ...   # the other code

One process; per scene: its estimate once (the targets' empty maps from the cache, the model loaded),
two new scenes (warm-up), then ``--repeat`` times a new scene (every obstacle moved by a distance no
call used, ``evaluate.shifted``: no memo knows it) and that scene with its first mesh moved (the
others memoised: a viewer's drag of the mesh), each ``estimate_targets`` (every target's map), timed
in CPU time with the engine's workers (``cpu_time.cpu_with_workers``). Prints each scene's medians in
milliseconds and the family's median and largest. Run two versions alternately to compare them.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from cpu_time import cpu_with_workers


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--family", type=Path, required=True)
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()
    from ease_of_reach.estimate import estimate_targets, load_model
    from ease_of_reach.evaluate import shifted
    from ease_of_reach.scene import MeshObstacle, load_scene

    rows = []
    for path in sorted(args.family.glob("heldout*.yaml")):
        scene = load_scene(path)
        meshes = [i for i, o in enumerate(scene.obstacles) if isinstance(o, MeshObstacle)]
        model = load_model(arm=scene.arm.name)
        estimate_targets(scene, model)
        for _ in range(2):
            estimate_targets(shifted(scene), model)
        new, moved = [], []
        for _ in range(args.repeat):
            s = shifted(scene)
            t = cpu_with_workers()
            estimate_targets(s, model)
            new.append(cpu_with_workers() - t)
            if meshes:
                m = shifted(s, which={meshes[0]})
                t = cpu_with_workers()
                estimate_targets(m, model)
                moved.append(cpu_with_workers() - t)
        row = {"scene": path.stem, "meshes": len(meshes), "new_scene_ms": round(1e3 * float(np.median(new)), 2),
               "mesh_moved_ms": round(1e3 * float(np.median(moved)), 2) if moved else None}
        rows.append(row)
        print(f"{path.stem}: {len(meshes)} mesh(es), a new scene {row['new_scene_ms']:.1f} ms, "
              f"its first mesh moved {row['mesh_moved_ms'] if moved else '-'} ms (CPU, medians of {args.repeat})",
              flush=True)
    new = [r["new_scene_ms"] for r in rows]
    print(f"family: a new scene median {np.median(new):.1f} ms, largest {max(new):.1f} ms", flush=True)
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
