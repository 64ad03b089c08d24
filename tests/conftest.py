"""Shared fixtures: small scenes and the exact maps computed once per session (never in ~/.cache)."""

from __future__ import annotations

import pytest

from ease_of_reach.exact import ExactOptions, compute_exact
from ease_of_reach.scene import load_default_scene, scene_from_dict

#: Exact-engine settings for the tests: one planning attempt per direction. The RRT budget stays at
#: its default (1 s): successful queries here take up to ~0.3 s, and a budget that is hit only under
#: CPU contention (2 workers on 2 cores) makes the map depend on machine load.
FAST = ExactOptions(planning_time=1.0, max_plan_attempts=1)
SEED = 7
#: Base positions on the cup (always in collision) and 0.3 / 0.42 m from it. A grid with cells
#: 0.14 m from the cup is several times slower (long or failing RRT queries there).
SMALL_GRID = {"cells": 3, "spacing": 0.3}
#: Three obstacles on the table between the cup and the base cells (m).
SMALL_OBSTACLES = [
    {"shape": "box", "position": [0.17, 0.08], "size": [0.1, 0.1, 0.2], "yaw": 0.3},
    {"shape": "cylinder", "position": [-0.06, -0.18], "radius": 0.04, "height": 0.25},
    {"shape": "box", "position": [-0.15, 0.12], "size": [0.08, 0.1, 0.12], "yaw": 0.0},
]


def make_scene(obstacles=(), grid=None):
    """The default table and cup with the given obstacles on the given grid."""
    d = load_default_scene().to_dict()
    d["obstacles"] = list(obstacles)
    d["grid"] = dict(grid or SMALL_GRID)
    return scene_from_dict(d)


@pytest.fixture(scope="session")
def cache_root(tmp_path_factory):
    """The empty-map cache shared by the session's small maps."""
    return tmp_path_factory.mktemp("ers_cache")


@pytest.fixture(scope="session")
def small_empty_scene():
    return make_scene()


@pytest.fixture(scope="session")
def small_empty(small_empty_scene, cache_root):
    """The small empty map, computed from scratch (workers=1) into ``cache_root``."""
    return compute_exact(small_empty_scene, FAST, seed=SEED, workers=1, progress=False, cache_dir=cache_root)


@pytest.fixture(scope="session")
def small_obstacle_scene():
    return make_scene(SMALL_OBSTACLES)


@pytest.fixture(scope="session")
def small_obstacle(small_obstacle_scene, small_empty, cache_root):
    """The small scene with obstacles (workers=1), its empty reference from the session cache."""
    return compute_exact(small_obstacle_scene, FAST, seed=SEED, workers=1, progress=False, cache_dir=cache_root)


# -- headless Chromium, for the browser tests (test_viewer.py, test_report.py) ---------------------------
CHROMIUM_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                  "--disable-component-update", "--no-first-run", "--disable-quic", "--disable-sync",
                  "--window-size=1024,768"]


def chromium() -> str:
    """Path of Debian's chromium, or skip the test saying how to get it."""
    import shutil

    import pytest

    for name in ("/usr/bin/chromium", "chromium", "chromium-browser"):
        path = shutil.which(name)
        if path:
            return path
    pytest.skip("chromium not found: apt-get install chromium (CI installs it in .ci/run)")


def stop(proc, wait: float = 10.0) -> None:
    """Terminate a subprocess, killing it if it does not exit within ``wait`` s."""
    import subprocess

    proc.terminate()
    try:
        proc.wait(wait)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait(5)


@pytest.fixture(scope="session", autouse=True)
def _session_cache_dir(tmp_path_factory):
    """Every empty map a test computes (e.g. an estimate's own empty map for another target) goes to
    a session folder, never to ~/.cache."""
    import os

    old = os.environ.get("ERS_CACHE_DIR")
    os.environ["ERS_CACHE_DIR"] = str(tmp_path_factory.mktemp("ers_user_cache"))
    yield
    if old is None:
        os.environ.pop("ERS_CACHE_DIR", None)
    else:
        os.environ["ERS_CACHE_DIR"] = old
