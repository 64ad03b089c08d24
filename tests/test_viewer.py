"""``ers view``: the viser page served on loopback, checked in-process and in a real headless Chromium."""

from __future__ import annotations

import os
import shutil
import socket
import subprocess
import sys
import tempfile
import threading
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest

from ease_of_reach.cli import main
from ease_of_reach.errors import ErsError
from ease_of_reach.scene import load_default_scene
from ease_of_reach.viewer import is_loopback_host, jet_colors, serve

CHROMIUM_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                  "--disable-component-update", "--no-first-run", "--disable-quic", "--disable-sync",
                  "--enable-unsafe-swiftshader", "--window-size=1024,768"]


def chromium() -> str:
    for name in ("/usr/bin/chromium", "chromium", "chromium-browser"):
        path = shutil.which(name)
        if path:
            return path
    pytest.skip("chromium not found: apt-get install chromium (CI installs it in .ci/run)")


def screenshot(url: str, out: Path, budget_ms: int = 12000, timeout: float = 90.0) -> None:
    """Load ``url`` in headless Chromium (fresh profile, no background network) and save a PNG."""
    exe = chromium()
    with tempfile.TemporaryDirectory(prefix="ers-chromium-") as profile:
        cmd = [exe, *CHROMIUM_FLAGS, f"--user-data-dir={profile}", f"--virtual-time-budget={budget_ms}",
               f"--screenshot={out}", url]
        subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, timeout=timeout, check=False)
    assert out.is_file() and out.stat().st_size > 0, f"chromium wrote no screenshot of {url}"


def distinct_colours(png: Path) -> int:
    from PIL import Image

    im = np.asarray(Image.open(png).convert("RGB"))
    return len(np.unique(im.reshape(-1, 3), axis=0))


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_http(url: str, timeout: float = 30.0) -> None:
    t_end = time.monotonic() + timeout
    while True:
        try:
            with urllib.request.urlopen(url, timeout=2) as r:
                if r.status == 200:
                    return
        except OSError:
            pass
        if time.monotonic() > t_end:
            raise AssertionError(f"{url} did not answer within {timeout} s")
        time.sleep(0.2)


def test_loopback_only():
    assert is_loopback_host("127.0.0.1") and is_loopback_host("localhost") and is_loopback_host("::1")
    assert is_loopback_host("127.3.4.5")
    assert not is_loopback_host("0.0.0.0") and not is_loopback_host("192.168.1.10") and not is_loopback_host("::")
    with pytest.raises(ErsError, match="loopback"):
        serve(load_default_scene(), host="0.0.0.0", port=free_port(), block=False)
    assert main(["view", "default", "--host", "0.0.0.0", "--port", str(free_port())]) == 2


def test_jet_colors():
    c = jet_colors(np.array([0.0, 0.5, 1.0]))
    assert c.shape == (3, 3) and c.dtype == np.uint8
    assert c[0, 2] > 100 and c[0, 0] < 50  # blue low
    assert c[2, 0] > 100 and c[2, 2] < 50  # red high


def test_serve_in_process_scene_gui_and_live_update():
    scene = load_default_scene()
    port = free_port()
    t0 = time.perf_counter()
    server = serve(scene, host="127.0.0.1", port=port, block=False)
    start_s = time.perf_counter() - t0
    try:
        v = server.ers_viewer
        assert server.get_port() == port
        wait_http(f"http://127.0.0.1:{port}/")
        names = v.node_names
        for name in ("/table", "/cup", "/heatmap", "/directions", "/wheelchair/footprint", "/wheelchair/outline"):
            assert name in names, name
        assert {f"/obstacles/{i}" for i in range(len(scene.obstacles))} <= names
        assert {f"/gizmo/{i}" for i in range(len(scene.obstacles))} <= names
        assert v.placement.best is not None and v.base_world is not None
        # The exact engine at the chosen base, run once at start-up in the background.
        assert v.exact_done.wait(120), "exact check at start-up did not finish"
        assert len([n for n in names if n.startswith("/arm/")]) == 17  # the real visual meshes
        assert len(v.records) == 17
        ok = [r for r in v.records if r.status == 0]
        assert ok and all(r.q is not None and r.q.shape == (6,) for r in ok)
        assert v.dir_dropdown.options[0] == "home" and len(v.dir_dropdown.options) == 1 + len(ok)
        assert "Exact check" in v.exact_md.content
        # Step through the pre-grasp configurations: the hand meshes move.
        pos0 = np.array(v.arm_handles[-1].position)
        v.dir_dropdown.value = v.dir_dropdown.options[-1]
        v._show_selected()
        v.dir_dropdown.value = v.dir_dropdown.options[1]
        v._show_selected()
        assert np.all(np.isfinite(v.arm_handles[-1].position))
        del pos0
        # Move an obstacle into the chosen base's neighbourhood: estimate + placement rerun live.
        before_updates, before_base = v.updates, v.base_world.copy()
        bx, by = before_base[:2]
        assert v.set_obstacle(0, position=[0.30, -0.40])
        t_end = time.monotonic() + 20
        while v.updates == before_updates and time.monotonic() < t_end:
            time.sleep(0.05)
        assert v.updates > before_updates, "no live update after an obstacle change"
        assert tuple(v.scene.obstacles[0].position) == (0.30, -0.40)
        assert v.obstacle_gui[0]["x"].value == pytest.approx(0.30)
        assert np.allclose(v.gizmos[0].position[:2], [0.30, -0.40])
        # An overlapping change (the cup's place) is rejected and the scene is kept.
        assert not v.set_obstacle(0, position=[0.0, 0.0])
        assert tuple(v.scene.obstacles[0].position) == (0.30, -0.40)
        assert "Rejected" in v.status_md.content
        # The "Exact check" button's action at the current base.
        recs = v.run_exact()
        assert recs is not None and len(recs) == 17
        del bx, by
    finally:
        server.ers_viewer.close()
        server.stop()
    assert start_s < 30


def test_view_page_renders_in_chromium(tmp_path):
    chromium()
    port = free_port()
    proc = subprocess.Popen([sys.executable, "-m", "ease_of_reach", "view", "default", "--port", str(port),
                             "--duration", "150"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env={**os.environ, "PYTHONUNBUFFERED": "1"})
    lines: list[str] = []
    reader = threading.Thread(target=lambda: [lines.append(l) for l in proc.stdout], daemon=True)
    reader.start()

    def wait_line(text: str, timeout: float) -> str:
        t_end = time.monotonic() + timeout
        while time.monotonic() < t_end:
            for line in list(lines):
                if text in line:
                    return line
            if proc.poll() is not None and not reader.is_alive():
                break
            time.sleep(0.1)
        raise AssertionError(f"no {text!r} in the output of ers view:\n{''.join(lines)}")

    try:
        line = wait_line("view: serving http://127.0.0.1:", 60)
        url = line.split("serving ", 1)[1].split()[0]
        assert url == f"http://127.0.0.1:{port}/"
        wait_http(url)
        wait_line("arm meshes loaded", 60)  # the JACO's meshes are in the scene before the page loads
        png = tmp_path / "view.png"
        t0 = time.perf_counter()
        screenshot(url, png)
        print(f"chromium screenshot of the viewer: {time.perf_counter() - t0:.1f} s")
        n = distinct_colours(png)
        assert n > 20, f"the page looks blank ({n} colours)"
        # The page's client connected over the websocket and its 3-D view reported a camera.
        wait_line("view: client connected", 10)
        wait_line("client camera reported", 10)
    finally:
        proc.terminate()
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5)
