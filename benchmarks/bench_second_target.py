"""What a scene of two targets costs its first user: ``ers estimate`` and ``ers place --verify``, wall s.

    nice -n 10 .venv/bin/python benchmarks/bench_second_target.py [SCENE ...] [--repeat 2]

For each scene (default: docs/SCENES.md's cup and bottle, the bottle 0.30 m and 0.45 m from the cup,
so off the cells of a grid centred on it; and the same with a second cup, the trained one, in the
bottle's place), in a fresh process each time:

* ``ers estimate SCENE``, the empty-map cache empty (a new temporary ``ERS_CACHE_DIR``);
* the same again, the cache warm (what every later estimate of those targets pays);
* ``ers place SCENE --verify``, the cache empty.

Wall seconds of the whole command (Python's start, imports, the maps written) and the CPU seconds of
every process (``resource.RUSAGE_CHILDREN``). Run it under two codes (``PYTHONPATH=OTHER/src``) to
compare them; the figures go to docs/BENCHMARKS.md with the machine, the date and the load.
"""

from __future__ import annotations

import argparse
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
from datetime import date
from pathlib import Path

CUP_AND_BOTTLE = """\
table:
  height: 0.75
  footprint: {center: [0.4, 0.0], size: [0.9, 1.4], yaw: 0.0}
target:
  - {position: [0.0, 0.0], weight: 1.0}
  - {position: [0.30, -0.45], radius: 0.03, height: 0.18, weight: 0.5}
obstacles:
  - {shape: box, position: [0.30, 0.12], size: [0.21, 0.21, 0.21], yaw: 0.0}
  - {shape: cylinder, position: [0.12, -0.22], radius: 0.05, height: 0.20}
  - {shape: box, position: [0.10, 0.32], size: [0.12, 0.12, 0.30], yaw: 0.4}
grid: {cells: 20, spacing: 0.1}
"""

#: The same scene with the trained cup in the bottle's place: a second target whose map the model file
#: holds, centred on it (off the scene's cells).
TWO_CUPS = CUP_AND_BOTTLE.replace("{position: [0.30, -0.45], radius: 0.03, height: 0.18, weight: 0.5}",
                                  "{position: [0.30, -0.45], weight: 0.5}")


def _run(args: list[str], cache: Path, out: Path) -> tuple[float, float]:
    """(wall s, CPU s of the command's processes) of ``ers ARGS --out OUT`` with ``ERS_CACHE_DIR`` = cache."""
    env = {**os.environ, "ERS_CACHE_DIR": str(cache)}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-m", "ease_of_reach", *args, "--out", str(out)], env=env,
                       capture_output=True, text=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if r.returncode != 0:
        raise SystemExit(f"ers {' '.join(args)} failed ({r.returncode}): {r.stderr.strip()[-400:]}")
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenes", nargs="*", type=Path)
    ap.add_argument("--repeat", type=int, default=2)
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="ers-second-target-") as tmp:
        tmp = Path(tmp)
        scenes = list(args.scenes)
        if not scenes:
            scenes = [tmp / "cup-and-bottle.yaml", tmp / "two-cups.yaml"]
            scenes[0].write_text(CUP_AND_BOTTLE)
            scenes[1].write_text(TWO_CUPS)
        print(f"two targets; {platform.platform()}, {os.cpu_count()} cores; {date.today()}; "
              f"load average {os.getloadavg()[0]:.2f}; the code of {__import__('ease_of_reach').__file__}")
        print("\n| scene | run | `ers estimate`, cache empty | the same, cache warm | `ers place --verify`, cache empty |")
        print("|---|---|---|---|---|")
        for scene in scenes:
            for k in range(args.repeat):
                cells = []
                cache = tmp / f"cache-{scene.stem}-{k}"
                cells.append(_run(["estimate", str(scene)], cache, tmp / f"est-{k}"))
                cells.append(_run(["estimate", str(scene)], cache, tmp / f"est-warm-{k}"))
                cells.append(_run(["place", str(scene), "--verify"], tmp / f"cache-place-{scene.stem}-{k}",
                                  tmp / f"place-{k}"))
                row = " | ".join(f"{w:.2f} ({c:.1f})" for w, c in cells)
                print(f"| {scene.name} | {k + 1} | {row} |", flush=True)
        print("\nwall s (CPU s of every process)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
