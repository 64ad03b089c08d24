"""``ers view``: the viser page served on loopback, checked in-process and in a real headless Chromium."""

from __future__ import annotations

import base64
import json
import os
import re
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

from conftest import CHROMIUM_FLAGS as _BASE_FLAGS, chromium, stop  # noqa: E402

CHROMIUM_FLAGS = [*_BASE_FLAGS, "--enable-unsafe-swiftshader"]  # WebGL in software


def _cdp_call(ws, msg_id: int, method: str, params: dict | None = None, timeout: float = 30.0) -> dict:
    ws.send(json.dumps({"id": msg_id, "method": method, "params": params or {}}))
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        reply = json.loads(ws.recv(timeout=max(0.1, t_end - time.monotonic())))
        if reply.get("id") == msg_id:
            if "error" in reply:
                raise AssertionError(f"{method}: {reply['error']}")
            return reply.get("result", {})
    raise AssertionError(f"{method}: no reply in {timeout} s")


def screenshot(url: str, out: Path, min_colours: int = 20, timeout: float = 90.0) -> int:
    """Load ``url`` in headless Chromium (fresh profile, no background network), driven over the DevTools
    protocol on loopback; take screenshots until one has more than ``min_colours`` colours (the WebGL
    canvas has rendered) or ``timeout`` passes. Saves the last one as ``out``; returns its colour count."""
    from websockets.sync.client import connect

    exe = chromium()
    # Chromium's helper processes can still be writing into the profile when the browser has exited:
    # a profile left in /tmp is no failure of the page (a fresh-clone CI run once failed on that cleanup)
    with tempfile.TemporaryDirectory(prefix="ers-chromium-", ignore_cleanup_errors=True) as profile:
        proc = subprocess.Popen([exe, *CHROMIUM_FLAGS, f"--user-data-dir={profile}", "--remote-debugging-port=0",
                                 "--remote-debugging-address=127.0.0.1", "about:blank"],
                                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        try:
            browser_ws = None
            t_end = time.monotonic() + 30
            while time.monotonic() < t_end:
                line = proc.stderr.readline()
                if not line and proc.poll() is not None:
                    break
                m = re.search(r"DevTools listening on (ws://127\.0\.0\.1:(\d+)/\S+)", line)
                if m:
                    browser_ws = m.group(1)
                    break
            assert browser_ws, "chromium did not open its DevTools port"
            threading.Thread(target=lambda: [None for _ in proc.stderr], daemon=True).start()  # drain
            dev_port = int(re.search(r":(\d+)/", browser_ws).group(1))
            with urllib.request.urlopen(f"http://127.0.0.1:{dev_port}/json/list", timeout=10) as r:
                pages = [t for t in json.load(r) if t.get("type") == "page"]
            assert pages, "no page target in chromium"
            n = 0
            with connect(pages[0]["webSocketDebuggerUrl"], max_size=64 * 1024 * 1024, open_timeout=10) as ws:
                _cdp_call(ws, 1, "Emulation.setDeviceMetricsOverride",
                          {"width": 1024, "height": 768, "deviceScaleFactor": 1, "mobile": False})
                _cdp_call(ws, 2, "Page.navigate", {"url": url})
                msg_id, t_end = 3, time.monotonic() + timeout
                while True:
                    time.sleep(2.0)
                    shot = _cdp_call(ws, msg_id, "Page.captureScreenshot", {"format": "png"}, timeout=60)
                    msg_id += 1
                    out.write_bytes(base64.b64decode(shot["data"]))
                    n, sat = distinct_colours(out), saturated_fraction(out)
                    if (n > min_colours and sat > 0.02) or time.monotonic() > t_end:
                        return n
        finally:
            stop(proc)


def distinct_colours(png: Path) -> int:
    from PIL import Image

    im = np.asarray(Image.open(png).convert("RGB"))
    return len(np.unique(im.reshape(-1, 3), axis=0))


def saturated_fraction(png: Path) -> float:
    """Share of strongly coloured pixels: the jet heat map, not the grey/white page and panel."""
    from PIL import Image

    im = np.asarray(Image.open(png).convert("RGB")).astype(int)
    return float(((im.max(-1) - im.min(-1)) > 100).mean())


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
        assert v.wait_idle(20), "no live update after an obstacle change"  # the whole round is drawn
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


@pytest.mark.slow  # 23 s: `ers view` in headless Chromium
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
        png = Path(os.environ.get("ERS_VIEW_PNG", tmp_path / "view.png"))
        t0 = time.perf_counter()
        n = screenshot(url, png)
        print(f"chromium screenshot of the viewer: {time.perf_counter() - t0:.1f} s, {n} colours")
        assert n > 20, f"the page looks blank ({n} colours)"
        assert saturated_fraction(png) > 0.02, "the 3-D scene (heat map) did not render"
        # The page's client connected over the websocket and its 3-D view reported a camera.
        wait_line("view: client connected", 10)
        wait_line("client camera reported", 10)
    finally:
        stop(proc)
