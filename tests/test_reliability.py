"""Faults a user meets: damaged or unwritable caches, extreme numbers, interruptions, the viewer's
handshake, hostile files (issue 30; docs/RELIABILITY.md lists them and what each gets)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ease_of_reach.errors import ErsError
from ease_of_reach.exact.records import OK, UNREACHABLE, GraspRecord

ROOT = Path(__file__).resolve().parents[1]


def _ers(*args, env=None, cwd=None, timeout=300):
    """``ers ARGS`` in a fresh interpreter: (exit code, stdout, stderr)."""
    e = {**os.environ, "PYTHONPATH": str(ROOT / "src"), **(env or {})}
    p = subprocess.run([sys.executable, "-m", "ease_of_reach", *args], capture_output=True, text=True,
                       env=e, cwd=cwd, timeout=timeout)
    return p.returncode, p.stdout, p.stderr


def _garble(path: Path, n: int = 300) -> None:
    """Overwrite ``n`` bytes in the middle of ``path`` with others."""
    data = bytearray(path.read_bytes())
    mid = max(0, len(data) // 2 - n // 2)
    for i in range(mid, min(len(data), mid + n)):
        data[i] ^= 0x5A
    path.write_bytes(bytes(data))


def _retamper(path: Path, field: str, change) -> None:
    """Rewrite a cache ``.npz`` with ``field`` changed and every other member (its checksum too) kept:
    a valid archive whose content no longer matches its checksum."""
    with np.load(path, allow_pickle=False) as z:
        arrays = {k: np.array(z[k]) for k in z.files}
    arrays[field] = change(arrays[field])
    np.savez(path, **arrays)


def _toy_records(n: int = 2, dof: int = 6) -> dict:
    rng = np.random.default_rng(0)
    out = {}
    for iy in range(n):
        for ix in range(n):
            rows = []
            for k in range(17):
                if (ix + iy + k) % 3 == 0:
                    rows.append(GraspRecord(ix, iy, k, OK, rng.normal(size=dof), rng.normal(size=(4, dof)),
                                            rng.normal(size=(2, dof)), rng.normal(size=dof)))
                else:
                    rows.append(GraspRecord(ix, iy, k, UNREACHABLE))
            out[(ix, iy)] = rows
    return out


# 1. every cache file carries a checksum of its content, checked on read ---------------------------

@pytest.mark.parametrize("damage", ["garble", "retamper"])
def test_a_damaged_empty_map_is_a_miss_with_a_warning(tmp_path, capsys, damage):
    """An empty map garbled on disk, or rewritten with other statuses (a valid archive), is never
    read as a map: None (computed again) and one line of warning naming the file."""
    from ease_of_reach.exact.cache import load_empty, save_empty

    path = tmp_path / "empty-k.npz"
    recs = _toy_records()
    assert save_empty(path, 2, recs, "k", 6)
    back = load_empty(path, 2, "k")
    assert [r.status for r in back[(1, 0)]] == [r.status for r in recs[(1, 0)]]
    capsys.readouterr()
    if damage == "garble":
        _garble(path, 200)
    else:
        _retamper(path, "status", lambda s: np.full_like(s, OK))
    assert load_empty(path, 2, "k") is None
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(path) in err[0] and "damaged cache file" in err[0] and "rebuilding" in err[0]


def test_an_empty_map_with_offsets_outside_its_arrays_is_a_miss(tmp_path):
    """Checksum aside, a file whose path slices leave its arrays is not read (the arrays must fit)."""
    from ease_of_reach.exact.cache import load_empty, save_empty
    from ease_of_reach.fileio import CHECKSUM_FIELD, array_digest

    path = tmp_path / "empty-k.npz"
    save_empty(path, 2, _toy_records(), "k", 6)
    with np.load(path) as z:
        arrays = {k: np.array(z[k]) for k in z.files}
    arrays["index"][..., 1] += 1000
    arrays[CHECKSUM_FIELD] = np.array(array_digest(arrays))
    np.savez(path, **arrays)
    assert load_empty(path, 2, "k") is None


@pytest.mark.parametrize("kind", ["rolls", "branches", "homes"])
def test_a_damaged_grasp_file_is_computed_again(tmp_path, monkeypatch, capsys, kind):
    """The rolls / branches / homes files of the body check: a tampered or garbled one is a miss."""
    from ease_of_reach.blocking import body

    monkeypatch.setenv("ERS_CACHE_DIR", str(tmp_path))
    field, width = {"rolls": ("cell", 2), "branches": ("pair", 3), "homes": ("home", 2)}[kind]
    name = getattr(body, f"{kind}_file_name")("k")
    rows = [((0, 1, 2)[:width], np.ones((2, 6))), ((1, 0, 0)[:width], np.zeros((1, 6)))]
    body._write_grasps(name, "k", field, rows, 6)
    assert body._read_grasps(name, "k", field) is not None
    _retamper(tmp_path / name, "q", lambda q: q + 1.0)
    capsys.readouterr()
    assert body._read_grasps(name, "k", field) is None
    assert "damaged cache file" in capsys.readouterr().err
    body._write_grasps(name, "k", field, rows, 6)
    _garble(tmp_path / name, 40)
    assert body._read_grasps(name, "k", field) is None


def test_a_damaged_hull_cache_is_rebuilt_never_loaded(tmp_path, monkeypatch, capsys):
    """300 bytes garbled in the middle of ``hulls/*.bin`` (which gave wrong maps or a segfault): the
    bytes never reach ``loadFromBinary``; the arm is built from its meshes again, the same geometry."""
    from ease_of_reach.arm import hullcache
    from ease_of_reach.arm.model import Arm, get_arm

    monkeypatch.setenv("ERS_CACHE_DIR", str(tmp_path))
    arm = get_arm()
    fresh = Arm(arm.spec, arm.source).load()
    key = hullcache.arm_key(arm)
    (bin_path,) = (tmp_path / "hulls").glob("*.bin")
    assert hullcache.load(key) is not None
    _garble(bin_path)
    capsys.readouterr()
    assert hullcache.load(key) is None
    err = capsys.readouterr().err
    assert str(bin_path) in err and "damaged cache file" in err
    again = Arm(arm.spec, arm.source).load()  # rebuilt and written again
    assert hullcache.load(key) is not None
    for a, b in zip(fresh.collision_model.geometryObjects, again.collision_model.geometryObjects):
        if hasattr(a.geometry, "points"):
            assert np.array_equal(np.asarray(a.geometry.points()), np.asarray(b.geometry.points()))
    meta = bin_path.with_suffix(".json")
    doc = json.loads(meta.read_text())
    doc["names"] = doc["names"][::-1]
    meta.write_text(json.dumps(doc))  # a sidecar edited by hand: its checksum fails
    capsys.readouterr()
    assert hullcache.load(key) is None and "damaged cache file" in capsys.readouterr().err


def test_damaged_hull_bounds_are_built_again(tmp_path, monkeypatch, capsys):
    """``hulls/bounds-*.npz`` (offsets the C kernel trusts): a tampered file is built again."""
    from ease_of_reach.arm.model import load_arm
    from ease_of_reach.arm.spheres import HullBounds

    from ease_of_reach.arm import spheres

    monkeypatch.setenv("ERS_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(spheres, "packaged_bounds_dir", lambda: tmp_path / "none shipped")
    arm = load_arm()
    built = HullBounds.for_arm(arm)
    (path,) = (tmp_path / "hulls").glob("bounds-*.npz")
    _retamper(path, "vertices", lambda v: v * 2.0)
    capsys.readouterr()
    again = HullBounds.for_arm(arm)
    assert "damaged cache file" in capsys.readouterr().err
    assert np.array_equal(again.vertices, built.vertices)


def test_a_damaged_mesh_decomposition_is_decomposed_again(tmp_path, monkeypatch, capsys):
    """``mesh-*.npz`` (CoACD's pieces of a mesh): a tampered one is not read; the mesh is decomposed
    again, into the same pieces."""
    pytest.importorskip("coacd")
    import trimesh

    from ease_of_reach import shapes

    monkeypatch.setenv("ERS_CACHE_DIR", str(tmp_path / "cache"))
    xy = np.array([[-0.15, -0.15], [0.15, -0.15], [0.15, -0.07], [-0.07, -0.07], [-0.07, 0.15], [-0.15, 0.15]])
    V = np.vstack([np.column_stack([xy, np.zeros(6)]), np.column_stack([xy, np.full(6, 0.15)])])
    cap = [(0, 1, 2), (0, 2, 3), (0, 3, 5), (3, 4, 5)]
    F = [tuple(reversed(t)) for t in cap] + [tuple(i + 6 for i in t) for t in cap]
    F += [f for i in range(6) for f in ((i, (i + 1) % 6, (i + 1) % 6 + 6), (i, (i + 1) % 6 + 6, i + 6))]
    trimesh.Trimesh(V, F, process=True).export(tmp_path / "L.stl")
    first = shapes.mesh_pieces(tmp_path / "L.stl", collision="decomposed")
    (path,) = (tmp_path / "cache").glob("mesh-*.npz")
    _retamper(path, "vertices", lambda v: v * 3.0)
    shapes._decomposed.cache_clear()
    capsys.readouterr()
    again = shapes.mesh_pieces(tmp_path / "L.stl", collision="decomposed")
    assert "damaged cache file" in capsys.readouterr().err
    assert len(again) == len(first) and all(np.allclose(a, b) for a, b in zip(first, again))


def test_any_checked_npz_detects_any_changed_byte(tmp_path, capsys):
    """The generic reader (also the meshes' decompositions, ``mesh-*.npz``): every byte changed in a
    stored array is caught, a missing file is a silent miss."""
    from ease_of_reach.fileio import load_checked_npz, save_checked_npz

    path = tmp_path / "mesh-k.npz"
    assert load_checked_npz(path) is None and capsys.readouterr().err == ""
    save_checked_npz(path, False, vertices=np.arange(30.0).reshape(10, 3), counts=np.array([4, 6]))
    got = load_checked_npz(path)
    assert set(got) == {"vertices", "counts"}
    whole = path.read_bytes()
    start = whole.index(np.arange(30.0).tobytes()[:8])
    for off in (start, start + 100, start + 239):
        bad = bytearray(whole)
        bad[off] ^= 1
        path.write_bytes(bytes(bad))
        assert load_checked_npz(path) is None
    assert "damaged cache file" in capsys.readouterr().err


# 2. an unwritable cache never loses finished work ------------------------------------------------

@pytest.mark.parametrize("how", ["cache-dir-is-a-file", "env-under-a-file"])
def test_an_unwritable_cache_still_writes_the_map(tmp_path, how):
    """``--cache-dir`` naming a file, or ``$ERS_CACHE_DIR`` below one (as a read-only folder: root
    writes those): the map is written to --out, one line says the cache was not, exit 0."""
    blocker = tmp_path / "afile"
    blocker.write_text("x")
    args = ["exact", "default", "--cells", "2", "--spacing", "0.3", "--workers", "1", "--no-progress",
            "--out", str(tmp_path / "out")]
    if how == "cache-dir-is-a-file":
        rc, out, err = _ers(*args, "--cache-dir", str(blocker))
    else:
        rc, out, err = _ers(*args, env={"ERS_CACHE_DIR": str(blocker / "cache")})
    assert rc == 0, err
    assert "Traceback" not in err
    assert len(json.loads((tmp_path / "out" / "map.json").read_text())["x"]) == 2
    warnings = [line for line in err.splitlines() if "cannot write the cache" in line]
    assert len(warnings) == 1 and "not a folder" in warnings[0]


# 3. bounds on every physical quantity ------------------------------------------------------------

def _default_dict():
    from ease_of_reach.scene import load_default_scene

    return load_default_scene().to_dict()


def _set(d, path, value):
    keys = path.split(".")
    for k in keys[:-1]:
        d = d[int(k)] if isinstance(d, list) else d.setdefault(k, {})
    d[keys[-1]] = value


@pytest.mark.parametrize("path, value, field, words", [
    ("table.height", 1e30, "table.height", "at most 3 m"),
    ("table.thickness", 5.0, "table.thickness", "at most 1 m"),
    ("grid.spacing", 1e-9, "grid.spacing", "at least 0.001 m"),
    ("grid.spacing", 50.0, "grid.spacing", "at most 2 m"),
    ("grid.center", [1e30, 0.0], "grid.center[0]", "within +-100 m"),
    ("target.position", [0.0, -1e30], "target.position[1]", "within +-100 m"),
    ("target.radius", 1e30, "target.radius", "at most 1 m"),
    ("arm.base_height", 1e30, "arm.base_height", "at most 3 m"),
    ("wheelchair.arm_offset", [0.2, 1e9], "wheelchair.arm_offset[1]", "within +-5 m"),
    ("obstacles.0.position", [1e30, 0.0], "obstacles[0].position[0]", "within +-100 m"),
    ("obstacles.0.size", [0.1, 0.1, 1e30], "obstacles[0].size[2]", "at most 10 m"),
    ("obstacles.0.size", [1e-9, 0.1, 0.1], "obstacles[0].size[0]", "at least 0.0001 m"),
    ("obstacles.0.yaw", 1e30, "obstacles[0].yaw", "within +-100 rad"),
])
def test_extreme_numbers_are_refused_with_their_bound(path, value, field, words):
    """A number beyond what a table, a target, an obstacle, a grid or an arm mount can be is one line
    naming the field and the bound (these gave wrong maps with exit 0)."""
    from ease_of_reach.errors import SceneError
    from ease_of_reach.scene import scene_from_dict

    d = _default_dict()
    d["obstacles"] = [{"shape": "box", "position": [0.3, 0.3], "size": [0.1, 0.1, 0.1]}]
    _set(d, path, value)
    with pytest.raises(SceneError) as e:
        scene_from_dict(d, source="s.yaml")
    msg = str(e.value)
    assert msg.startswith(f"s.yaml: {field}: ") and words in msg, msg
    assert "\n" not in msg


def test_yaml_exponent_without_a_dot_is_a_number(tmp_path):
    """PyYAML reads ``1e-2`` (no dot, YAML 1.2's float) as a string; a scene file's is a number."""
    import yaml

    from ease_of_reach.scene import load_scene

    d = _default_dict()
    text = yaml.safe_dump(d).replace("spacing: 0.1", "spacing: 5e-2")
    assert "spacing: 5e-2" in text
    (tmp_path / "s.yaml").write_text(text)
    assert load_scene(tmp_path / "s.yaml").grid.spacing == 0.05


# 4. the viewer takes only its own page's websocket -----------------------------------------------

def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _upgrade(port: int, host: str | None = None, origin: str | None = None, path: str = "/",
             cookie: str | None = None) -> tuple[int, str]:
    """A raw websocket upgrade request to 127.0.0.1:``port``: (status code, the response's head)."""
    import socket

    import viser

    lines = [f"GET {path} HTTP/1.1", f"Host: {host or f'127.0.0.1:{port}'}", "Upgrade: websocket",
             "Connection: Upgrade", "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==", "Sec-WebSocket-Version: 13",
             f"Sec-WebSocket-Protocol: viser-v{viser.__version__}"]
    if origin is not None:
        lines.append(f"Origin: {origin}")
    if cookie is not None:
        lines.append(f"Cookie: {cookie}")
    with socket.create_connection(("127.0.0.1", port), timeout=10) as s:
        s.sendall(("\r\n".join(lines) + "\r\n\r\n").encode())
        head = b""
        while b"\r\n\r\n" not in head:
            chunk = s.recv(4096)
            if not chunk:
                break
            head += chunk
    text = head.decode("latin-1")
    return int(text.split()[1]), text


def _get(port: int, path: str = "/", host: str | None = None) -> tuple[int, dict]:
    import http.client

    c = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
    c.request("GET", path, headers={"Host": host or f"127.0.0.1:{port}"})
    r = c.getresponse()
    r.read()
    return r.status, dict(r.getheaders())


@pytest.fixture(scope="module")
def viewer_server():
    from ease_of_reach.scene import load_default_scene
    from ease_of_reach.viewer import serve

    port = _free_port()
    server = serve(load_default_scene(), host="127.0.0.1", port=port, block=False, exact_at_start=False)
    yield port
    server.ers_viewer.close()
    server.stop()


def test_viewer_refuses_another_pages_websocket(viewer_server):
    """``Origin: http://evil.example`` got 101 (any web page could drive the viewer): now 403. The
    viewer's own page (its Origin), or a client sending none, still connects."""
    port = viewer_server
    code, head = _upgrade(port, origin="http://evil.example")
    assert code == 403 and "Origin" in head
    assert _upgrade(port, origin=f"http://localhost:{port + 1}")[0] == 403  # another local server
    assert _upgrade(port, origin="null")[0] == 403
    assert _upgrade(port, origin=f"http://127.0.0.1:{port}")[0] == 101
    assert _upgrade(port, host=f"localhost:{port}", origin=f"http://localhost:{port}")[0] == 101
    assert _upgrade(port)[0] == 101


def test_viewer_refuses_another_host_name(viewer_server):
    """DNS rebinding: a page of evil.example resolved to 127.0.0.1 sends ``Host: evil.example``."""
    port = viewer_server
    assert _upgrade(port, host=f"evil.example:{port}", origin=f"http://evil.example:{port}")[0] == 403
    assert _get(port, host=f"evil.example:{port}")[0] == 403
    assert _get(port)[0] == 200


def test_remote_viewer_needs_the_printed_token():
    """``--allow-remote``: a token printed at start; without it the websocket is refused, with it (in
    the address, or as the cookie the page gets) accepted."""
    from ease_of_reach.scene import load_default_scene
    from ease_of_reach.viewer import serve

    port = _free_port()
    lines = []
    server = serve(load_default_scene(), host="127.0.0.1", port=port, block=False, exact_at_start=False,
                   allow_remote=True, log=lines.append)
    try:
        token = server.ers_token
        assert token and len(token) >= 24 and f"?token={token}" in lines[-1]
        assert _upgrade(port)[0] == 403
        assert _upgrade(port, path="/?token=wrong")[0] == 403
        assert _upgrade(port, origin="http://evil.example", path=f"/?token={token}")[0] == 403
        assert _upgrade(port, path=f"/?token={token}")[0] == 101
        status, headers = _get(port, f"/?token={token}")
        assert status == 200 and f"ers_view_token_{port}={token}" in headers.get("Set-Cookie", "")
        assert "Set-Cookie" not in _get(port, "/?token=wrong")[1]
        assert _upgrade(port, origin=f"http://127.0.0.1:{port}", cookie=f"ers_view_token_{port}={token}")[0] == 101
    finally:
        server.ers_viewer.close()
        server.stop()


# 5. SIGTERM handled as Ctrl-C; a later run removes a killed run's temporaries --------------------

EXACT_TINY = ["exact", "default", "--cells", "2", "--spacing", "0.3", "--workers", "1", "--no-progress"]


def test_sigterm_in_the_write_step_leaves_no_temporaries(tmp_path, monkeypatch, capsys):
    """SIGTERM arriving while the three outputs are written (it used to leave ``.map.json.*.tmp.json``
    and two more): exit 143, one line, no output and no temporary in --out."""
    import signal

    from ease_of_reach import plots
    from ease_of_reach.cli import main

    def killed_while_plotting(*a, **k):
        os.kill(os.getpid(), signal.SIGTERM)

    monkeypatch.setattr(plots, "plot_heatmap", killed_while_plotting)
    out = tmp_path / "out"
    rc = main([*EXACT_TINY, "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 143 and err[-1] == "ers: terminated (SIGTERM)"
    assert sorted(p.name for p in out.iterdir()) == []
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL  # main() put the handler back


def test_sigterm_during_the_computation_exits_143(tmp_path):
    """``timeout`` / systemd / a scheduler stopping a long run: one line, exit 143, no traceback."""
    import signal
    import time

    out = tmp_path / "out"
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src"), "ERS_CACHE_DIR": str(tmp_path / "cache")}
    p = subprocess.Popen([sys.executable, "-m", "ease_of_reach", "exact", "default", "--cells", "14", "--workers", "2",
                          "--no-progress", "--out", str(out)], stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
                         env=env, start_new_session=True)
    deadline = time.monotonic() + 120
    while not list((tmp_path / "cache" / "hulls").glob("*.json")) and time.monotonic() < deadline:
        time.sleep(0.2)  # until the arm is loaded: the empty map's 196 cells take a minute from there
    time.sleep(1.0)
    assert p.poll() is None, "finished before the signal"
    os.killpg(p.pid, signal.SIGTERM)  # the whole group, as timeout(1) and systemd do: its workers too
    _, err = p.communicate(timeout=120)
    assert p.returncode == 143, err
    assert "Traceback" not in err and err.strip().splitlines()[-1] == "ers: terminated (SIGTERM)"
    assert not out.exists() or not any(out.iterdir())


def _dead_pid() -> int:
    p = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    return int(p.stdout)


def test_a_later_run_removes_a_killed_runs_temporaries(tmp_path, capsys):
    """Temporaries of a run killed with -9 (its process gone) are removed by the next run writing the
    same folder; a live process's, and anything else, are kept."""
    import time

    from ease_of_reach.cli import main

    out = tmp_path / "out"
    out.mkdir()
    dead, old = _dead_pid(), time.time() - 3600
    stale = [out / f".map.json.{dead}-ab12cd34.tmp.json", out / f".heatmap.png.{dead}-x_9.tmp.png",
             out / ".grasps.jsonl.oldstyle1.tmp.jsonl"]  # an older version's name, without its pid
    live = out / f".map.json.{os.getpid()}-zz.tmp.json"
    other = out / "notes.tmp.txt"
    for p in (*stale, live, other):
        p.write_text("half")
        os.utime(p, (old, old))
    assert main([*EXACT_TINY, "--out", str(out)]) == 0
    names = {p.name for p in out.iterdir()}
    assert names == {"map.json", "grasps.jsonl", "heatmap.png", live.name, other.name}


def test_the_cache_is_cleaned_of_a_killed_runs_temporaries(tmp_path):
    import time

    from ease_of_reach.exact.cache import save_empty

    dead, old = _dead_pid(), time.time() - 3600
    stale = tmp_path / f".empty-k.npz.{dead}-abcdefgh.tmp.npz"
    stale.write_bytes(b"half")
    os.utime(stale, (old, old))
    save_empty(tmp_path / "empty-k.npz", 2, _toy_records(), "k", 6)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["empty-k.npz"]


# 6. --out "" ------------------------------------------------------------------------------------

@pytest.mark.parametrize("argv", [
    ["exact", "default"], ["estimate", "default"], ["place", "default"], ["dataset", "--samples", "1"],
    ["train", "somewhere"], ["scene-from-points", "x.ply", "--target", "0,0"],
])
def test_empty_out_is_refused(tmp_path, monkeypatch, capsys, argv):
    """``--out ""`` wrote map.json, grasps.jsonl and heatmap.png into the current folder: refused."""
    from ease_of_reach.cli import main

    monkeypatch.chdir(tmp_path)
    assert main([*argv, "--out", ""]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].endswith("argument --out: must not be empty (give a folder or file name; '.' for the current folder)")
    assert list(tmp_path.iterdir()) == []


def test_an_out_folder_root_cannot_write_is_found_before_the_computation(monkeypatch, capsys):
    """Under /proc even root cannot create a folder; it was found only after the whole map."""
    from ease_of_reach import exact
    from ease_of_reach.cli import main

    if not Path("/proc/self").is_dir():
        pytest.skip("no /proc")
    monkeypatch.setattr(exact, "compute_exact", lambda *a, **k: pytest.fail("computed before the check"))
    assert main([*EXACT_TINY, "--out", "/proc/ers-out"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("ers: error: /proc/ers-out: --out: cannot create a file in /proc (") and "\n" not in err


# 7. huge and deep files -------------------------------------------------------------------------

def _grid_of_boxes(n: int, pitch: float = 0.05) -> list[dict]:
    """``n`` boxes 2 cm wide on a square lattice of ``pitch`` (none overlapping), away from the cup."""
    side = int(np.ceil(np.sqrt(n)))
    return [{"shape": "box", "position": [0.5 + pitch * (k % side), 0.5 + pitch * (k // side)],
             "size": [0.02, 0.02, 0.05]} for k in range(n)]


def test_the_overlap_check_is_not_pairwise(monkeypatch):
    """1,000 obstacles: the exact overlap test runs on the near pairs only (about 4 a box here, not
    the 499,500 of every pair), and an overlap is still the first one in order."""
    from ease_of_reach import scene as scene_mod
    from ease_of_reach.errors import SceneError

    calls = []
    real = scene_mod.shapes_overlap
    monkeypatch.setattr(scene_mod, "shapes_overlap", lambda a, b, *r: calls.append(1) or real(a, b, *r))
    d = _default_dict()
    d["obstacles"] = _grid_of_boxes(1000, pitch=0.021)
    scene_mod.scene_from_dict(d)
    assert len(calls) < 6 * 1000
    d["obstacles"][700]["position"] = list(d["obstacles"][300]["position"])
    d["obstacles"][900]["position"] = list(d["obstacles"][10]["position"])
    with pytest.raises(SceneError, match=r"obstacles\[700\]: overlaps obstacles\[300\]$"):
        scene_mod.scene_from_dict(d)


def test_the_pairs_are_every_overlapping_pair():
    from ease_of_reach.scene import near_pairs

    rng = np.random.default_rng(3)
    for _ in range(50):
        n = int(rng.integers(2, 60))
        c, r = rng.uniform(-1, 1, (n, 2)), np.exp(rng.uniform(np.log(1e-3), np.log(0.6), n))
        want = [(i, j) for i in range(n) for j in range(i) if np.hypot(*(c[i] - c[j])) < r[i] + r[j] + 1e-9]
        assert near_pairs(c, r) == want


def test_too_many_obstacles_is_one_line_with_the_limit():
    from ease_of_reach.errors import SceneError
    from ease_of_reach.scene import MAX_OBSTACLES, scene_from_dict

    d = _default_dict()
    d["obstacles"] = _grid_of_boxes(MAX_OBSTACLES + 1)
    with pytest.raises(SceneError, match=r"^s: obstacles: at most 1,000 obstacles \(got 1,001\)$"):
        scene_from_dict(d, source="s")


def test_a_huge_scene_file_is_refused_unread(tmp_path):
    """A 5 MB scene (71k obstacles hung in validation): refused by its size, the limit said."""
    from ease_of_reach.errors import SceneError
    from ease_of_reach.scene import load_scene

    p = tmp_path / "big.yaml"
    p.write_text("obstacles:\n" + "  - {shape: box, position: [1, 1], size: [0.1, 0.1, 0.1]}\n" * 90000)
    assert p.stat().st_size > 5e6
    with pytest.raises(SceneError, match=r"big.yaml: <file>: .* bytes: larger than the 2,097,152 bytes"):
        load_scene(p)


@pytest.mark.parametrize("suffix, text", [
    (".yaml", "a: " + "[" * 600 + "]" * 600 + "\n"),
    (".yaml", "".join("  " * k + "k:\n" for k in range(600)) + "  " * 600 + "v: 1\n"),
    (".json", "[" * 100000 + "]" * 100000),
    (".json", '{"a": ' * 40 + "1" + "}" * 40),
])
def test_deep_nesting_is_one_line(tmp_path, suffix, text):
    """Nesting 600 levels (YAML) or 100k (JSON) ended in a 3,000-line RecursionError traceback."""
    p = tmp_path / f"deep{suffix}"
    p.write_text(text)
    rc, _, err = _ers("estimate", str(p), "--out", str(tmp_path / "out"))
    assert rc == 2 and len(err.strip().splitlines()) == 1, err[-500:]
    assert f"deep{suffix}: <file>: nested" in err


# 8. point clouds, URDFs ------------------------------------------------------------------------

def _pcd(path: Path, n: int = 10, binary: bool = True) -> bytes:
    from pypcd4 import Encoding, PointCloud

    pts = np.random.default_rng(0).uniform(0.3, 0.5, (n, 3)).astype(np.float32)
    PointCloud.from_xyz_points(pts).save(path, encoding=Encoding.BINARY if binary else Encoding.ASCII)
    return path.read_bytes()


@pytest.mark.parametrize("damage, words", [
    ("binary cut short", "cut short: its header counts 10 points (POINTS), its data holds 5"),
    ("binary cut at a point", "cut short: its header counts 10 points (POINTS), its data holds 8"),
    ("header counts more (binary)", "cut short: its header counts 20 points (POINTS), its data holds 10"),
    ("header counts more (ascii)", "its header counts 20 points (POINTS), its data holds 10: cut short or damaged"),
    ("ascii cut short", "its header counts 10 points (POINTS), its data holds 7: cut short or damaged"),
    ("garbage header", "not a valid PCD header (POINTS, WIDTH, HEIGHT, SIZE or DATA missing or not a number)"),
    ("no header", "not a PCD file (no DATA line in its header)"),
])
def test_a_damaged_pcd_is_one_whole_line(tmp_path, damage, words):
    """A PCD that holds fewer points than its header counts was accepted (a cut-short binary one as
    "nothing stands on the table"); a garbage header's message was cut off mid-sentence."""
    from ease_of_reach.shapes import ShapeFileError, read_points

    p = tmp_path / "cloud.pcd"
    data = _pcd(p, binary="ascii" not in damage)
    assert read_points(p).shape == (10, 3)
    if damage == "binary cut short":
        p.write_bytes(data[:-50])
    elif damage == "binary cut at a point":
        p.write_bytes(data[:-24])
    elif damage.startswith("header counts more"):
        p.write_bytes(data.replace(b"POINTS 10", b"POINTS 20").replace(b"WIDTH 10", b"WIDTH 20"))
    elif damage == "ascii cut short":
        p.write_bytes(b"\n".join(data.split(b"\n")[:-4]) + b"\n")
    elif damage == "garbage header":
        p.write_bytes(b"VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F Q\nCOUNT 1 1\nWIDTH ten\nPOINTS many\nDATA ascii\n")
    else:
        p.write_bytes(b"\x00\xff garbage\nnot a header\n" * 10)
    with pytest.raises(ShapeFileError) as e:
        read_points(p)
    assert str(e.value) == f"{p}: {words}"


def _arm_with_urdf(tmp_path: Path, urdf: str) -> Path:
    text = (ROOT / "src/ease_of_reach/data/arms/jaco.yaml").read_text()
    import re

    text = re.sub(r"(?m)^urdf: .*$", f"urdf: {urdf}", text)
    text = re.sub(r"(?m)^name: .*$", "name: my_jaco", text)  # an arm file may not take a shipped arm's name
    p = tmp_path / "arm.yaml"
    p.write_text(text)
    return p


@pytest.mark.parametrize("urdf, words", [
    ("/dev/zero", "/dev/zero: not a regular file"),
    ("example-robot-data:../..", "example-robot-data:../..: resolves outside example-robot-data"),
    ("example-robot-data:robots/../../../../etc/hostname", "resolves outside example-robot-data"),
])
def test_a_urdf_that_is_no_file_of_its_package_is_one_line(tmp_path, urdf, words):
    """``/dev/zero`` was "no such file"; ``example-robot-data:../..`` resolved outside that package."""
    from ease_of_reach.arm.model import get_arm

    with pytest.raises(ErsError) as e:
        get_arm(_arm_with_urdf(tmp_path, urdf)).urdf_path
    assert words in str(e.value) and "urdf" in str(e.value)


def test_an_arm_file_that_is_a_device_is_not_no_such_file(capsys):
    from ease_of_reach.cli import main

    assert main(["exact", "default", "--arm", "/dev/zero", "--out", "/tmp/never"]) == 2
    assert "/dev/zero: cannot read file: not a regular file" in capsys.readouterr().err


def test_a_read_only_cache_is_one_warning(tmp_path, monkeypatch, capsys):
    """A read-only cache folder (a shared or container install; root writes anyway, so the refusal is
    made here): the map is returned, one line says it was not kept, and the next read is a miss."""
    from ease_of_reach.exact import cache

    def read_only(*a, **k):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(cache, "save_checked_npz", read_only)
    monkeypatch.setattr(cache, "_UNWRITABLE", set())
    monkeypatch.setattr(cache, "_UNSAVED", type(cache._UNSAVED)())
    assert not cache.save_empty(tmp_path / "empty-k.npz", 2, _toy_records(), "k", 6)
    assert not cache.save_empty(tmp_path / "empty-k.npz", 2, _toy_records(), "k", 6)
    assert not cache.save_empty(tmp_path / "empty-j.npz", 2, _toy_records(), "j", 6)  # another file, same folder
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"ers: warning: {tmp_path}: cannot write the cache (Permission denied); empty-k.npz (and what "
                   "else this run computes) is not kept, the next run computes it again (set ERS_CACHE_DIR to a "
                   "folder you can write)"]  # once a process and folder
    assert cache.load_empty(tmp_path / "empty-k.npz", 2, "k") is None


def test_a_read_only_cache_keeps_the_map_for_the_process(tmp_path, monkeypatch):
    """A map the cache folder could not take is kept for the rest of the process (the last few), so the
    same run does not compute it again (a new target's estimate asks for its empty map twice: its
    grasps' pass, then the map)."""
    from ease_of_reach.exact import cache
    from ease_of_reach.exact.records import ExactOptions
    from ease_of_reach.scene import load_default_scene

    def read_only(*a, **k):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(cache, "save_checked_npz", read_only)
    monkeypatch.setattr(cache, "_UNWRITABLE", set())
    monkeypatch.setattr(cache, "_UNSAVED", type(cache._UNSAVED)())
    monkeypatch.setattr(cache, "empty_key", lambda scene, options, seed: "k")
    scene, options = load_default_scene(), ExactOptions()
    assert cache.find_empty(scene, options, 0, cache_dir=tmp_path, packaged=False) is None
    recs = _toy_records()
    assert not cache.save_empty(tmp_path / "empty-k.npz", 2, recs, "k", 6)
    assert cache.find_empty(scene, options, 0, cache_dir=tmp_path, packaged=False) is recs
    for i in range(cache.UNSAVED_KEPT):  # bounded: the oldest goes
        cache.save_empty(tmp_path / f"empty-{i}.npz", 2, _toy_records(), str(i), 6)
    assert cache.find_empty(scene, options, 0, cache_dir=tmp_path, packaged=False) is None


def test_a_later_train_removes_its_model_files_temporaries(tmp_path, capsys):
    """A file output (``ers train --out model.json``): the killed run's temporaries of that file go,
    other files' stay."""
    import time

    from ease_of_reach.cli import main

    dead, old = _dead_pid(), time.time() - 3600
    mine = tmp_path / f".model.json.{dead}-abcdefgh.tmp.json"
    other = tmp_path / f".other.json.{dead}-abcdefgh.tmp.json"
    for p in (mine, other):
        p.write_text("half")
        os.utime(p, (old, old))
    assert main(["train", str(tmp_path / "no-dataset"), "--out", str(tmp_path / "model.json")]) == 2
    assert not mine.exists() and other.exists()


def test_a_cache_folder_that_cannot_be_written_is_found_before_the_work(tmp_path):
    """``cache_writable``: a new folder is made and written; under /proc, where ``os.access`` says yes to
    root, no file can be created, and the answer is no."""
    import os

    from ease_of_reach.exact.cache import cache_writable

    assert cache_writable(tmp_path / "new" / "cache") and (tmp_path / "new" / "cache").is_dir()
    assert not list((tmp_path / "new" / "cache").iterdir())  # the probe removed
    if not Path("/proc/self").is_dir():
        pytest.skip("no /proc")
    assert not cache_writable(Path("/proc") / f"ers-nope-{os.getpid()}")
