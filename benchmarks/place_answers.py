"""The placements of some scenes (``place.json`` without its timings), to compare two versions of the code.

    .venv/bin/python benchmarks/place_answers.py OUT.json SCENE... [--arm NAME|FILE] [--verify]
    .venv/bin/python benchmarks/place_answers.py --compare A.json B.json

The first form runs :func:`ease_of_reach.placement.place_report` on each scene in one process (the
cache ``$ERS_CACHE_DIR``; run each version from an empty one) and writes each report's ``to_dict()``
with its ``seconds`` fields dropped, and the placement's CPU seconds beside it (this process and its
workers, ``RUSAGE_CHILDREN``, the workers stopped after each scene). The second prints the scenes whose
placements differ (exit code 1 if any does). A speed-only change of the placement or the estimate
must leave every placement the same (docs/BENCHMARKS.md).
"""

from __future__ import annotations

import argparse
import json
import resource
import sys
import time
from pathlib import Path


def _cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return time.process_time() + r.ru_utime + r.ru_stime


def _untimed(d):
    if isinstance(d, dict):
        return {k: _untimed(v) for k, v in d.items() if not k.endswith("seconds")}
    if isinstance(d, list):
        return [_untimed(v) for v in d]
    return d


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("paths", nargs="+", type=Path)
    ap.add_argument("--arm", default=None)
    ap.add_argument("--verify", action="store_true")
    ap.add_argument("--compare", action="store_true")
    args = ap.parse_args()
    if args.compare:
        a, b = (json.loads(p.read_text()) for p in args.paths[:2])
        differ = [k for k in sorted(set(a) | set(b)) if a.get(k, {}).get("report") != b.get(k, {}).get("report")]
        for k in differ:
            print(f"differs: {k}")
        print(f"{len(differ)} of {len(set(a) | set(b))} placements differ")
        return 1 if differ else 0
    from ease_of_reach.exact.executor import shutdown_workers
    from ease_of_reach.placement import place_report
    from ease_of_reach.scene import load_default_scene, load_scene

    out = {}
    for path in args.paths[1:]:
        scene = load_default_scene() if str(path) == "default" else load_scene(path)
        scene = scene.with_arm(args.arm)
        c0, t0 = _cpu(), time.perf_counter()
        report = place_report(scene, verify=args.verify)
        shutdown_workers()
        out[str(path)] = {"report": _untimed(json.loads(json.dumps(report.to_dict(), default=float))),
                          "cpu_s": _cpu() - c0, "wall_s": time.perf_counter() - t0}
        print(f"{path}: {out[str(path)]['cpu_s']:.1f} CPU s, {out[str(path)]['wall_s']:.1f} s", file=sys.stderr)
    args.paths[0].write_text(json.dumps(out, indent=1, sort_keys=True))
    return 0


if __name__ == "__main__":
    sys.exit(main())
