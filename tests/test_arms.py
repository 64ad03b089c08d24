"""The arm as data: the shipped arm files, an arm file written here (the Unitree Z1), and bad arm files.

Small grids only (a few seconds each); the full-size maps of each arm are in benchmarks/.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from ease_of_reach.arm.catalog import describe_arm, shipped_arm_names
from ease_of_reach.arm.model import get_arm, load_arm
from ease_of_reach.cli import main
from ease_of_reach.errors import ErsError
from ease_of_reach.estimate import estimate, grid_cdgt_max, load_model
from ease_of_reach.exact import compute_exact
from ease_of_reach.scene import load_default_scene, load_scene

Z1 = """\
name: z1
description: Unitree Z1 (6-DOF) with its one-jaw gripper
urdf: example-robot-data:robots/z1_description/urdf/z1.urdf
joints: [joint1, joint2, joint3, joint4, joint5, joint6]
fixed_joints: {jointGripper: -0.8}
tcp: {frame: gripperStator, xyz: [0.12, 0.0, 0.0], approach_axis: +x, closing_axis: +z, opening: 0.09}
home:
  q: [0.0, 1.65, -1.56, 1.48, 0.0, -1.57]
  ee_xyz: [0.25, 0.0, 0.20]
"""


def small(scene, cells=6, spacing=0.15):
    return scene.model_copy(update={"grid": scene.grid.model_copy(update={"cells": cells, "spacing": spacing})})


def narrow(scene):
    """``scene`` with a 5 cm bottle instead of the 8 cm cup: the UR5's plates open 5.5 cm."""
    from ease_of_reach.scene import scene_from_dict

    d = scene.to_dict()
    d["target"] = {"position": d["target"]["position"], "radius": 0.025, "height": 0.15}
    return scene_from_dict(d)


def test_three_arms_ship_and_each_reaches_the_cup():
    assert {"jaco", "ur5", "panda"} <= set(shipped_arm_names())
    for name, dof in (("jaco", 6), ("ur5", 6), ("panda", 7)):
        arm = get_arm(name)
        assert arm.dof == dof == arm.kinematic_model.nq
        m = arm.load()
        # the grasp frame's x is the approach axis: at home the hand points down (the home rule)
        assert m.base_T_ee(arm.home_q).translation[2] > 0.1


@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_other_arms_compute_an_exact_map(name, tmp_path):
    scene = small(load_default_scene().with_arm(name), cells=6, spacing=0.2)
    if name == "ur5":
        scene = narrow(scene)
    r = compute_exact(scene, workers=1, cache_dir=tmp_path, packaged=False)
    assert r.map.cdgt.max() > 0 and r.map.cdgt_max_empty > 0
    assert r.map.cdgt.shape == (6, 6)
    # configurations have the arm's joint count and reproduce the pre-grasp pose
    ok = [rec for rec in r.records if rec.q is not None]
    assert ok and all(len(rec.q) == get_arm(name).dof for rec in ok)


def test_an_arm_file_written_here_computes_an_exact_map(tmp_path):
    f = tmp_path / "z1.yaml"
    f.write_text(Z1)
    scene_file = tmp_path / "scene.yaml"
    scene_file.write_text("table: {height: 0.75}\ntarget: {position: [0.0, 0.0]}\n"
                          "grid: {cells: 8, spacing: 0.15}\narm: {name: z1.yaml}\n")  # relative to the scene
    scene = load_scene(scene_file)
    assert Path(scene.arm.name) == f.resolve()
    out = tmp_path / "out"
    assert main(["exact", str(scene_file), "--out", str(out), "--workers", "1", "--no-progress",
                 "--cache-dir", str(tmp_path / "cache")]) == 0
    m = json.loads((out / "map.json").read_text())
    assert max(max(row) for row in m["cdgt"]) > 0
    assert m["scene"]["arm"]["name"] == str(f.resolve())
    lines = [json.loads(line) for line in (out / "grasps.jsonl").read_text().splitlines()]
    assert all(len(rec["q"]) == 6 for rec in lines if rec["status"] == "ok")


def test_the_empty_map_cache_is_keyed_by_the_arm():
    from ease_of_reach.exact import ExactOptions, empty_key

    keys = {empty_key(load_default_scene().with_arm(n), ExactOptions(), 0) for n in ("jaco", "ur5", "panda")}
    assert len(keys) == 3


def test_ers_arms_lists_the_arms_with_their_models(capsys, tmp_path):
    f = tmp_path / "z1.yaml"
    f.write_text(Z1)
    assert main(["arms", str(f)]) == 0
    out = capsys.readouterr().out
    assert "jaco: 6 joints" in out and "models: recheck, eq4" in out
    assert ("panda: 7 joints (0 locked for IK, panda_joint7 searched every 0.2 rad, with -0.7854, 0, 0.7854, 1.571 rad, "
            "refined to 0.0125)") in out
    assert "ur5: 6 joints" in out
    assert "z1: 6 joints (0 locked for IK)" in out and "Unitree Z1" in out


BAD = [
    # (what to change in the Z1 file, the field the error must name)
    (lambda t: t.replace("z1_description/urdf/z1.urdf", "z1_description/urdf/nope.urdf"), "urdf"),
    (lambda t: t.replace("joint6]", "joint7]"), "joints"),
    (lambda t: t.replace("frame: gripperStator", "frame: nowhere"), "tcp.frame"),
    (lambda t: t.replace("joints: [joint1, ", "joints: ["), "home.q"),  # 5 joints, 6 home values
    (lambda t: t.replace("q: [0.0, 1.65", "q: [0.0, 4.0"), "home.q"),  # outside joint 2's limits
    (lambda t: t.replace("q: [0.0, 1.65, -1.56, 1.48, 0.0, -1.57]", "q: [2.47, 2.3, -0.6, 0.79, 0.26, 2.33]"),
     "home.q"),  # the gripper in the base: self-collision
    (lambda t: t + "locked: {joint6: [0.0]}\n", "locked"),  # 5 joints left: the IK needs 6
    (lambda t: t.replace("approach_axis: +x", "approach_axis: +w"), "tcp.approach_axis"),
    (lambda t: t + "colour: red\n", "colour"),
]


@pytest.mark.parametrize("change, field", BAD)
def test_a_bad_arm_file_is_one_line_naming_file_and_field_and_writes_nothing(change, field, tmp_path, capsys):
    f = tmp_path / "arm.yaml"
    f.write_text(change(Z1))
    out = tmp_path / "out"
    code = main(["exact", "default", "--arm", str(f), "--cells", "3", "--out", str(out), "--workers", "1",
                 "--no-progress", "--cache-dir", str(tmp_path / "cache")])
    err = capsys.readouterr().err.strip()
    assert code == 2, err
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert f"{f}: {field}" in err, err
    assert not out.exists() or not any(out.iterdir())


def test_unknown_arm_name_lists_the_known_ones(capsys):
    assert main(["estimate", "default", "--arm", "ur9", "--out", "/nonexistent/never"]) == 2
    err = capsys.readouterr().err
    assert "'ur9': no such shipped arm" in err and "jaco" in err


def test_arm_identity_needs_no_robotics_library():
    import subprocess
    import sys

    code = ("import sys; from ease_of_reach.arm.catalog import describe_arm; d = describe_arm('panda'); "
            "print(d.dof, len(d.urdf_sha256), 'pinocchio' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["7", "64", "False"]


def test_describe_and_get_agree():
    for n in ("jaco", "ur5", "panda"):
        assert describe_arm(n).urdf_sha256 == get_arm(n).urdf_sha256
        assert np.array_equal(get_arm(n).home_q, np.array(describe_arm(n).spec.home.q))
    with pytest.raises(ErsError, match="no such shipped arm"):
        load_arm("nope")


def test_the_viewer_draws_the_chosen_arms_meshes():
    from ease_of_reach.viewer import _ArmVisual

    arm = get_arm("ur5")
    v = _ArmVisual.load("ur5")
    assert len(v.meshes) == arm.geometry("visual").ngeoms > 0  # the gripper's plates are boxes, not files
    poses = v.poses(arm.home_q, np.array([1.0, 2.0, 0.75]))
    assert len(poses) == len(v.meshes)
    assert all(np.isfinite(p).all() for _, p in poses)
    # the meshes sit around the base, within the arm's reach
    assert max(np.hypot(p[0] - 1.0, p[1] - 2.0) for _, p in poses) < arm.ik().reach_radius


def _relabelled_eq4(tmp_path, arm_name):
    """The JACO's Eq. 4 model file, its provenance saying it was trained for ``arm_name``."""
    from ease_of_reach.estimate import shipped_model_path

    d = json.loads(shipped_model_path(None, "eq4").read_text())
    d["provenance"]["arm"] = {"name": arm_name, "urdf_sha256": describe_arm(arm_name).urdf_sha256}
    f = tmp_path / f"{arm_name}-eq4.json"
    f.write_text(json.dumps(d))
    return f


def test_an_eq4_model_of_another_arm_subtracts_from_that_arms_empty_map(tmp_path):
    from ease_of_reach.estimate import estimate, load_model

    model = load_model(_relabelled_eq4(tmp_path, "ur5"))
    scene = narrow(load_default_scene().with_arm("ur5"))
    m = estimate(scene, model)
    # the UR5's own empty map of this target (computed by the estimate, then cached), not the JACO's
    assert m.cdgt_max_empty == compute_exact(scene.empty(), workers=2).map.cdgt_max_empty
    empty = estimate(scene.empty(), model)
    assert np.all(m.ers <= empty.ers + 1e-12) and m.ers.sum() < empty.ers.sum()
    with pytest.raises(ErsError, match="trained for the arm 'ur5'"):
        estimate(load_default_scene(), model)


def test_ers_view_of_another_arm_needs_its_model_and_takes_one(tmp_path, capsys):
    import socket

    # an arm no model ships for: the UR5's file under another name
    copy = tmp_path / "pandac.yaml"
    copy.write_text(describe_arm("panda").source.read_text().replace("name: panda", "name: pandac"))
    # a kind no first use trains, asked for by name (with no --model, or --model recheck, the command line
    # trains one on first use: test_arms_files)
    assert main(["view", "default", "--arm", str(copy), "--model", "eq4", "--no-block", "--no-exact"]) == 2
    assert "no Eq. 4 model ships for the arm 'pandac'" in capsys.readouterr().err
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    from ease_of_reach.estimate import estimate, grid_cdgt_max, load_model
    from ease_of_reach.viewer import serve

    scene = narrow(load_default_scene().with_arm("ur5"))
    server = serve(scene, "127.0.0.1", port, block=False, exact_at_start=False,
                   model=load_model(_relabelled_eq4(tmp_path, "ur5")))
    try:
        v = server.ers_viewer
        assert v.wait_idle(60)
        assert v.model.kind == "eq4"
        assert v.model.cdgt_max_empty == compute_exact(scene.empty(), workers=2).map.cdgt_max_empty  # the UR5's own
        assert v.placement is not None and v.placement.best is not None
        assert v.arm_ready.wait(30) and len(v.arm.meshes) == get_arm("ur5").geometry("visual").ngeoms
    finally:
        v.close()
        server.stop()


def test_ers_arms_checks_the_home_of_an_arm_file(tmp_path, capsys):
    f = tmp_path / "z1.yaml"
    f.write_text(Z1.replace("q: [0.0, 1.65", "q: [0.0, 4.0"))
    assert main(["arms", str(f)]) == 2
    err = capsys.readouterr().err
    assert f"{f}: home.q: joint2 = 4 rad is outside its limits" in err


@pytest.mark.parametrize("name", ["jaco", "ur5", "panda"])
def test_each_shipped_arms_ik_recovers_sampled_configurations(name):
    """The IK the engine uses (the arm file's grasp frame, locked values and searched joint) finds every
    sampled configuration again among its branches, and every branch it returns reproduces the pose (a
    searched joint sampled at its sweep's values, which the search solves at every pose)."""
    arm = get_arm(name)
    model = arm.load()
    ik = arm.ik()
    rng = np.random.default_rng(7)
    lo, hi = model.lower, model.upper
    found = 0
    for _ in range(60):
        q = rng.uniform(lo, hi)
        for j, values in arm.locked:
            q[j] = values[rng.integers(len(values))]
        if getattr(ik, "redundancy", None) is not None:
            q[ik.redundancy.joint] = ik.sweep[rng.integers(len(ik.sweep))]
        T = model.base_T_ee(q).homogeneous
        sol = ik.solve(T, q_ref=q)
        ok = sol.q[0][sol.ok[0]]
        assert len(ok) > 0
        for qs in ok:
            assert np.allclose(model.base_T_ee(qs).homogeneous, T, atol=1e-6)
        d = np.abs((ok - q + np.pi) % (2 * np.pi) - np.pi).max(axis=1)
        found += bool(d.min() < 1e-6)
    assert found == 60


def test_a_continuous_joint_without_limits_gets_two_turns(tmp_path):
    """A URDF may give a continuous joint no <limit>: it is loaded as revolute over ±2π rad."""
    import re

    from ease_of_reach.arm.catalog import robot_data_share

    ur5 = describe_arm("ur5")
    text = ur5.urdf_path.read_text()
    # the shoulder pan joint, written type-first with single quotes and without its limit
    text, n = re.subn(r'<joint name="shoulder_pan_joint" type="revolute">(.*?)<limit[^>]*/>',
                      r"<joint type='continuous' name='shoulder_pan_joint'>\1", text, count=1, flags=re.S)
    assert n == 1
    (tmp_path / "ur5c.urdf").write_text(text)
    spec = (ur5.source.read_text().replace("name: ur5", "name: ur5c")
            .replace("urdf: example-robot-data:robots/ur_description/urdf/ur5_gripper.urdf",
                     f"urdf: ur5c.urdf\npackage_dirs: [{robot_data_share()}]"))
    (tmp_path / "ur5c.yaml").write_text(spec)
    arm = get_arm(tmp_path / "ur5c.yaml")
    assert arm.continuous_joints == ("shoulder_pan_joint",)
    m = arm.kinematic_model
    assert m.lowerPositionLimit[0] == pytest.approx(-2 * np.pi) and m.upperPositionLimit[0] == pytest.approx(2 * np.pi)
    assert m.upperPositionLimit[1] == pytest.approx(np.pi, abs=1e-6)  # the others as the URDF has them
    arm.load()  # meshes found through package_dirs, home checked


def test_the_ur5_cannot_grasp_the_cup_it_is_too_wide_for_its_plates(tmp_path, capsys):
    """The 8 cm cup does not fit between the UR5's plates (5.5 cm): every direction the IK reaches is
    approach_blocked, and ers exact says so in one line; ers dataset draws its samples around a cup the
    plates fit instead (:func:`ease_of_reach.training.training_target`)."""
    from ease_of_reach.exact.records import APPROACH_BLOCKED, IN_COLLISION, UNREACHABLE

    r = compute_exact(small(load_default_scene().with_arm("ur5"), cells=3, spacing=0.3), workers=1,
                      cache_dir=tmp_path, packaged=False)
    # (in_collision where the home collides: no path could start)
    assert {rec.status for rec in r.records} <= {APPROACH_BLOCKED, UNREACHABLE, IN_COLLISION} and r.map.cdgt.max() == 0
    assert APPROACH_BLOCKED in {rec.status for rec in r.records}
    assert main(["exact", "default", "--arm", "ur5", "--out", str(tmp_path / "e")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "target.radius: the target is 0.08 m across" in err, err
    assert "ur5 arm's open hand (0.055 m" in err
    assert not (tmp_path / "e").exists()


def test_a_hand_the_training_cup_does_not_fit_gets_a_narrower_cup():
    """The dataset's cup for each shipped arm: the training cup (8 cm) where the hand fits it (the JACO's
    12.2 cm, the Panda's 8.0 cm within the fit tolerance), a cup 5 mm narrower than the UR5's 5.5 cm
    plates otherwise, which the engine's width check then accepts."""
    from ease_of_reach.arm.opening import check_target_fits
    from ease_of_reach.blocking.dataset import DatasetConfig
    from ease_of_reach.blocking.training_scene import TARGET, narrower_cup
    from ease_of_reach.training import training_target

    assert training_target("jaco") is None and training_target("panda") is None
    cup = training_target("ur5")
    assert cup == dict(TARGET, radius=0.025)
    check_target_fits(DatasetConfig(arm="ur5", target=cup).base_scene())  # raises if it did not fit
    assert narrower_cup(0.0509)["radius"] == 0.022 and narrower_cup(0.014) is None
    assert "target" not in DatasetConfig(arm="ur5").to_dict()  # a training-cup dataset's manifest as before
    assert DatasetConfig.from_dict(DatasetConfig(arm="ur5", target=cup).to_dict()).target == cup


@pytest.mark.slow  # 12 s: dataset, train, estimate, place
def test_another_arm_end_to_end_dataset_train_estimate_place(tmp_path, capsys):
    """The Panda through the whole pipeline on a tiny dataset: its samples, a model that records the
    arm, the estimate and the placement with it, and the JACO refusing it."""
    ds, model = tmp_path / "ds", tmp_path / "panda.json"
    assert main(["dataset", "--arm", "panda", "--samples", "16", "--cells", "4", "--spacing", "0.25",
                 "--out", str(ds), "--workers", "1", "--no-progress"]) == 0
    manifest = json.loads((ds / "manifest.json").read_text())
    assert manifest["config"]["arm"] == "panda" and manifest["urdf_sha256"] == describe_arm("panda").urdf_sha256
    assert main(["train", str(ds), "--arm", "panda", "--span", "1.0", "--out", str(model)]) == 0
    assert json.loads(model.read_text())["provenance"]["arm"]["name"] == "panda"
    # the arm's body checked at this grid's own cached grasps, so no Gaussian part
    assert "body" in json.loads(model.read_text()) and "gaussian" not in json.loads(model.read_text())
    assert json.loads(model.read_text())["provenance"]["arm"]["hand_opening"] == pytest.approx(0.08, abs=0.001)
    # read between its 0.25 m cells from the engine's map on 0.05 m cells, which agrees with it at them
    fine = load_model(model).empty
    assert fine.fine is not None and fine.fine.shape == (17, 20, 20)
    np.testing.assert_array_equal(fine.fine[:, 2::5, 2::5], fine.ok)
    assert main(["train", str(ds), "--arm", "jaco", "--span", "1.0", "--out", str(tmp_path / "no.json")]) == 2
    capsys.readouterr()
    out = tmp_path / "est"
    assert main(["estimate", "default", "--arm", "panda", "--model", str(model), "--out", str(out)]) == 0
    m = json.loads((out / "map.json").read_text())
    # divided by the largest count of this model's estimate of the empty scene over the grid's bases (the
    # exact map's denominator, estimate.grid_cdgt_max), not by its 16 cells' largest: the bases lie between them
    panda = load_default_scene().with_arm("panda")
    empty = estimate(panda.empty(), load_model(model))
    assert m["cdgt_max_empty"] == empty.cdgt_max_empty == grid_cdgt_max(load_model(model), panda)
    assert float(np.max(empty.ers)) == 1.0
    assert max(max(r) for r in m["ers"]) > 0.5
    assert main(["place", "default", "--arm", "panda", "--model", str(model), "--out", str(tmp_path / "p")]) == 0
    assert json.loads((tmp_path / "p" / "place.json").read_text())["feasible"] is True
    assert main(["estimate", "default", "--model", str(model), "--out", str(tmp_path / "j")]) == 2
    assert "trained for the arm 'panda'" in capsys.readouterr().err
