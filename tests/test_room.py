"""The room and the drive: Nav2 maps read right, bad ones refused in one line, and ``ers place`` with a
start pose chooses only poses the wheelchair can drive to, on a path whose footprints never touch an
occupied cell (checked here against the map by point sampling, independently of the planner).

Small rooms (5 cm cells, a few metres) and the shipped estimate; the exact engine runs once (``--verify``).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from ease_of_reach.cli import main
from ease_of_reach.errors import ErsError, SceneError
from ease_of_reach.placement import PlacementOptions, place
from ease_of_reach.room import (LATTICE_STEP, YAWS, CellChecker, _coarse_occupancy, _kernels, _room_free, footprint_hits_cells, load_room_map, rect_square_overlap, wrap)
from ease_of_reach.scene import load_default_scene, load_scene, scene_from_dict

RES = 0.05
ORIGIN = (-3.0, -3.0)
SIZE = (5.5, 4.5)  # m, x and y
START = [1.6, -2.3, math.pi]
# occupied world rectangles (x0, x1, y0, y1), m: the wall the table stands against, and a sofa that
# shuts the nook west of the table (a 0.39 m gap between its corner and the table's)
NORTH_WALL = (-3.0, 2.5, 0.75, 1.5)
SOFA = (-3.0, -0.3, -1.85, -1.0)
# a wall across the room south of the table: nothing near the cup is reachable from the start
BARRIER = (-0.3, 2.5, -0.95, -0.9)


def write_pgm(path, img: np.ndarray) -> None:
    h, w = img.shape
    path.write_bytes(b"P5\n# test\n%d %d\n255\n" % (w, h) + img.astype(np.uint8).tobytes())


def make_room(folder, rects, name="room", origin=ORIGIN, yaml_extra="", image=None) -> str:
    """A Nav2 map of the room (free 254, occupied 0) with the world rectangles ``rects`` occupied."""
    nx, ny = int(round(SIZE[0] / RES)), int(round(SIZE[1] / RES))
    X, Y = np.meshgrid(origin[0] + (np.arange(nx) + 0.5) * RES, origin[1] + (np.arange(ny) + 0.5) * RES)
    occ = np.zeros((ny, nx), dtype=bool)
    for x0, x1, y0, y1 in rects:
        occ |= (X > x0) & (X < x1) & (Y > y0) & (Y < y1)
    img = np.where(occ, 0, 254)[::-1]  # the image's first row is the top
    write_pgm(folder / f"{name}.pgm", img)
    (folder / f"{name}.yaml").write_text(
        f"image: {image or name + '.pgm'}\nresolution: {RES}\norigin: [{origin[0]}, {origin[1]}, 0.0]\n"
        f"negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.25\n{yaml_extra}")
    return str(folder / f"{name}.yaml")


def room_scene(folder, rects=(NORTH_WALL, SOFA), start=START, name="room"):
    make_room(folder, rects, name)
    d = load_default_scene().to_dict()
    d["grid"] = {"cells": 4, "spacing": 0.1}
    d["room"] = {"map": f"{name}.yaml"}
    d["wheelchair"]["start"] = list(start)
    import yaml

    (folder / f"{name}_scene.yaml").write_text(yaml.safe_dump(d, sort_keys=False))
    return folder / f"{name}_scene.yaml"


@pytest.fixture(scope="module")
def nook(tmp_path_factory):
    """The room with the nook, its scene and its placement."""
    folder = tmp_path_factory.mktemp("nook")
    path = room_scene(folder)
    scene = load_scene(path)
    return path, scene, place(scene)


# ---------------------------------------------------------------------------------------------
# Independent checks: the footprint sampled by points against the map's cells and the table
# ---------------------------------------------------------------------------------------------

def rect_points(x, y, yaw, hx, hy, step=0.004):
    nx, ny = int(math.ceil(2 * hx / step)) + 1, int(math.ceil(2 * hy / step)) + 1
    u, v = np.meshgrid(np.linspace(-hx, hx, nx), np.linspace(-hy, hy, ny))
    c, s = math.cos(yaw), math.sin(yaw)
    return np.stack([x + c * u.ravel() - s * v.ravel(), y + s * u.ravel() + c * v.ravel()], -1)


def touches(scene, room, x, y, yaw, grow):
    """Whether the footprint (grown by ``grow``) at a world pose has a point strictly inside an occupied
    cell (or outside the map), the table's footprint or an obstacle's box or circle."""
    L, W = scene.wheelchair.size
    P = rect_points(x, y, yaw, L / 2 + grow, W / 2 + grow)
    ox, oy, _ = room.origin
    fx, fy = (P[:, 0] - ox) / room.resolution, (P[:, 1] - oy) / room.resolution
    interior = (np.abs(fx - np.rint(fx)) > 1e-6) & (np.abs(fy - np.rint(fy)) > 1e-6)  # not on a cell edge
    i, j = np.floor(fy).astype(int), np.floor(fx).astype(int)
    H, W_ = room.occupied.shape
    out = (i < 0) | (i >= H) | (j < 0) | (j >= W_)
    if (out & interior).any():
        return True
    ok = ~out & interior
    if room.occupied[i[ok], j[ok]].any():
        return True
    fp = scene.table.footprint
    shapes = [("box", fp.center, fp.size, fp.yaw)] + [
        ("box", o.position, o.size[:2], o.yaw) if o.shape == "box" else ("cyl", o.position, o.radius, 0.0)
        for o in scene.primitive_obstacles]
    for kind, c, size, th in shapes:
        d = P - np.asarray(c)
        if kind == "box":
            u = math.cos(th) * d[:, 0] + math.sin(th) * d[:, 1]
            v = -math.sin(th) * d[:, 0] + math.cos(th) * d[:, 1]
            if ((np.abs(u) < size[0] / 2 - 1e-9) & (np.abs(v) < size[1] / 2 - 1e-9)).any():
                return True
        elif (np.hypot(d[:, 0], d[:, 1]) < size - 1e-9).any():
            return True
    return False


def dense(path, step=0.01, turn=math.radians(1.0)):
    """The path's poses with each segment cut into pieces of at most ``step`` m and ``turn`` rad."""
    out = [path[:1]]
    for a, b in zip(path[:-1], path[1:]):
        dth = (b[2] - a[2] + math.pi) % (2 * math.pi) - math.pi
        k = max(1, int(math.ceil(max(math.hypot(b[0] - a[0], b[1] - a[1]) / step, abs(dth) / turn))))
        f = np.arange(1, k + 1)[:, None] / k
        out.append(np.column_stack([a[0] + f[:, 0] * (b[0] - a[0]), a[1] + f[:, 0] * (b[1] - a[1]), a[2] + f[:, 0] * dth]))
    return np.concatenate(out)


# ---------------------------------------------------------------------------------------------
# The map
# ---------------------------------------------------------------------------------------------

def test_pgm_map_reads_rows_bottom_up_with_nav2_thresholds(tmp_path):
    img = np.array([[0, 254, 205],  # the top row (largest y)
                    [254, 100, 254]], dtype=np.uint8)
    write_pgm(tmp_path / "m.pgm", img)
    (tmp_path / "m.yaml").write_text("image: m.pgm\nresolution: 0.1\norigin: [1.0, 2.0, 0.0]\nnegate: 0\n"
                                     "occupied_thresh: 0.65\nfree_thresh: 0.196\n")
    m = load_room_map(tmp_path / "m.yaml")
    # 205 is Nav2's unknown (p = 0.196, not below free_thresh): occupied; 100 is in between: occupied too
    assert m.occupied.tolist() == [[False, True, False], [True, False, True]]
    assert m.resolution == 0.1 and m.origin == (1.0, 2.0, 0.0)
    (tmp_path / "n.yaml").write_text("image: m.pgm\nresolution: 0.1\norigin: [0, 0, 0]\nnegate: 1\n"
                                     "occupied_thresh: 0.65\nfree_thresh: 0.196\n")
    n = load_room_map(tmp_path / "n.yaml")  # negate: white is occupied
    assert n.occupied.tolist() == [[True, True, True], [False, True, True]]


def test_png_map_with_alpha_unknown_and_raw_mode(tmp_path):
    from PIL import Image

    rgba = np.zeros((2, 2, 4), dtype=np.uint8)
    rgba[..., :3] = 254
    rgba[..., 3] = 255
    rgba[0, 0, :3] = 0  # occupied
    rgba[1, 1, 3] = 0  # fully transparent: unknown
    Image.fromarray(rgba, "RGBA").save(tmp_path / "m.png")
    (tmp_path / "m.yaml").write_text("image: m.png\nresolution: 0.05\norigin: [0, 0, 0]\nnegate: 0\n"
                                     "occupied_thresh: 0.65\nfree_thresh: 0.25\n")
    assert load_room_map(tmp_path / "m.yaml").occupied.tolist() == [[False, True], [True, False]]
    raw = np.array([[0, 100], [255, 10]], dtype=np.uint8)  # raw: value / 100, above 100 unknown
    write_pgm(tmp_path / "r.pgm", raw)
    (tmp_path / "r.yaml").write_text("image: r.pgm\nmode: raw\nresolution: 0.05\norigin: [0, 0, 0]\nnegate: 0\n"
                                     "occupied_thresh: 0.65\nfree_thresh: 0.25\n")
    assert load_room_map(tmp_path / "r.yaml").occupied.tolist() == [[True, False], [False, True]]


def test_map_frame_round_trip_with_a_turned_origin(tmp_path):
    write_pgm(tmp_path / "m.pgm", np.full((4, 6), 254))
    (tmp_path / "m.yaml").write_text("image: m.pgm\nresolution: 0.5\norigin: [1.0, -2.0, 0.7]\n"
                                     "negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.25\n")
    m = load_room_map(tmp_path / "m.yaml")
    x, y, t = np.array([0.3, -4.0]), np.array([2.0, 0.5]), np.array([0.1, 3.0])
    mx, my, mt = m.to_map(x, y, t)
    bx, by, bt = m.to_world(mx, my, mt)
    assert np.allclose([bx, by], [x, y]) and np.allclose(wrap(bt - t), 0)
    assert np.allclose(m.extent_world()[1], [1.0 + 3.0 * math.cos(0.7), -2.0 + 3.0 * math.sin(0.7)])


NAV2 = "negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.25\n"  # the fields every Nav2 map has


def test_a_map_key_nav2_ignores_is_ignored(tmp_path):
    # servers built on Nav2's map format add keys of their own; a key near a known field's name is refused
    # as its misspelling (above), another is read past, as Nav2 reads past it
    write_pgm(tmp_path / "m.pgm", np.full((4, 6), 254))
    (tmp_path / "m.yaml").write_text("image: m.pgm\nresolution: 0.5\norigin: [0, 0, 0]\n" + NAV2
                                     + "elevation_image: e.pgm\nmin_height: 0.0\n")
    m = load_room_map(tmp_path / "m.yaml")
    assert m.resolution == 0.5 and not m.occupied.any()


@pytest.mark.parametrize("yaml_text, files, words", [
    ("image: none.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n" + NAV2, {}, "image: no such file"),
    ("image: m.pgm\nresolution: -1\norigin: [0, 0, 0]\n" + NAV2, {"m.pgm": b"P5\n1 1\n255\n\x00"},
     "resolution: must be > 0"),
    ("image: m.pgm\nresolution: 0.05\norigin: [0, 0, 0]\nnegate: 0\nfree_thresh: 0.9\noccupied_thresh: 0.5\n",
     {"m.pgm": b"P5\n1 1\n255\n\x00"}, "free_thresh, occupied_thresh"),
    ("image: m.pgm\nresolution: 0.05\norigin: zero\n" + NAV2, {"m.pgm": b"P5\n1 1\n255\n\x00"},
     "origin: must be [x, y, yaw]"),
    ("image: m.pgm\nresolution: 0.05\norigin: [0, 0]\n" + NAV2, {"m.pgm": b"P5\n1 1\n255\n\x00"},
     "origin: must be [x, y, yaw]"),  # two values: Nav2 needs the yaw too
    ("image: m.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n" + NAV2, {"m.pgm": b"P5\n4 4\n255\n\x00\x00"},
     "truncated PGM data"),
    ("image: m.png\nresolution: 0.05\norigin: [0, 0, 0]\n" + NAV2, {"m.png": b"\x89PNG\r\n\x1a\nnot really"},
     "image: cannot read"),
    ("[unclosed\n", {}, "not YAML"),
    ("resolution: 0.05\n", {}, "image: field required"),
    # a misspelt field is named (it was read as its default: a negated map read un-negated, and the error
    # then blamed the start), and so is a missing one
    ("image: m.pgm\nresolution: 0.05\norigin: [0, 0, 0]\nngate: 1\noccupied_thresh: 0.65\nfree_thresh: 0.25\n",
     {"m.pgm": b"P5\n1 1\n255\n\x00"}, "ngate: unknown field (a misspelling of negate?)"),
    ("image: m.pgm\nresolution: 0.05\norigin: [0, 0, 0]\nnegate: 0\noccupied_thresh: 0.65\nfree_tresh: 0.25\n",
     {"m.pgm": b"P5\n1 1\n255\n\x00"}, "free_tresh: unknown field (a misspelling of free_thresh?)"),
    ("image: m.pgm\nresolution: 0.05\norigin: [0, 0, 0]\nnegate: 0\noccupied_thresh: 0.65\n",
     {"m.pgm": b"P5\n1 1\n255\n\x00"}, "free_thresh: field required"),
    ("image: m.pgm\nresolution: 0.05\norigin: [0, 0, 0]\noccupied_thresh: 0.65\nfree_thresh: 0.25\n",
     {"m.pgm": b"P5\n1 1\n255\n\x00"}, "negate: field required"),
])
def test_bad_map_files_give_one_line_errors(tmp_path, capsys, yaml_text, files, words):
    for name, data in files.items():
        (tmp_path / name).write_bytes(data)
    (tmp_path / "bad.yaml").write_text(yaml_text)
    d = load_default_scene().to_dict()
    d["room"] = {"map": "bad.yaml"}
    d["wheelchair"]["start"] = START
    (tmp_path / "scene.json").write_text(json.dumps(d))
    with pytest.raises(SceneError) as exc:
        load_scene(tmp_path / "scene.json")
    msg = str(exc.value)
    assert "\n" not in msg and "room.map" in msg and "bad.yaml" in msg and words in msg
    assert main(["place", str(tmp_path / "scene.json"), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and words in err
    assert not (tmp_path / "out").exists()  # nothing half-written


def test_room_needs_a_start_and_the_scene_keeps_its_old_entries_without_one(tmp_path):
    make_room(tmp_path, [NORTH_WALL])
    d = load_default_scene().to_dict()
    assert "room" not in d and "start" not in d["wheelchair"]  # scenes without a room: their dicts as before
    d["room"] = {"map": str(tmp_path / "room.yaml")}
    with pytest.raises(SceneError, match="wheelchair.start: required with room"):
        scene_from_dict(d)
    d["wheelchair"]["start"] = START
    s = scene_from_dict(d)
    again = scene_from_dict(s.to_dict())
    assert again.room.map == s.room.map and again.wheelchair.start == tuple(START)
    assert s.for_target(0).room == s.room and s.empty().room == s.room


# ---------------------------------------------------------------------------------------------
# The exact test and the lattice
# ---------------------------------------------------------------------------------------------

def test_rect_square_overlap_agrees_with_point_sampling():
    rng = np.random.default_rng(3)
    n = 400
    cx, cy, th = rng.uniform(-0.3, 0.3, n), rng.uniform(-0.3, 0.3, n), rng.uniform(-np.pi, np.pi, n)
    got = rect_square_overlap(cx, cy, th, 0.2, 0.1, 0.0, 0.0, 0.05)
    for k in range(n):
        P = rect_points(cx[k], cy[k], th[k], 0.2, 0.1, step=0.002)
        inside = (np.abs(P[:, 0]) < 0.05) & (np.abs(P[:, 1]) < 0.05)
        if inside.any():
            assert got[k]
        elif got[k]:  # an overlap the samples missed must be thin
            P = rect_points(cx[k], cy[k], th[k], 0.2, 0.1, step=0.0003)
            assert ((np.abs(P[:, 0]) < 0.0505) & (np.abs(P[:, 1]) < 0.0505)).any()


def test_lattice_turns_and_drives_are_the_exact_tests_at_their_poses(nook):
    """The FFT correlations say what the exact test says: a turn by 5° is free when the footprint is at
    every 5/3° of it, a drive by one cell when the footprint lengthened by the step and centred half-way is."""
    from ease_of_reach.room import _DRIVE_DIRS, _drive_kernels

    _, scene, res = nook
    ds = res.drive
    occ = _coarse_occupancy(ds.room, LATTICE_STEP)
    turn = _room_free(occ, _kernels(ds.hx, ds.hy, LATTICE_STEP, 3))
    drive = _room_free(occ, _drive_kernels(ds.hx, ds.hy, LATTICE_STEP))
    rng = np.random.default_rng(0)
    n = 3000
    k = rng.integers(0, YAWS, n)
    i, j = rng.integers(0, occ.shape[0], n), rng.integers(0, occ.shape[1], n)
    x, y = (j + 0.5) * LATTICE_STEP, (i + 0.5) * LATTICE_STEP
    direct = np.ones(n, dtype=bool)
    for f in (0, 1 / 3, 2 / 3, 1):
        direct &= ~footprint_hits_cells(occ, LATTICE_STEP, x, y, -np.pi + 2 * np.pi * (k + f) / YAWS, ds.hx, ds.hy)
    assert np.array_equal(turn[k, i, j], direct)
    assert direct.any() and (~direct).any()
    a = rng.integers(0, 8, n)
    dj, di = np.array(_DRIVE_DIRS)[a].T
    length = LATTICE_STEP * np.hypot(dj, di)
    swept = np.array([not footprint_hits_cells(occ, LATTICE_STEP, x[q] + dj[q] * LATTICE_STEP / 2,
                                               y[q] + di[q] * LATTICE_STEP / 2, -np.pi + 2 * np.pi * a[q] / 8,
                                               ds.hx + length[q] / 2, ds.hy)[0] for q in range(n)])
    assert np.array_equal(drive[a, i, j], swept)
    # the drive space's lattice has the table and obstacles too: never free where the room alone is not
    assert not (ds.turn & ~turn).any()


def test_cell_checker_shortcuts_change_no_verdict(nook):
    """The distance transform's and the outline points' shortcuts against every occupied cell tested."""
    _, _, res = nook
    room = res.drive.room
    rng = np.random.default_rng(1)
    n = 1500
    mx, my = rng.uniform(-0.3, 5.8, n), rng.uniform(-0.3, 4.8, n)
    th = rng.uniform(-np.pi, np.pi, n)
    hx, hy = 0.58, 0.36
    got = CellChecker(room.occupied, room.resolution, hx, hy).hits(mx, my, th)
    pad = 20
    occ = np.pad(room.occupied, pad, constant_values=True)  # outside the map: occupied
    i, j = np.nonzero(occ)
    sx, sy = (j - pad + 0.5) * room.resolution, (i - pad + 0.5) * room.resolution
    brute = np.array([rect_square_overlap(mx[k], my[k], th[k], hx, hy, sx, sy, room.resolution / 2).any()
                      for k in range(n)])
    inside = (mx > 0.7) & (mx < 4.8) & (my > 0.7) & (my < 3.8)  # far enough from the map's edge for the padding
    assert np.array_equal(got[inside], brute[inside])
    assert got[inside].any() and (~got[inside]).any()


def test_a_fine_map_is_tested_on_its_blocks_then_its_cells(tmp_path):
    """A 1 cm map: the two-level test (5 cm blocks, then cells) says what every cell tested says."""
    from ease_of_reach.room import room_checker

    rng = np.random.default_rng(4)
    occ = np.zeros((300, 300), dtype=bool)  # 3 x 3 m at 1 cm: a few thin walls and specks
    occ[100, 20:280] = True
    occ[150:290, 200] = True
    occ[rng.integers(0, 300, 6), rng.integers(0, 300, 6)] = True
    write_pgm(tmp_path / "f.pgm", np.where(occ, 0, 254)[::-1])
    (tmp_path / "f.yaml").write_text("image: f.pgm\nresolution: 0.01\norigin: [0, 0, 0]\nnegate: 0\n"
                                     "occupied_thresh: 0.65\nfree_thresh: 0.25\n")
    room = load_room_map(tmp_path / "f.yaml")
    n = 800
    mx, my, th = rng.uniform(0.7, 2.3, n), rng.uniform(0.7, 2.3, n), rng.uniform(-np.pi, np.pi, n)
    got = room_checker(room, 0.58, 0.36).hits(mx, my, th)
    i, j = np.nonzero(room.occupied)
    brute = np.array([rect_square_overlap(mx[k], my[k], th[k], 0.58, 0.36, (j + 0.5) * 0.01, (i + 0.5) * 0.01,
                                          0.005).any() for k in range(n)])
    assert np.array_equal(got, brute) and got.any() and (~got).any()


# ---------------------------------------------------------------------------------------------
# Placement with the room
# ---------------------------------------------------------------------------------------------

def test_path_runs_from_the_start_to_the_chosen_pose_and_never_touches_an_occupied_cell(nook):
    _, scene, res = nook
    b, P = res.best, res.path
    assert b is not None and P is not None
    assert np.allclose(P[0], START[:2] + [wrap(START[2])]) or np.allclose(P[0], START)
    assert np.allclose(P[-1], [b.x, b.y, b.yaw])
    d = np.hypot(np.diff(P[:, 0]), np.diff(P[:, 1]))
    t = np.abs(wrap(np.diff(P[:, 2])))
    assert d.max() <= 0.05 + 1e-9 and t.max() <= math.radians(5) + 1e-9
    # a differential drive: each step turns on the spot or drives along the heading, never sideways
    lateral = np.abs(-np.sin(P[:-1, 2]) * np.diff(P[:, 0]) + np.cos(P[:-1, 2]) * np.diff(P[:, 1]))
    assert lateral.max() < 1e-9 and not ((d > 1e-9) & (t > 1e-9)).any()
    assert res.path_length == pytest.approx(d.sum())
    room = res.drive.room
    clearance = PlacementOptions().clearance
    Q = dense(P)
    assert all(not touches(scene, room, *q, clearance) for q in Q[::1])


def test_an_unreachable_best_pose_is_never_chosen(nook):
    _, scene, res = nook
    u, b = res.best_without_drive, res.best
    # without the drive the search picks a pose in the nook west of the table: free, but shut in
    assert u is not None and u.x < -0.05 and u.y > -1.0
    assert not touches(scene, res.drive.room, u.x, u.y, u.yaw, PlacementOptions().clearance)
    assert res.drive.join(u.x, u.y, u.yaw) is None
    assert (b.x, b.y) != (u.x, u.y) and b.ers < u.ers
    # the nook's mouth (sofa corner to table corner) is narrower than the footprint: no chair gets in
    mouth = math.hypot(-0.05 - SOFA[1], -0.7 - SOFA[3])
    assert mouth < scene.wheelchair.size[1]
    for p in [b, *res.runners_up]:
        assert res.drive.join(p.x, p.y, p.yaw) is not None
        assert not (p.x < -0.05 and p.y > -1.0)


def test_the_picture_says_whether_the_best_pose_without_the_room_is_reachable(nook, monkeypatch):
    from ease_of_reach.plots import without_room_label

    _, _, res = nook
    label, reach = without_room_label(res)
    assert not reach and label.endswith(", unreachable")
    # a drive that joins it (the same base at a heading the drive prefers, say): not called unreachable
    monkeypatch.setattr(res.drive, "join", lambda *a: object())
    label, reach = without_room_label(res)
    assert reach and "unreachable" not in label and "reachable" in label


def test_distance_weight_trades_ers_for_a_shorter_drive(nook):
    _, scene, res = nook
    far = place(scene, PlacementOptions(distance_weight=0.5))
    assert far.best is not None
    assert far.path_length <= res.path_length + 1e-9 and far.best.ers <= res.best.ers + 1e-9
    with pytest.raises(ErsError, match="distance_weight"):
        place(scene, PlacementOptions(distance_weight=-1.0))


def test_a_start_pose_without_a_room_drives_round_the_table(tmp_path):
    d = load_default_scene().to_dict()
    d["grid"] = {"cells": 4, "spacing": 0.1}
    d["wheelchair"]["start"] = [2.0, 0.0, 0.0]  # behind the table
    scene = scene_from_dict(d)
    res = place(scene)
    bare = place(load_default_scene())
    assert res.best is not None and res.path is not None
    assert (res.best.base_xy == bare.best.base_xy)  # on a free floor the best pose is reachable
    assert res.path_length > 2.0  # round the table, not through it
    Q = dense(res.path)
    assert all(not touches(scene, res.drive.room, *q, PlacementOptions().clearance) for q in Q[::2])


def test_cli_writes_the_path_and_verify_passes(nook, tmp_path, capsys):
    path, _, res = nook
    out = tmp_path / "out"
    assert main(["place", str(path), "--out", str(out), "--verify"]) == 0
    d = json.loads((out / "place.json").read_text())
    assert d["path"][0] == pytest.approx(list(res.path[0])) and d["path"][-1] == pytest.approx(
        [d["best"]["x"], d["best"]["y"], d["best"]["yaw"]])
    assert d["path_length"] == pytest.approx(res.path_length) and d["best_without_drive_reachable"] is False
    assert d["verify"]["ers"] > 0  # the chosen pose's exact check
    assert (out / "placement.png").read_bytes()[:4] == b"\x89PNG"
    assert "drive:" in capsys.readouterr().out
    assert main(["report", str(out)]) == 0
    html = (out / "report.html").read_text()
    assert "path length" in html and "best without the room" in html


def test_start_in_collision_is_one_line_exit_2(tmp_path, capsys):
    path = room_scene(tmp_path, start=[-1.0, -1.4, 0.0])  # on the sofa
    assert main(["place", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and f"{path}: wheelchair.start" in err and "overlaps" in err  # the file named
    assert not (tmp_path / "out").exists()


def test_no_reachable_scoring_pose_is_exit_1_naming_the_best_unreachable(tmp_path, capsys):
    path = room_scene(tmp_path, rects=(NORTH_WALL, SOFA, BARRIER))
    out = tmp_path / "out"
    assert main(["place", str(path), "--out", str(out)]) == 1
    text = capsys.readouterr().out.strip()
    assert len(text.splitlines()) == 1 and "is not reachable" in text and "x = " in text
    d = json.loads((out / "place.json").read_text())
    assert d["feasible"] is False and d["path"] is None and d["best_without_drive"] is not None
    assert d["best_without_drive_reachable"] is False


def test_distance_weight_needs_a_start(tmp_path, capsys):
    assert main(["place", "default", "--out", str(tmp_path / "o"), "--distance-weight", "0.1"]) == 2
    assert "wheelchair.start" in capsys.readouterr().err


def test_viewer_draws_the_room_and_the_path(nook):
    import socket

    from ease_of_reach.viewer import serve

    _, scene, res = nook
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    server = serve(scene, host="127.0.0.1", port=port, block=False, exact_at_start=False)
    try:
        v = server.ers_viewer
        assert v.wait_idle(60)
        assert {"/room/walls", "/room/start", "/room/path"} <= v.node_names
        assert v.placement.path is not None and np.allclose(v.placement.path[-1], res.path[-1])
    finally:
        server.ers_viewer.close()
        server.stop()


def test_a_map_with_a_turned_origin_gives_the_same_answer(nook, tmp_path):
    """The nook's room drawn in a map frame turned by 90° (origin yaw π/2): the same lattice in the world,
    so the same pose and a path about as long (equal-cost joins may be taken in another order)."""
    _, scene, res = nook
    nx, ny = int(round(SIZE[1] / RES)), int(round(SIZE[0] / RES))  # the map's x is the world's y
    ox, oy = ORIGIN[0] + SIZE[0], ORIGIN[1]  # world = (ox - my, oy + mx)
    MX, MY = np.meshgrid((np.arange(nx) + 0.5) * RES, (np.arange(ny) + 0.5) * RES)
    X, Y = ox - MY, oy + MX
    occ = np.zeros((ny, nx), dtype=bool)
    for x0, x1, y0, y1 in (NORTH_WALL, SOFA):
        occ |= (X > x0) & (X < x1) & (Y > y0) & (Y < y1)
    write_pgm(tmp_path / "turned.pgm", np.where(occ, 0, 254)[::-1])
    (tmp_path / "turned.yaml").write_text(f"image: turned.pgm\nresolution: {RES}\norigin: [{ox}, {oy}, {math.pi / 2}]\n"
                                          "negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.25\n")
    d = scene.to_dict()
    d["room"] = {"map": str(tmp_path / "turned.yaml")}
    turned = place(scene_from_dict(d))
    b, t = res.best, turned.best
    assert t is not None and [*t.base_xy, t.yaw] == pytest.approx([*b.base_xy, b.yaw])
    assert turned.path_length == pytest.approx(res.path_length, abs=0.1)
    Q = dense(turned.path)
    assert all(not touches(scene, res.drive.room, *q, PlacementOptions().clearance) for q in Q[::3])


def test_several_targets_and_rerank_keep_the_path_to_the_final_best(nook):
    from ease_of_reach.placement import place_report

    _, scene, res = nook
    d = scene.to_dict()
    d["target"] = [d["target"], {"position": [0.3, -0.45], "weight": 0.5}]  # a second cup: the same empty map
    multi = scene_from_dict(d)
    r = place(multi)
    assert r.best is not None and np.allclose(r.path[-1], [r.best.x, r.best.y, r.best.yaw])
    rep = place_report(scene, rerank=True)
    best = rep.placement.best
    assert rep.reranked is not None and np.allclose(rep.placement.path[-1], [best.x, best.y, best.yaw])
    assert rep.to_dict()["path"][-1] == pytest.approx([best.x, best.y, best.yaw])
