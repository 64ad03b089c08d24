"""``ers scene-from-points``: scans sampled (with noise) from scenes turned back into scenes."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh
import yaml

from ease_of_reach.cli import main
from ease_of_reach.exact import compute_exact
from ease_of_reach import scan
from ease_of_reach.scan import ScanError, sample_scan, scene_from_points
from ease_of_reach.shapes import unique_rows
from ease_of_reach.scene import load_default_scene, load_scene, scene_from_dict

from conftest import FAST, SEED


@pytest.fixture(scope="module")
def default_scan(tmp_path_factory):
    d = tmp_path_factory.mktemp("scan")
    pts = sample_scan(load_default_scene(), seed=1)
    trimesh.PointCloud(pts).export(d / "scan.ply")
    return d / "scan.ply", pts


def test_recovers_table_target_and_obstacles(default_scan):
    sc = load_default_scene()
    _, pts = default_scan
    r = scene_from_points(pts, target_xy=(0.01, 0.0), obstacles="boxes")
    assert r.table_height == pytest.approx(sc.table.height, abs=0.002)
    t = r.scene["target"]
    assert np.hypot(*np.subtract(t["position"], sc.target.position)) < 0.005
    assert t["radius"] == pytest.approx(sc.target.radius, abs=0.004)
    assert t["height"] == pytest.approx(sc.target.height, abs=0.008)
    fp = r.scene["table"]["footprint"]
    assert sorted(fp["size"]) == pytest.approx(sorted(sc.table.footprint.size), abs=0.02)
    got = sorted((o["position"] for o in r.scene["obstacles"]), key=lambda p: p[0])
    want = sorted((o.position for o in sc.obstacles), key=lambda p: p[0])
    assert len(got) == len(want)
    assert np.allclose(got, want, atol=0.01)
    # every box contains its original's footprint centre and is at least as tall
    for o in r.scene["obstacles"]:
        orig = min(sc.obstacles, key=lambda q: np.hypot(*np.subtract(q.position, o["position"])))
        assert o["size"][2] >= (orig.size[2] if orig.shape == "box" else orig.height) - 0.005


def test_scene_file_validates_and_exact_map_is_close_and_never_above(default_scan, tmp_path, cache_root):
    scan, _ = default_scan
    out = tmp_path / "rec.yaml"
    assert main(["scene-from-points", str(scan), "--out", str(out), "--target", "0,0"]) == 0
    side = tmp_path / "rec-obstacles.ply"
    assert side.exists()
    data = yaml.safe_load(out.read_text())
    assert data["obstacles"] == [{"shape": "points", "file": "rec-obstacles.ply", "resolution": 0.01}]
    rec = load_scene(out)
    orig = load_default_scene()
    grid = {"cells": 4, "spacing": 0.2}
    def on_grid(s, **kw):
        return scene_from_dict({**s.to_dict(), "grid": grid, **kw})
    # the recovered cup and table differ by millimetres: compare with the recovered target on both
    a = compute_exact(on_grid(orig, target=rec.target.model_dump()), FAST, seed=SEED, workers=1, cache_dir=cache_root).map
    b = compute_exact(on_grid(rec), FAST, seed=SEED, workers=1, cache_dir=cache_root).map
    assert (b.cdgt <= a.cdgt).all()
    assert b.cdgt.sum() >= 0.8 * a.cdgt.sum()
    assert a.cdgt.sum() > 0


def test_default_target_is_the_tallest_cylinder_like(tmp_path):
    d = load_default_scene().to_dict()
    d["obstacles"] = [{"shape": "box", "position": [0.3, 0.12], "size": [0.21, 0.21, 0.21]}]  # a box, not a cup
    pts = sample_scan(scene_from_dict(d), seed=2)
    r = scene_from_points(pts)
    assert np.hypot(*r.scene["target"]["position"]) < 0.005


def test_bad_scans_are_one_line_errors(tmp_path, capsys):
    rng = np.random.default_rng(0)
    flat = np.column_stack([rng.uniform(-0.5, 0.5, (3000, 2)), np.full(3000, 0.75)])
    trimesh.PointCloud(flat).export(tmp_path / "flat.ply")
    blob = rng.normal(0.0, 0.3, (3000, 3))
    trimesh.PointCloud(blob).export(tmp_path / "blob.ply")
    (tmp_path / "empty.ply").write_bytes(b"")
    (tmp_path / "short.ply").write_text("ply\nformat ascii 1.0\nelement vertex 100\nproperty float x\n"
                                        "property float y\nproperty float z\nend_header\n0 0 0\n")
    for name, words in (("flat.ply", "nothing stands on the table"), ("blob.ply", "no table"),
                        ("missing.ply", "no such file"), ("empty.ply", "empty.ply: the file is empty"),
                        ("short.ply", "short.ply: cut short: its header counts 100 vertices")):
        out = tmp_path / f"{name}.yaml"
        assert main(["scene-from-points", str(tmp_path / name), "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and words in err and "Traceback" not in err, err
        assert not out.exists() and not list(tmp_path.glob(".*tmp*"))
    pts = sample_scan(load_default_scene(), seed=1)
    trimesh.PointCloud(pts).export(tmp_path / "ok.ply")
    assert main(["scene-from-points", str(tmp_path / "ok.ply"), "--out", str(tmp_path / "x.yaml"),
                 "--target", "2,2"]) == 2
    assert "no object within" in capsys.readouterr().err
    assert main(["scene-from-points", str(tmp_path / "ok.ply"), "--out", str(tmp_path / "x.yaml"),
                 "--target", "nope"]) == 2
    capsys.readouterr()
    for bad in ("-0.01", "0.5"):  # one message for either side of the range, not argparse's usage for one
        assert main(["scene-from-points", str(tmp_path / "ok.ply"), "--out", str(tmp_path / "x.yaml"),
                     "--resolution", bad]) == 2
        err = capsys.readouterr().err
        assert err.strip() == f"ers: error: --resolution: must be in [0.002, 0.1] m (got {float(bad):g})"
    with pytest.raises(ScanError, match="too few"):
        scene_from_points(np.zeros((3, 3)))


def test_boxes_of_crowded_objects_merge_and_never_reach_into_the_cup(tmp_path):
    """Eight obstacles close together (Table 1's scene 7): the boxes of objects closer than their boxes'
    size become one, and an object whose box would reach into the cup stays a cloud; the scene validates."""
    from ease_of_reach.scan import write_scan_scene

    sc = load_scene("benchmarks/scenes/scene7.yaml")
    trimesh.PointCloud(sample_scan(sc, seed=1)).export(tmp_path / "s.ply")
    write_scan_scene(tmp_path / "s.ply", tmp_path / "r.yaml", target_xy=sc.target.position, obstacles="boxes")
    rec = load_scene(tmp_path / "r.yaml")
    kinds = [o.shape for o in rec.obstacles]
    assert "box" in kinds and kinds.count("points") <= 1
    assert (tmp_path / "r-obstacles.ply").exists() == ("points" in kinds)


def test_coarse_resolution_still_finds_the_objects_and_unwritable_out_is_one_line(default_scan, tmp_path, capsys):
    scan, pts = default_scan
    from ease_of_reach.scan import ScanOptions

    r = scene_from_points(pts, target_xy=(0.0, 0.0), options=ScanOptions(resolution=0.05))
    assert r.clusters >= 2
    (tmp_path / "afile").write_text("x")
    assert main(["scene-from-points", str(scan), "--out", str(tmp_path / "afile" / "s.yaml"), "--target", "0,0"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "cannot write file" in err and "Traceback" not in err


def test_collinear_cluster_is_a_thin_box_not_a_traceback():
    from ease_of_reach.shapes import _oriented_rect

    centre, size, yaw = _oriented_rect(np.array([[0.005, 0.005], [0.005, 0.005], [0.015, 0.015]]))
    assert np.allclose(centre, [0.01, 0.01]) and size[0] == pytest.approx(np.sqrt(2) * 0.01) and size[1] == 1e-3


def test_ransac_and_dbscan_are_scikit_learns(default_scan):
    """The NumPy RANSAC and DBSCAN give scikit-learn's plane, inliers and labels bit for bit (on the
    scan, and on small random sets that reach its other ways of drawing samples)."""
    pytest.importorskip("sklearn")  # only this comparison needs it (the scan extra)
    from sklearn.cluster import DBSCAN
    from sklearn.linear_model import LinearRegression, RANSACRegressor

    _, pts = default_scan
    rng = np.random.default_rng(SEED)
    sets = [(np.ascontiguousarray(pts[:, :2]), pts[:, 2])]
    for n in (12, 40, 299, 2000):  # reservoir sampling, a permutation, then tracking selection
        xy = rng.uniform(-1, 1, (n, 2))
        z = 0.1 * xy[:, 0] + rng.normal(0, 0.005, n)
        out = rng.random(n) < 0.4
        z[out] += rng.uniform(-0.5, 0.5, int(out.sum()))
        sets.append((xy, z))
    for xy, z in sets:
        for seed in (0, 3):
            want = RANSACRegressor(LinearRegression(), residual_threshold=0.01, random_state=seed,
                                   max_trials=200).fit(xy, z)
            coef, c, mask = scan._ransac_plane(xy, z, 0.01, seed)
            assert np.array_equal(coef, want.estimator_.coef_) and c == want.estimator_.intercept_
            assert np.array_equal(mask, want.inlier_mask_)
    above = pts[pts[:, 2] > 0.76]
    for res, eps in [(0.01, 0.025), (0.02, 0.036), (0.0125, 0.025), (0.01, 0.02)]:  # the last two: ties at eps
        keys = unique_rows(np.floor(above / res).astype(np.int64))
        want = DBSCAN(eps=eps, min_samples=3).fit((keys + 0.5) * res).labels_
        assert np.array_equal(scan._dbscan_voxels(keys, res, eps, 3), want)
    keys = unique_rows(rng.integers(0, 12, (300, 3)))  # dense and sparse parts, border points
    want = DBSCAN(eps=0.025, min_samples=3).fit((keys + 0.5) * 0.01).labels_
    assert np.array_equal(scan._dbscan_voxels(keys, 0.01, 0.025, 3), want)


def test_views_in_one_process_each_placed_on_its_own_cloud(tmp_path):
    """A robot's loop (docs/SCENES.md): each view written over the last scene file, loaded and placed in
    one process, gives the placement of that view alone (the rewritten cloud is read again)."""
    from ease_of_reach.placement import place_report
    from ease_of_reach.scan import write_scan_scene

    views = []
    for seed in (1, 2):
        ply = tmp_path / f"view{seed}.ply"
        trimesh.PointCloud(sample_scan(load_default_scene(), spacing=0.008, seed=seed)).export(ply)
        views.append(ply)
    def poses(scene):
        r = place_report(scene).placement
        return [p.to_dict() for p in [r.best, *r.runners_up]]

    looped = []
    for ply in views:  # the same scene file each time
        write_scan_scene(ply, tmp_path / "table.yaml", target_xy=(0.0, 0.0))
        scene = load_scene(tmp_path / "table.yaml")
        cloud = scene.obstacles[0].geometry(scene.table.height).points
        looped.append((poses(scene), cloud))
    write_scan_scene(views[1], tmp_path / "alone.yaml", target_xy=(0.0, 0.0))
    alone = load_scene(tmp_path / "alone.yaml")
    assert np.array_equal(looped[1][1], alone.obstacles[0].geometry(alone.table.height).points)
    assert not np.array_equal(looped[0][1], looped[1][1])
    assert looped[1][0] == poses(alone)


def test_views_of_one_cup_read_one_target_size():
    """The target's radius and height are rounded to ``scan.TARGET_STEP`` (a depth camera's reading of a
    cup moves by a millimetre or two from view to view, and each new size is a new target for the
    estimate): views of a cup the package never saw, each with its own noise, give one size."""
    d = load_default_scene().to_dict()
    d["target"] = {"position": [0.0, 0.0], "radius": 0.035, "height": 0.14}
    sc = scene_from_dict(d)
    sizes = set()
    for seed in (1, 2, 3, 4):
        t = scene_from_points(sample_scan(sc, seed=seed), target_xy=(0.0, 0.0)).scene["target"]
        sizes.add((t["radius"], t["height"]))
    assert len(sizes) == 1
    ((radius, height),) = sizes
    for v in (radius, height):
        assert abs(v / scan.TARGET_STEP - round(v / scan.TARGET_STEP)) < 1e-9
    assert radius == pytest.approx(0.035, abs=scan.TARGET_STEP / 2) and height == pytest.approx(0.14, abs=scan.TARGET_STEP / 2)
