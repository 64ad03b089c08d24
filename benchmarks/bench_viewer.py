"""Benchmark of the viewer's live update: an obstacle moved -> new heat map and placement drawn.

    .venv/bin/python benchmarks/bench_viewer.py [--moves N] [--scene default]

Serves the scene headless on a free loopback port (no browser: the time is the viewer's own work,
estimate + placement + the scene's handles updated), waits for the first drawing, then moves the
first obstacle N times (1 cm steps, each position new) and times each move until the page shows it
(``Viewer.wait_idle``).
Prints the median and the minimum, with the machine and the date.
"""

from __future__ import annotations

import argparse
import os
import platform
import socket
import statistics
import time
from datetime import date


def main() -> int:
    from ease_of_reach.cli import _load_scene_arg
    from ease_of_reach.viewer import serve

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--moves", type=int, default=20)
    ap.add_argument("--scene", default="default")
    args = ap.parse_args()
    scene = _load_scene_arg(args.scene, None, None)
    if not scene.obstacles:
        raise SystemExit("the scene needs an obstacle to move")
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    server = serve(scene, "127.0.0.1", port, block=False, exact_at_start=False)
    v = server.ers_viewer
    try:
        assert v.wait_idle(60)
        v.arm_ready.wait(60)  # the arm's meshes load in their own thread: let them finish first
        x, y = scene.obstacles[0].position
        times = []
        for i in range(args.moves):
            t = time.perf_counter()
            # a new position every move (1 cm steps, then 1 mm off the earlier ones): none of them known
            # to the estimate's per-obstacle caches, so each move pays the obstacle's own terms
            if not v.set_obstacle(0, position=[x, y + 0.01 * ((i % 5) + 1) + 0.001 * (i // 5 + 1)]):
                raise SystemExit(f"move {i} was rejected")
            assert v.wait_idle(60)
            times.append(time.perf_counter() - t)
    finally:
        v.close()
        server.stop()
    machine = f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}"
    print(f"viewer live update, scene {args.scene}, {args.moves} moves; {machine}; {date.today()}; "
          f"load average {os.getloadavg()[0]:.2f}")
    print(f"| obstacle moved -> heat map and placement drawn | median {statistics.median(times) * 1e3:.0f} ms "
          f"| min {min(times) * 1e3:.0f} ms |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
