"""What the body check's compiled pass costs in Python around it: the calls of ``--scenes`` new scenes recorded,
then replayed, the wrapper's time (``arm.kernels.body_codes``) apart from the compiled call's.

    nice -n 5 .venv/bin/python benchmarks/body_pass_python.py [SCENE] [--scenes 20] [--replays 3]

Estimates SCENE (default: Table 1's scene 7) and three new scenes (warm-up), records every ``body_codes``
call of ``--scenes`` new scenes (every obstacle moved by a distance no call used, ``evaluate.shifted``), and
replays them ``--replays`` times, timing each whole call and the compiled ``ers_body_codes`` inside it
(wall time: the replayed calls run one after another in this process). Prints the calls a scene and, per
replay, the time a scene of the calls, of the compiled pass and of the Python around it (ms), and the
Python's time a call (µs). The replayed data is warmer in the caches than a scene's first pass: the compiled
share is a lower bound of a new scene's.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

DEFAULT_SCENE = Path(__file__).resolve().parent / "scenes" / "scene7.yaml"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scene", nargs="?", default=str(DEFAULT_SCENE))
    ap.add_argument("--scenes", type=int, default=20)
    ap.add_argument("--replays", type=int, default=3)
    args = ap.parse_args()
    from ease_of_reach.arm import kernels
    from ease_of_reach.estimate import estimate
    from ease_of_reach.evaluate import shifted
    from ease_of_reach.scene import load_scene

    if kernels._LIB is None:
        raise SystemExit("the compiled kernels are not built")
    body_codes = kernels.body_codes
    calls: list = []

    def recording(*a, **k):
        calls.append((a, k))
        return body_codes(*a, **k)

    scene = load_scene(args.scene)
    estimate(scene, None)
    for _ in range(3):
        estimate(shifted(scene), None)
    kernels.body_codes = recording
    try:
        for _ in range(args.scenes):
            estimate(shifted(scene), None)
    finally:
        kernels.body_codes = body_codes

    lib = kernels._LIB
    compiled = lib.ers_body_codes
    inside = [0.0]

    class Timed:  # the library with its body pass timed
        def __getattr__(self, name):
            return getattr(lib, name)

        @staticmethod
        def ers_body_codes(*a):
            t = time.perf_counter()
            compiled(*a)
            inside[0] += time.perf_counter() - t

    kernels._LIB = Timed()
    try:
        print(f"{len(calls) / args.scenes:.0f} calls a scene ({args.scenes} new scenes of {Path(args.scene).name})")
        for _ in range(args.replays):
            inside[0] = 0.0
            t = time.perf_counter()
            for a, k in calls:
                body_codes(*a, **k)
            total = time.perf_counter() - t
            py = total - inside[0]
            print(f"a scene: {total / args.scenes * 1e3:.2f} ms, the compiled pass {inside[0] / args.scenes * 1e3:.2f} ms, "
                  f"Python {py / args.scenes * 1e3:.2f} ms ({py / len(calls) * 1e6:.0f} µs a call)")
    finally:
        kernels._LIB = lib


if __name__ == "__main__":
    main()
