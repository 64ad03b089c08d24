"""Obstacles from files: meshes and point clouds in the scene, the exact engine, the estimate and the CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh
import yaml

from ease_of_reach.cli import main
from ease_of_reach.errors import SceneError
from ease_of_reach.exact import compute_exact
from ease_of_reach.scene import load_scene, scene_from_dict
from ease_of_reach import shapes

from conftest import FAST, SEED, make_scene

TABLE = 0.75
#: One box between the cup and the base cells of GRID (m, rad).
BOX = {"shape": "box", "position": [-0.25, 0.1], "size": [0.12, 0.16, 0.2], "yaw": 0.3}
GRID = {"cells": 4, "spacing": 0.2}


def box_mesh(size=BOX["size"]) -> trimesh.Trimesh:
    """The box as a mesh, its frame at the centre of its base (the scene's convention)."""
    m = trimesh.creation.box(size)
    m.apply_translation([0.0, 0.0, size[2] / 2])
    return m


def world_box_points(n: int = 30000, seed: int = 0, noise: float = 0.0) -> np.ndarray:
    """Points sampled on BOX's surface, world frame (m)."""
    m = box_mesh()
    c, s = np.cos(BOX["yaw"]), np.sin(BOX["yaw"])
    T = np.eye(4)
    T[:2, :2] = [[c, -s], [s, c]]
    T[:3, 3] = [BOX["position"][0], BOX["position"][1], TABLE]
    m.apply_transform(T)
    pts, _ = trimesh.sample.sample_surface(m, n, seed=seed)
    return pts + np.random.default_rng(seed).normal(0.0, noise, pts.shape) if noise else pts


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("shapes")
    box_mesh().export(d / "box.stl")
    box_mesh().export(d / "box.obj")
    trimesh.PointCloud(world_box_points()).export(d / "box.ply")
    from pypcd4 import PointCloud

    PointCloud.from_xyz_points(world_box_points(5000, seed=1).astype(np.float32)).save(str(d / "box.pcd"))
    return d


def mesh_ob(files, name="box.stl", **kw):
    return {"shape": "mesh", "file": str(files / name), "position": BOX["position"], "yaw": BOX["yaw"], **kw}


# -- the scene ----------------------------------------------------------------------------------------


def test_mesh_obstacle_reads_as_its_box(files):
    for name in ("box.stl", "box.obj"):
        sc = make_scene([mesh_ob(files, name)], GRID)
        (p,) = sc.primitive_obstacles
        assert p.shape == "box"
        assert np.allclose(p.position, BOX["position"], atol=1e-6)
        assert sorted(p.size[:2]) == pytest.approx(sorted(BOX["size"][:2]), abs=1e-6)
        assert p.size[2] == pytest.approx(BOX["size"][2], abs=1e-6)
        # a yaw that turns the rectangle onto itself (mod π/2) with its sides matched
        turn = (p.yaw - BOX["yaw"]) % (np.pi / 2)
        assert min(turn, np.pi / 2 - turn) < 1e-6


def test_mesh_in_millimetres_is_scaled_and_lifted(tmp_path):
    m = box_mesh([120.0, 160.0, 200.0])
    m.apply_translation([0.0, 0.0, -100.0])  # its origin at its centre: lifted onto the table
    m.export(tmp_path / "mm.stl")
    sc = make_scene([{"shape": "mesh", "file": str(tmp_path / "mm.stl"), "position": [-0.25, 0.1], "scale": 0.001}],
                    GRID)
    g = sc.obstacles[0].geometry()
    assert g.vertices[:, 2].min() == pytest.approx(0.0) and g.height == pytest.approx(0.2)


def test_point_cloud_clusters_into_boxes(files, tmp_path):
    two = np.vstack([world_box_points(), world_box_points() + [0.0, 0.45, 0.0]])
    two = np.vstack([two, [[0.3, 0.3, TABLE]] * 50])  # points on the table top are the table's
    trimesh.PointCloud(two).export(tmp_path / "two.ply")
    sc = make_scene([{"shape": "points", "file": str(tmp_path / "two.ply")}], GRID)
    prims = sc.primitive_obstacles
    assert len(prims) == 2
    for p in prims:
        assert p.size[2] == pytest.approx(BOX["size"][2], abs=0.01)
        assert sorted(p.size[:2]) == pytest.approx(sorted(BOX["size"][:2]), abs=0.01)
    assert sorted(p.position[1] for p in prims) == pytest.approx([0.1, 0.55], abs=0.01)


def _cubes_held(centres: np.ndarray, resolution: float, shapes_, pad: float) -> np.ndarray:
    """(k,) whether each voxel cube (centres (k, 3), m) lies, all eight corners, in one of the standing
    boxes and cylinders ``shapes_`` grown by ``pad`` m (their sides, radius and top)."""
    corners = centres[:, None, :] + 0.5 * resolution * np.array(
        [[a, b, c] for a in (-1, 1) for b in (-1, 1) for c in (-1, 1)])[None]  # (k, 8, 3)
    held = np.zeros(len(centres), dtype=bool)
    for o in shapes_:
        d = corners[:, :, :2] - np.asarray(o.position)
        if o.shape == "cylinder":
            inside = np.hypot(d[..., 0], d[..., 1]) <= o.radius + pad + 1e-9
            top = o.height
        else:
            c, s = np.cos(o.yaw), np.sin(o.yaw)
            u, v = d @ [c, s], d @ [-s, c]
            inside = (np.abs(u) <= o.size[0] / 2 + pad + 1e-9) & (np.abs(v) <= o.size[1] / 2 + pad + 1e-9)
            top = o.size[2]
        held |= (inside & (corners[:, :, 2] <= TABLE + top + pad + 1e-9)).all(axis=1)
    return held


@pytest.mark.parametrize("resolution", [0.01, 0.03])
def test_estimate_shapes_of_a_cloud_hold_the_engine_voxels(files, tmp_path, resolution):
    """The shapes the estimates read for a cloud, padded as they pad a box or a cylinder, hold every voxel
    the exact engine builds of it: the box around the points alone left the voxels' last centimetre out (a
    base 6 cm from a cloud estimated 0.80, every direction in collision for the engine)."""
    turned = world_box_points(4000, seed=2)  # the box turned by 0.3 rad: its sides off the voxel axes
    trimesh.PointCloud(turned).export(tmp_path / "c.ply")
    sc = make_scene([{"shape": "points", "file": str(tmp_path / "c.ply"), "resolution": resolution}], GRID)
    ob = sc.obstacles[0]
    padding = 0.01
    centres = ob.geometry(TABLE).voxel_centres(padding)
    est = ob.estimate_primitives(TABLE)
    assert _cubes_held(centres, resolution, est, padding).all()
    plain = ob.primitives(TABLE)  # the points' own box: what the footprint and plots read
    assert not _cubes_held(centres, resolution, plain, padding).all(), "the test must tell them apart"
    assert sc.for_estimate().obstacles == est and sc.body_obstacles() == est


def test_estimate_shapes_of_a_downsampled_cloud_hold_its_voxels(files, tmp_path, monkeypatch):
    """A cloud of more points than :data:`~ease_of_reach.shapes.MAX_POINTS` is kept as its voxel centres, each
    a file's point up to half a voxel diagonal away (``spread``): the shapes the estimates read still hold
    the engine's voxels, which are grown by that spread too."""
    monkeypatch.setattr(shapes, "MAX_POINTS", 1000)
    trimesh.PointCloud(world_box_points(6000, seed=5)).export(tmp_path / "d.ply")
    shapes._points_geometry.cache_clear()
    try:
        with pytest.warns(UserWarning, match="downsampled"):
            sc = make_scene([{"shape": "points", "file": str(tmp_path / "d.ply"), "resolution": 0.02}], GRID)
            geo = sc.obstacles[0].geometry(TABLE)
        assert geo.spread > 0
        est = sc.obstacles[0].estimate_primitives(TABLE, sc.targets)
        assert _cubes_held(geo.voxel_centres(0.01), geo.resolution, est, 0.01).all()
    finally:
        shapes._points_geometry.cache_clear()


def test_estimate_reads_two_objects_of_one_cluster_apart(files, tmp_path):
    """A tall box and a low round one 1 cm apart are one cluster; the estimates read them as a box and a
    cylinder (each holding its voxels), not as one box as high as the taller over both."""
    rng = np.random.default_rng(3)
    tall = rng.uniform([-0.30, 0.05, 0.0], [-0.20, 0.15, 0.30], (6000, 3))
    ang, rad = rng.uniform(0, 2 * np.pi, 6000), 0.06 * np.sqrt(rng.uniform(0, 1, 6000))
    low = np.column_stack([-0.13 + rad * np.cos(ang), 0.10 + rad * np.sin(ang), rng.uniform(0, 0.08, 6000)])
    pts = np.vstack([tall, low]) + [0.0, 0.0, TABLE]
    trimesh.PointCloud(pts).export(tmp_path / "two.ply")
    sc = make_scene([{"shape": "points", "file": str(tmp_path / "two.ply")}], GRID)
    ob = sc.obstacles[0]
    geo = ob.geometry(TABLE)
    assert len(geo.clusters) == 1
    est = ob.estimate_primitives(TABLE)
    assert _cubes_held(geo.voxel_centres(0.01), geo.resolution, est, 0.01).all()
    assert len(est) == 2
    tops = sorted(o.size[2] if o.shape == "box" else o.height for o in est)
    assert tops[0] < 0.12 and tops[1] > 0.30  # the low one keeps its own height


def test_estimate_keeps_a_cloud_off_the_target(files, tmp_path, monkeypatch):
    """Two thin walls round the cup's corner, one cluster: where every reading would cover the cup (the
    cuts turned off here), the columns are cut until none does, every voxel still held (one box over the
    cup made every grasp lost)."""
    monkeypatch.setattr(shapes, "CLOUD_BOXES", 1)
    rng = np.random.default_rng(4)
    a = rng.uniform([-0.15, 0.07, 0.0], [0.15, 0.09, 0.25], (5000, 3))  # along x, beside the cup
    b = rng.uniform([0.07, -0.15, 0.0], [0.09, 0.09, 0.25], (5000, 3))  # along y: the corner at (0.08, 0.08)
    trimesh.PointCloud(np.vstack([a, b]) + [0.0, 0.0, TABLE]).export(tmp_path / "l.ply")
    sc = make_scene([{"shape": "points", "file": str(tmp_path / "l.ply")}], GRID)
    ob, cup = sc.obstacles[0], sc.target
    geo = ob.geometry(TABLE)
    disc = ((*cup.position, cup.footprint_radius),)
    assert len(geo.clusters) == 1
    assert shapes._covers(ob.geometry(TABLE).estimate_proxies(), disc), "the test must need the keep-out"
    kept = ob.estimate_primitives(TABLE, sc.targets)
    assert _cubes_held(geo.voxel_centres(0.01), geo.resolution, kept, 0.01).all()
    assert not shapes._covers([o.model_dump() for o in kept], disc)
    assert sc.for_estimate().obstacles == kept


def test_pcd_and_ply_read_the_same_cloud(files):
    pts = shapes.read_points(files / "box.pcd")
    assert pts.shape == (5000, 3)
    assert np.allclose(pts, world_box_points(5000, seed=1), atol=1e-6)  # float32 in the file


def test_relative_files_are_found_from_the_scene_folder(files, tmp_path):
    d = make_scene(grid=GRID).to_dict()
    d["obstacles"] = [{**mesh_ob(files), "file": "box.stl"}]
    (files / "scene.yaml").write_text(yaml.safe_dump(d))
    sc = load_scene(files / "scene.yaml")
    assert sc.obstacles[0].file == str((files / "box.stl").resolve())


# -- the exact engine: the same box as a box, a mesh and a cloud ----------------------------------------


@pytest.fixture(scope="module")
def three_maps(files, cache_root):
    out = {}
    for name, ob in [("box", BOX), ("mesh", mesh_ob(files)), ("points", {"shape": "points", "file": str(files / "box.ply")})]:
        out[name] = compute_exact(make_scene([ob], GRID), FAST, seed=SEED, workers=1, cache_dir=cache_root)
    out["empty"] = compute_exact(make_scene([], GRID), FAST, seed=SEED, workers=1, cache_dir=cache_root)
    return out


def test_box_as_mesh_gives_the_box_map(three_maps):
    box, mesh, empty = three_maps["box"].map.cdgt, three_maps["mesh"].map.cdgt, three_maps["empty"].map.cdgt
    assert (box < empty).any(), "the box must block something for the test to mean anything"
    assert np.array_equal(mesh, box)


def test_box_as_points_is_never_above_and_close(three_maps):
    box, pts = three_maps["box"].map.cdgt, three_maps["points"].map.cdgt
    assert (pts <= box).all()
    # the cloud's voxels (1 cm) reach at most a voxel diagonal (1.7 cm) beyond the padded box. (A box
    # whose padded corner the open fingers skim by a few mm at the cup loses those directions at every
    # base: docs/SCENES.md.)
    assert box.sum() - pts.sum() <= 0.05 * box.sum()


def test_sphere_tests_never_miss_a_collision(files):
    """The swept-sphere pre-test of a mesh's hull and a cloud's voxels is conservative against coal."""
    from ease_of_reach.arm.collision import CollisionChecker, env_objects
    from ease_of_reach.arm.spheres import SphereCover, SphereScene
    from ease_of_reach.exact.evaluator import shared_arm

    near = {"position": [-0.25, -0.05]}  # 0.3 m from the arm base at (-0.3, -0.35)
    sc = make_scene([{**mesh_ob(files), **near}], GRID)
    shift = np.array(near["position"]) - BOX["position"]
    trimesh.PointCloud(world_box_points() + [*shift, 0.0]).export(files / "near.ply")
    sc2 = make_scene([{"shape": "points", "file": str(files / "near.ply")}], GRID)
    arm = shared_arm(None)
    cover = SphereCover.from_arm(arm)
    rng = np.random.default_rng(3)
    q = rng.uniform(arm.lower, arm.upper, size=(300, len(arm.lower)))
    for s in (sc, sc2):
        objs = [o for o in env_objects(s, 0.01) if o.kind == "obstacle"]
        chk = CollisionChecker(arm, objs, self_collision=False)
        base = np.array([-0.3, -0.35, TABLE])
        chk.set_base(base)
        ss = SphereScene.from_objects(objs, chk.world_T_base, cover.joint)
        maybe = ss.maybe_hit(cover.centres(q), cover.radius, cover)
        hits = np.array([chk.in_collision(qi) for qi in q])
        assert hits.any() and (~maybe).any(), "the sample must have both cases"
        assert not (hits & ~maybe).any()
        boxes = ss.aabbs()
        assert boxes.shape == (1, 2, 3) and (boxes[0, 1] > boxes[0, 0]).all()


# -- the estimate ----------------------------------------------------------------------------------------


def test_estimate_reads_a_mesh_as_its_box(files):
    from ease_of_reach.estimate import load_model

    model = load_model()
    mesh_scene = make_scene([mesh_ob(files)], {"cells": 20, "spacing": 0.1})
    box_scene = make_scene([mesh_scene.primitive_obstacles[0].model_dump()], {"cells": 20, "spacing": 0.1})
    x, y = mesh_scene.grid_xy()
    p = np.column_stack([a.ravel() for a in np.meshgrid(x, y)])
    e_mesh, e_box = model.ers_at(mesh_scene, p), model.ers_at(box_scene, p)
    # the same, but where the arm's base link would stand in the box: the box's rule (a mesh's box
    # contains more than the mesh, so the rule is for boxes and cylinders only)
    from ease_of_reach.blocking.footprint import base_regions, blocked

    inside = blocked(base_regions(box_scene, model.provenance_["arm"]["base_ring"], 0.01), p)
    assert np.allclose(e_mesh[~inside], e_box[~inside], atol=1e-12)
    assert (e_box[inside] == 0).all() and (e_mesh[inside] >= 0).all()
    assert (e_box < model.ers_at(make_scene([], {"cells": 20, "spacing": 0.1}), p) - 1e-9).any()


def test_a_meshs_towers_hold_its_hull_with_less_to_spare(files, tmp_path):
    """The per-direction estimate reads a mesh as its hull's towers (shapes.hull_towers): every point of the
    hull lies in some tower (a conservative reading, as the bounding box), a cone's towers (cylinders)
    and a wedge's (boxes) hold far less than their boxes, and a prism's is its bounding box alone."""
    from scipy.spatial import Delaunay

    from pathlib import Path

    meshes = Path(__file__).resolve().parents[1] / "benchmarks" / "scenes" / "heldout" / "meshes"

    def height(t):
        return t.size[2] if t.shape == "box" else t.height

    def volume(t):
        return t.size[0] * t.size[1] * t.size[2]

    def inside(t, W):
        dx, dy = W[:, 0] - t.position[0], W[:, 1] - t.position[1]
        if t.shape == "cylinder":
            flat = np.hypot(dx, dy) <= t.radius + 1e-12
        else:
            ct, st = np.cos(t.yaw), np.sin(t.yaw)
            flat = (np.abs(ct * dx + st * dy) <= t.size[0] / 2 + 1e-12) & (np.abs(-st * dx + ct * dy) <= t.size[1] / 2 + 1e-12)
        return flat & (W[:, 2] <= height(t) + 1e-12)

    rng = np.random.default_rng(5)
    for name, kind, ratio in (("cone.stl", "cylinder", 0.5), ("wedge.stl", "box", 0.8)):
        ob = {"shape": "mesh", "file": str(meshes / name), "position": BOX["position"], "yaw": 0.4}
        sc = make_scene([ob], GRID)
        towers = sc.obstacles[0].towers()
        (box,) = sc.primitive_obstacles
        assert len(towers) == shapes.TOWER_SLABS and all(t.shape == kind for t in towers)
        assert sc.for_estimate().obstacles == towers and sc.for_estimate(towers=False).obstacles == (box,)
        hull = sc.obstacles[0].geometry().hull
        assert max(height(t) for t in towers) == pytest.approx(box.size[2])
        c, s = np.cos(0.4), np.sin(0.4)
        P = rng.uniform(hull.min(axis=0), hull.max(axis=0), (40000, 3))
        P = P[Delaunay(hull).find_simplex(P) >= 0]  # inside the hull, in its own frame
        W = np.column_stack([BOX["position"][0] + c * P[:, 0] - s * P[:, 1],
                             BOX["position"][1] + s * P[:, 0] + c * P[:, 1], P[:, 2]])
        held = np.zeros(len(W), dtype=bool)
        for t in towers:
            held |= inside(t, W)
        assert len(W) > 1000 and held.all()
        # their union's volume (sampled about the mesh) against the bounding box's
        Q = rng.uniform([-0.3, -0.3, 0.0], [0.3, 0.3, box.size[2]], (200000, 3)) + [*BOX["position"], 0.0]
        union = np.zeros(len(Q), dtype=bool)
        for t in towers:
            union |= inside(t, Q)
        assert union.mean() * 0.36 * box.size[2] < ratio * volume(box)
    prism = make_scene([mesh_ob(files)], GRID)
    (t,) = prism.obstacles[0].towers()
    (b,) = prism.primitive_obstacles
    assert t.shape == "box" and t.size == pytest.approx(b.size, abs=1e-9) and t.position == pytest.approx(b.position, abs=1e-9)
    rng = np.random.default_rng(1)
    for _ in range(100):  # the smallest circle holds every point it is made of
        xy = rng.normal(size=(int(rng.integers(3, 40)), 2))
        centre, r = shapes.enclosing_circle(xy)
        assert (np.hypot(*(xy - centre).T) <= r).all()


# -- bad input --------------------------------------------------------------------------------------------


def _error(files, ob) -> str:
    with pytest.raises(SceneError) as e:
        make_scene([ob], GRID)
    msg = str(e.value)
    assert "\n" not in msg
    return msg


def test_bad_mesh_files_are_one_line_errors(files, tmp_path):
    assert "obstacles[0].file: no such file" in _error(files, mesh_ob(files, "missing.stl"))
    (tmp_path / "garbage.stl").write_text("solid nothing here\n")
    assert "obstacles[0].file" in _error(files, {**mesh_ob(files), "file": str(tmp_path / "garbage.stl")})
    (tmp_path / "empty.stl").write_bytes(b"")
    assert "the file is empty" in _error(files, {**mesh_ob(files), "file": str(tmp_path / "empty.stl")})
    # a sound file at a wrong scale names the scale, and says how large the mesh came out
    huge = _error(files, mesh_ob(files, scale=1000))
    assert "obstacles[0].scale:" in huge and "200 m across" in huge
    tiny = _error(files, mesh_ob(files, scale=1e-4))
    assert "obstacles[0].scale:" in tiny and "2e-05 m across" in tiny
    flat = trimesh.Trimesh(vertices=[[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0], [0.1, 0.1, 0]], faces=[[0, 1, 2], [1, 3, 2]])
    flat.export(tmp_path / "flat.stl")
    assert "flat" in _error(files, {**mesh_ob(files), "file": str(tmp_path / "flat.stl")})
    # three triangles on one edge: not manifold
    nm = trimesh.Trimesh(vertices=[[0, 0, 0], [0, 0, 0.1], [0.1, 0, 0], [0, 0.1, 0], [-0.1, -0.1, 0]],
                         faces=[[0, 1, 2], [0, 1, 3], [0, 1, 4]], process=False)
    nm.export(tmp_path / "nm.ply")
    assert "not manifold" in _error(files, {**mesh_ob(files), "file": str(tmp_path / "nm.ply")})
    assert "obstacles[0].scale" in _error(files, mesh_ob(files, scale=0))


def test_bad_point_files_are_one_line_errors(files, tmp_path, monkeypatch):
    pts_ob = lambda f, **kw: {"shape": "points", "file": str(f), **kw}  # noqa: E731
    assert "obstacles[0].file: no such file" in _error(files, pts_ob(tmp_path / "none.ply"))
    (tmp_path / "scan.xyz").write_text("0 0 0\n")
    assert ".ply or .pcd" in _error(files, pts_ob(tmp_path / "scan.xyz"))
    table_only = np.column_stack([np.random.default_rng(0).uniform(-1, 1, (500, 2)), np.full(500, TABLE)])
    trimesh.PointCloud(table_only).export(tmp_path / "table.ply")
    assert "no point above the table top" in _error(files, pts_ob(tmp_path / "table.ply"))
    wall = np.column_stack([np.full(500, -0.3), np.random.default_rng(0).uniform(-0.3, 0.3, 500),
                            np.random.default_rng(1).uniform(TABLE + 0.02, TABLE + 0.3, 500)])
    trimesh.PointCloud(wall).export(tmp_path / "wall.ply")
    assert "on one plane" in _error(files, pts_ob(tmp_path / "wall.ply"))
    rng = np.random.default_rng(2)
    cup = np.column_stack([rng.uniform(-0.05, 0.05, (2000, 2)), rng.uniform(TABLE + 0.01, TABLE + 0.2, 2000)])
    trimesh.PointCloud(cup).export(tmp_path / "cup.ply")
    assert "inside the target" in _error(files, pts_ob(tmp_path / "cup.ply"))
    assert "obstacles[0].resolution" in _error(files, pts_ob(files / "box.ply", resolution=0.0005))
    monkeypatch.setattr(shapes, "MAX_FILE_BYTES", 1000)
    assert "at most" in _error(files, pts_ob(files / "box.ply"))


def test_large_cloud_is_downsampled_with_a_warning(files, monkeypatch):
    monkeypatch.setattr(shapes, "MAX_POINTS", 1000)
    shapes._points_geometry.cache_clear()
    with pytest.warns(UserWarning, match="downsampled"):
        g = shapes.points_geometry(files / "box.ply", 0.01, TABLE)
    shapes._points_geometry.cache_clear()
    assert len(g.points) == len(g.keys) < 30000


def test_cli_bad_mesh_exit_2_no_traceback_nothing_written(files, tmp_path, capsys):
    d = make_scene(grid=GRID).to_dict()
    d["obstacles"] = [mesh_ob(files, "missing.stl")]
    (tmp_path / "s.json").write_text(json.dumps(d))
    out = tmp_path / "out"
    assert main(["estimate", str(tmp_path / "s.json"), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "obstacles[0].file: no such file" in err and "Traceback" not in err
    assert not out.exists()


def test_cli_estimate_and_place_with_a_mesh_and_a_cloud(files, tmp_path):
    d = make_scene(grid={"cells": 20, "spacing": 0.1}).to_dict()
    d["obstacles"] = [mesh_ob(files), {"shape": "points", "file": str(files / "box.ply")}]
    d["obstacles"][1] = {"shape": "points", "file": str(files / "box.ply")}
    d["obstacles"][0] = {**mesh_ob(files), "position": [0.25, 0.2]}
    (tmp_path / "s.yaml").write_text(yaml.safe_dump(d))
    assert main(["estimate", str(tmp_path / "s.yaml"), "--out", str(tmp_path / "est")]) == 0
    assert (tmp_path / "est" / "map.json").exists() and (tmp_path / "est" / "heatmap.png").exists()
    assert main(["place", str(tmp_path / "s.yaml"), "--out", str(tmp_path / "pl")]) == 0
    place = json.loads((tmp_path / "pl" / "place.json").read_text())
    assert place["scene"]["obstacles"][0]["shape"] == "mesh"


def test_viewer_draws_a_mesh_and_a_cloud_and_drags_the_mesh(files):
    import socket

    from ease_of_reach.viewer import serve

    d = make_scene(grid={"cells": 20, "spacing": 0.1}).to_dict()
    d["obstacles"] = [{**mesh_ob(files), "position": [0.25, 0.2]}, {"shape": "points", "file": str(files / "box.ply")}]
    scene = scene_from_dict(d)
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    server = serve(scene, host="127.0.0.1", port=port, block=False, exact_at_start=False)
    try:
        v = server.ers_viewer
        assert {"/obstacles/0", "/obstacles/1", "/gizmo/0"} <= v.node_names
        assert "/gizmo/1" not in v.node_names  # a scan stays where the camera saw it
        assert v.gizmos[1] is None and v.obstacle_gui[1] == {}
        assert v.set_obstacle(0, position=[0.3, 0.3], yaw=0.5)
        assert v.wait_idle(20)
        assert tuple(v.scene.obstacles[0].position) == (0.3, 0.3) and v.scene.obstacles[0].yaw == 0.5
        assert v.obstacle_gui[0]["yaw"].value == pytest.approx(0.5)
        assert not v.set_obstacle(0, position=[0.0, 0.0])  # onto the cup: rejected
        assert v.wait_idle(20)
    finally:
        server.ers_viewer.close()
        server.stop()


def test_cli_exact_and_evaluate_with_a_mesh(files, tmp_path, cache_root, monkeypatch):
    monkeypatch.setenv("ERS_CACHE_DIR", str(cache_root))  # evaluate's empty map: never in ~/.cache
    d = make_scene(grid=GRID).to_dict()
    d["obstacles"] = [mesh_ob(files)]
    (tmp_path / "s.yaml").write_text(yaml.safe_dump(d))
    common = ["--workers", "1", "--seed", str(SEED), "--planning-time", "1.0", "--cache-dir", str(cache_root),
              "--no-progress"]
    assert main(["exact", str(tmp_path / "s.yaml"), "--out", str(tmp_path / "ex"), *common]) == 0
    m = json.loads((tmp_path / "ex" / "map.json").read_text())
    assert m["scene"]["obstacles"][0]["shape"] == "mesh"
    assert main(["evaluate", str(tmp_path / "s.yaml"), "--out", str(tmp_path / "ev"), "--workers", "1",
                 "--no-progress"]) == 0
    (row,) = json.loads((tmp_path / "ev" / "summary.json").read_text())["scenes"]
    assert row["obstacles"] == 1 and 0.0 <= row["are"] <= 1.0
    assert (tmp_path / "ev" / "s" / "figure6.png").exists()


def test_cli_downsample_warning_is_one_line(files, tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(shapes, "MAX_POINTS", 1000)
    shapes._points_geometry.cache_clear()
    d = make_scene(grid={"cells": 20, "spacing": 0.1}).to_dict()
    d["obstacles"] = [{"shape": "points", "file": str(files / "box.ply")}]
    (tmp_path / "s.yaml").write_text(yaml.safe_dump(d))
    try:
        assert main(["estimate", str(tmp_path / "s.yaml"), "--out", str(tmp_path / "est")]) == 0
    finally:
        shapes._points_geometry.cache_clear()
    warnings = [line for line in capsys.readouterr().err.splitlines() if "downsampled" in line]
    assert len(warnings) == 1 and warnings[0].startswith("ers: warning: ") and "box.ply" in warnings[0]


def test_concave_mesh_decomposed_follows_it_and_is_cached(tmp_path, monkeypatch, cache_root):
    """An L-shaped block: its hull fills the corner, CoACD's pieces follow it; the pieces are kept on
    disk and read back without CoACD."""
    from ease_of_reach.arm.collision import env_objects

    monkeypatch.setenv("ERS_CACHE_DIR", str(tmp_path / "cache"))
    xy = np.array([[-0.15, -0.15], [0.15, -0.15], [0.15, -0.07], [-0.07, -0.07], [-0.07, 0.15], [-0.15, 0.15]])
    V = np.vstack([np.column_stack([xy, np.zeros(6)]), np.column_stack([xy, np.full(6, 0.15)])])
    cap = [(0, 1, 2), (0, 2, 3), (0, 3, 5), (3, 4, 5)]  # the L, counter-clockwise
    F = [tuple(reversed(t)) for t in cap] + [tuple(i + 6 for i in t) for t in cap]
    for i in range(6):
        j = (i + 1) % 6
        F += [(i, j, j + 6), (i, j + 6, i + 6)]
    L = trimesh.Trimesh(V, F, process=True)
    assert L.is_watertight and L.volume > 0
    L.export(tmp_path / "L.stl")
    ob = {"shape": "mesh", "file": str(tmp_path / "L.stl"), "position": [-0.35, 0.25]}
    hull = env_objects(make_scene([ob], GRID), 0.01)
    pieces = env_objects(make_scene([{**ob, "collision": "decomposed"}], GRID), 0.01)
    n_hull = sum(o.kind == "obstacle" for o in hull)
    n_pieces = sum(o.kind == "obstacle" for o in pieces)
    assert n_hull == 1 and n_pieces >= 2
    # the corner the hull fills and the pieces leave free: the L's inner corner region
    corner = np.array([-0.35 + 0.01, 0.25 + 0.01, TABLE + 0.07])  # inside the hull, 8 cm from both inner faces
    def inside(objs):
        for o in objs:
            if o.kind != "obstacle":
                continue
            x = o.world_T_obj.inverse().act(corner)
            if np.all(o.planes[:, :3] @ x + o.planes[:, 3] <= 0):
                return True
        return False
    assert inside(hull) and not inside(pieces)
    assert list((tmp_path / "cache").glob("mesh-*.npz"))
    shapes._decomposed.cache_clear()
    import coacd

    monkeypatch.setattr(coacd, "run_coacd", lambda *a, **k: (_ for _ in ()).throw(AssertionError("not cached")))
    again = env_objects(make_scene([{**ob, "collision": "decomposed"}], GRID), 0.01)
    assert sum(o.kind == "obstacle" for o in again) == n_pieces


def test_a_changed_file_is_not_taken_for_the_old_one(files, tmp_path):
    """evaluate's reuse of exact.json and the workers' evaluators are keyed by the files' bytes too."""
    import os

    from ease_of_reach.exact.engine import cell_work
    from ease_of_reach.exact import ExactOptions

    path = tmp_path / "m.stl"
    box_mesh().export(path)
    sc = make_scene([{**mesh_ob(files), "file": str(path)}], GRID)
    h1, t1 = sc.file_hashes(), cell_work(sc, ExactOptions()).token()
    box_mesh([0.1, 0.1, 0.3]).export(path)
    os.utime(path, ns=(os.stat(path).st_mtime_ns + 10**9,) * 2)
    sc2 = make_scene([{**mesh_ob(files), "file": str(path)}], GRID)
    assert sc2.to_dict() == sc.to_dict()  # the same fields ...
    assert sc2.file_hashes() != h1 and cell_work(sc2, ExactOptions()).token() != t1  # ... not the same scene


# -- the voxels' arithmetic ------------------------------------------------------------------------


def test_unique_rows_is_numpys_unique_along_rows():
    rng = np.random.default_rng(3)
    for n, d, r in [(1, 3, 5), (50, 3, 2), (4000, 3, 40), (3000, 2, 1000), (200, 1, 7), (500, 4, 3)]:
        x = rng.integers(-r, r, (n, d))
        want, want_inv = np.unique(x, axis=0, return_inverse=True)
        got, got_inv = shapes.unique_rows(x, return_inverse=True)
        assert got.dtype == np.int64 and np.array_equal(got, want) and np.array_equal(got_inv, want_inv.reshape(-1))
        assert np.array_equal(shapes.unique_rows(x), want)
    huge = np.array([[2**62, 0], [-(2**62), 1], [2**62, 0]])  # a span beyond one int64: NumPy's own
    assert np.array_equal(shapes.unique_rows(huge), np.unique(huge, axis=0))


def _inflate_point_by_point(points, resolution, padding):
    """Every point against every cube within ceil(padding / resolution) voxels of its own: the definition."""
    k = int(np.ceil(padding / resolution - 1e-9))
    r = np.arange(-k, k + 1)
    offs = np.stack(np.meshgrid(r, r, r, indexing="ij"), axis=-1).reshape(-1, 3)
    cand = np.floor(points / resolution).astype(np.int64)[:, None, :] + offs[None, :, :]
    lo = cand * resolution
    gap = np.maximum(np.maximum(lo - points[:, None, :], points[:, None, :] - (lo + resolution)), 0.0)
    return np.unique(cand[(gap * gap).sum(axis=2) <= padding * padding], axis=0)


def test_inflate_keeps_exactly_the_voxels_within_the_padding_of_a_point():
    rng = np.random.default_rng(4)
    clouds = [rng.uniform(-0.1, 0.1, (800, 3)), (rng.integers(-8, 8, (300, 3)) + 0.5) * 0.01,  # voxel centres
              rng.integers(-8, 8, (300, 3)) * 0.01]  # voxel corners: on the cubes' faces
    for pts in clouds:
        for res, pad in [(0.01, 0.01), (0.01, 0.02), (0.01, 0.0123), (0.01, 0.005 * np.sqrt(3)), (0.02, 0.01),
                         (0.005, 0.013)]:
            got = shapes.inflate(pts, shapes.voxel_keys(pts, res), res, pad)
            assert np.array_equal(got, _inflate_point_by_point(pts, res, pad)), (res, pad)


def test_binary_ply_read_directly_as_trimesh_reads_it(tmp_path):
    rng = np.random.default_rng(5)
    pts = rng.normal(size=(700, 3))
    trimesh.PointCloud(pts).export(tmp_path / "cloud.ply")
    trimesh.PointCloud(pts, colors=rng.integers(0, 255, (700, 4)).astype(np.uint8)).export(tmp_path / "colours.ply")
    trimesh.creation.icosphere().export(tmp_path / "mesh.ply")  # vertices, then faces
    v = np.zeros(300, dtype=[("i", ">f4"), ("x", ">f8"), ("y", ">f8"), ("z", ">f8"), ("ring", ">u2")])
    v["x"], v["y"], v["z"] = rng.normal(size=(3, 300))
    (tmp_path / "big.ply").write_bytes(b"ply\nformat binary_big_endian 1.0\nelement vertex 300\nproperty float i\n"
                                       b"property double x\nproperty double y\nproperty double z\n"
                                       b"property ushort ring\nend_header\n" + v.tobytes())
    for name in ("cloud", "colours", "mesh", "big"):
        path = tmp_path / f"{name}.ply"
        assert shapes._binary_ply_vertices(str(path)) is not None, name  # the direct reader took it
        want = np.asarray(trimesh.load(path, process=False).vertices, dtype=float)
        assert np.array_equal(shapes.read_points(path), want), name
    trimesh.PointCloud(pts).export(tmp_path / "ascii.ply", encoding="ascii")  # trimesh reads the rest
    assert shapes._binary_ply_vertices(str(tmp_path / "ascii.ply")) is None
    assert np.allclose(shapes.read_points(tmp_path / "ascii.ply"), pts)
    shapes.write_ply_points(tmp_path / "ours.ply", pts)  # trimesh's layout, float32
    assert np.array_equal(shapes.read_points(tmp_path / "ours.ply"), pts.astype(np.float32).astype(float))
    assert np.array_equal(np.asarray(trimesh.load(tmp_path / "ours.ply").vertices), pts.astype(np.float32))
    (tmp_path / "cut.ply").write_bytes((tmp_path / "cloud.ply").read_bytes()[:-10])
    with pytest.raises(shapes.ShapeFileError, match="cannot read .*cut.ply as a PLY file"):
        shapes.read_points(tmp_path / "cut.ply")


def test_oriented_rectangle_is_trimeshs():
    rng = np.random.default_rng(6)
    for t in range(60):
        n = int(rng.integers(3, 1500))
        xy = ((rng.integers(0, 20, (n, 2)) + 0.5) * 0.01 if t % 3 == 0 else  # voxel centres: equal areas
              rng.normal(size=(n, 2)) * rng.uniform(0.01, 1, 2) + rng.uniform(-1, 1, 2))
        if np.ptp(xy, axis=0).min() < 1e-9:
            continue
        T, extents = trimesh.bounds.oriented_bounds_2D(xy)
        mine_T, mine_extents = shapes._oriented_bounds_2d(xy)
        assert np.array_equal(mine_T, T) and np.array_equal(mine_extents, extents)


def test_the_hands_sweep_reads_a_mesh_as_its_inflated_hull(files):
    """The hand's sweep (``hand_blocked``) of a mesh reads its hull inflated by the padding, as the
    exact engine checks it: a box mesh meets exactly the sweeps its box meets; a cone and a wedge
    near the cup meet no sweep their towers leave clear, and at some place fewer than the towers."""
    from pathlib import Path

    from ease_of_reach.blocking.hand import hand_blocked

    meshes = Path(__file__).resolve().parents[1] / "benchmarks" / "scenes" / "heldout" / "meshes"
    fewer = 0
    for x, y, yaw in ((-0.17, 0.05, 0.3), (0.0, -0.18, 1.0), (0.16, 0.08, 2.0), (-0.12, -0.14, 0.6)):
        box = {**BOX, "position": [x, y], "yaw": yaw}
        H = hand_blocked(make_scene([box], GRID), 0.01)
        np.testing.assert_array_equal(hand_blocked(make_scene([{**mesh_ob(files), "position": [x, y], "yaw": yaw}],
                                                              GRID), 0.01), H)
        for name in ("cone.stl", "wedge.stl"):
            sc = make_scene([{"shape": "mesh", "file": str(meshes / name), "position": [x, y], "yaw": yaw}], GRID)
            hull = hand_blocked(sc, 0.01)[0]
            towers = hand_blocked(sc, 0.01, obstacles=sc.for_estimate().obstacles).any(axis=0)
            assert not (hull & ~towers).any()
            fewer += int((towers & ~hull).any())
    assert H.any() and fewer >= 1
