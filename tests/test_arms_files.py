"""An arm that is only a file outside the package: its file and its model found from any path (the
command line, a scene file's folder), also with the package installed read-only.

One tiny dataset and model (4 samples on 4 x 4 cells, a few seconds) serve every test here.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ease_of_reach.arm.catalog import ARM_FILES_ENV, arm_file, describe_arm
from ease_of_reach.cli import main
from ease_of_reach.errors import ErsError


@pytest.fixture(scope="module")
def user_arm(tmp_path_factory):
    """``(folder, arm file, model)``: the JACO's file under another name in a folder of its own
    (``arms/myjaco.yaml``), a 4-sample dataset of it and the model trained on it (``models/myjaco.json``)."""
    root = tmp_path_factory.mktemp("userarms")
    (root / "arms").mkdir()
    f = root / "arms" / "myjaco.yaml"
    f.write_text(describe_arm("jaco").source.read_text().replace("name: jaco", "name: myjaco"))
    old = os.environ.get("ERS_CACHE_DIR")
    os.environ["ERS_CACHE_DIR"] = str(root / "cache")  # this module's maps, never ~/.cache
    try:
        assert main(["dataset", "--arm", str(f), "--samples", "4", "--cells", "4", "--out", str(root / "ds"),
                     "--workers", "1", "--no-progress"]) == 0
        assert main(["train", str(root / "ds"), "--out", str(root / "models" / "myjaco.json"), "--no-fine-map"]) == 0
    finally:
        if old is None:
            os.environ.pop("ERS_CACHE_DIR", None)
        else:
            os.environ["ERS_CACHE_DIR"] = old
    return root, f, root / "models" / "myjaco.json"


@pytest.fixture
def cache(user_arm, monkeypatch):
    monkeypatch.setenv("ERS_CACHE_DIR", str(user_arm[0] / "cache"))


def test_a_model_of_an_arm_file_places_with_that_file_from_the_command_line(user_arm, cache, tmp_path, capsys):
    root, f, model = user_arm
    assert json.loads(model.read_text())["provenance"]["arm"]["name"] == "myjaco"
    out = tmp_path / "p"
    code = main(["place", "default", "--arm", os.path.relpath(f), "--model", os.path.relpath(model), "--out", str(out)])
    assert code == 0, capsys.readouterr().err
    assert json.loads((out / "place.json").read_text())["feasible"] is True


def test_a_scene_names_the_arm_file_relative_to_its_folder(user_arm, cache, tmp_path, capsys, monkeypatch):
    root, f, model = user_arm
    scenes = root / "scenes"
    scenes.mkdir(exist_ok=True)
    scene = scenes / "s.yaml"
    scene.write_text("table: {height: 0.75, footprint: {center: [0.4, 0.0], size: [0.9, 1.4]}}\n"
                     "target: {position: [0.0, 0.0], radius: 0.04, height: 0.12}\n"
                     "obstacles: [{shape: box, position: [0.2, 0.1], size: [0.1, 0.1, 0.2]}]\n"
                     "grid: {cells: 4, spacing: 0.1}\narm: {name: ../arms/myjaco.yaml}\n")
    monkeypatch.chdir(tmp_path)  # neither the scene's nor the arm file's folder
    assert main(["estimate", str(scene), "--model", str(model), "--out", "e"]) == 0, capsys.readouterr().err
    assert main(["place", str(scene), "--model", str(model), "--out", "p"]) == 0, capsys.readouterr().err
    assert (tmp_path / "p" / "place.json").is_file()


def test_an_arm_files_name_is_found_again_also_in_a_worker_process(user_arm):
    _, f, _ = user_arm
    assert describe_arm(f).name == "myjaco"
    assert arm_file("myjaco") == f.resolve()  # the name a model records stands for the file read
    # a spawn worker inherits it through the environment
    code = "from ease_of_reach.arm.catalog import arm_file; print(arm_file('myjaco'))"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=os.environ.copy())
    assert r.returncode == 0 and r.stdout.strip() == str(f.resolve()), r.stderr
    assert f.resolve().as_posix() in json.loads(os.environ[ARM_FILES_ENV]).values()


def test_an_unknown_name_says_how_to_name_an_arm_file():
    with pytest.raises(ErsError, match=r"'ur3': no such shipped arm .* give its arm file's path \(e\.g\. --arm ur3\.yaml"):
        arm_file("ur3")


def test_an_arm_file_may_not_take_a_shipped_arms_name(tmp_path, capsys):
    f = tmp_path / "ur5.yaml"
    f.write_text(describe_arm("ur5").source.read_text().replace("xyz: [0.0, 0.0, 0.05]", "xyz: [0.0, 0.0, 0.06]"))
    assert main(["arms", str(f)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and f"{f}: name: 'ur5' is a shipped arm's name" in err


@pytest.mark.slow
def test_a_read_only_installed_package_places_with_a_user_arm(user_arm, tmp_path):
    """The package copied to a read-only folder and run from there: nothing is written into it."""
    import ease_of_reach

    root, f, model = user_arm
    pkg = tmp_path / "site" / "ease_of_reach"
    shutil.copytree(Path(ease_of_reach.__file__).parent, pkg, ignore=shutil.ignore_patterns("__pycache__"))
    for p in [pkg, *pkg.rglob("*")]:
        p.chmod(p.stat().st_mode & ~0o222)
    try:
        env = {**os.environ, "PYTHONPATH": str(tmp_path / "site"), "ERS_CACHE_DIR": str(root / "cache"),
               "PYTHONDONTWRITEBYTECODE": "1"}
        env.pop(ARM_FILES_ENV, None)
        r = subprocess.run([sys.executable, "-m", "ease_of_reach", "place", "default", "--arm", str(f), "--model",
                            str(model), "--out", str(tmp_path / "p")], capture_output=True, text=True, env=env,
                           cwd=tmp_path)
        assert r.returncode == 0, r.stderr
        assert (tmp_path / "p" / "place.json").is_file()
    finally:
        for p in [pkg, *pkg.rglob("*")]:
            p.chmod(p.stat().st_mode | 0o200)


UR10 = """\
name: ur10
description: Universal Robots UR10, its bare flange
urdf: example-robot-data:robots/ur_description/urdf/ur10_robot.urdf
joints: [shoulder_pan_joint, shoulder_lift_joint, elbow_joint, wrist_1_joint, wrist_2_joint, wrist_3_joint]
tcp: {frame: tool0, xyz: [0.0, 0.0, 0.05], approach_axis: +z, closing_axis: +x}
home:
  q: [0.0, -1.5708, 1.5708, -1.5708, -1.5708, 0.0]
"""


def test_ers_arms_shows_the_hands_opening_and_how_it_was_found(tmp_path, capsys):
    flange = tmp_path / "ur10.yaml"
    flange.write_text(UR10)
    given = tmp_path / "ur10o.yaml"
    given.write_text(UR10.replace("name: ur10", "name: ur10o").replace("closing_axis: +x}",
                                                                        "closing_axis: +x, opening: 0.07}"))
    assert main(["arms", str(flange), str(given)]) == 0
    rows = {r.split(":")[0]: r for r in capsys.readouterr().out.splitlines()}
    assert "hand opening 0.055 m (read from the hand's hulls)" in rows["ur5"]
    assert "hand opening 0.122 m (read from the hand's hulls)" in rows["jaco"]
    assert "hand opening 0.070 m (the arm file's tcp.opening)" in rows["ur10o"]
    # a flange has no gap between fingers: the hulls read none (not the 2 mm between its discs' edges)
    assert "hand opening not read: the hand's foremost geometry spans the closing axis" in rows["ur10"]
    # no model ships for an arm file: the first ers place / estimate trains one, and ers arms says so
    assert "models: none shipped (ers estimate and ers place train one on first use" in rows["ur10"]
    assert "models: recheck, eq4" in rows["ur5"]


def test_a_flange_without_fingers_refuses_no_target_and_an_opening_refuses_wider_ones(tmp_path, capsys):
    from ease_of_reach.arm.opening import hand_opening

    flange = tmp_path / "ur10.yaml"
    flange.write_text(UR10)
    assert hand_opening(str(flange.resolve())) is None
    out = tmp_path / "e"
    code = main(["exact", "default", "--arm", str(flange), "--cells", "2", "--spacing", "0.5", "--out", str(out),
                 "--workers", "1", "--no-progress", "--cache-dir", str(tmp_path / "cache")])
    err = capsys.readouterr().err
    assert code == 0 and "error" not in err, err
    narrow = tmp_path / "ur10n.yaml"
    narrow.write_text(UR10.replace("name: ur10", "name: ur10n").replace("closing_axis: +x}",
                                                                         "closing_axis: +x, opening: 0.05}"))
    assert main(["exact", "default", "--arm", str(narrow), "--out", str(tmp_path / "n")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "target.radius: the target is 0.08 m across" in err
    assert "the ur10n arm's open hand (0.05 m between the finger tips, `ers arms` shows it)" in err
    assert "tcp.opening" in err and not (tmp_path / "n").exists()


SO100 = """\
name: so100
description: SO-100 (5-DOF) with its jaw
urdf: example-robot-data:robots/so_arm_description/urdf/so100.urdf
joints: [shoulder_pan, shoulder_lift, elbow_flex, wrist_flex, wrist_roll]
fixed_joints: {gripper: 0.5}
tcp: {frame: gripper, xyz: [0.0, -0.1, 0.0], approach_axis: -y, closing_axis: +x}
home:
  q: [0.55, 0.94, -3.01, -2.44, 1.97]
"""


def test_a_urdf_whose_link_and_joint_share_a_name_loads(tmp_path, capsys):
    """The SO-100's link and joint are both ``gripper`` (pinocchio: "Several frames match the filter"):
    the joint is renamed in the URDF pinocchio reads, the arm file keeps the URDF's names."""
    import pinocchio as pin

    from ease_of_reach.arm.model import get_arm

    f = tmp_path / "so100.yaml"
    f.write_text(SO100)
    arm = get_arm(str(f))
    assert arm.urdf_joint_names == {"gripper": "gripper__joint"}
    m = arm.kinematic_model
    assert m.nq == 5 and [m.names[i] for i in range(1, m.njoints)] == list(arm.spec.joints)
    tcp_parent = m.frames[m.getFrameId(arm.ee_frame_name)].parentFrame
    assert m.frames[tcp_parent].name == "gripper" and m.frames[tcp_parent].type == pin.FrameType.BODY
    # the jaw held at fixed_joints.gripper: 0.5 rad, not at 0
    other = tmp_path / "so100b.yaml"
    other.write_text(SO100.replace("name: so100", "name: so100b").replace("gripper: 0.5", "gripper: 0.0"))
    jaw = [g.placement.rotation for g in arm.geometry("visual").geometryObjects if g.name.startswith("jaw")]
    jaw0 = [g.placement.rotation for g in get_arm(str(other)).geometry("visual").geometryObjects
            if g.name.startswith("jaw")]  # (the URDF gives the jaw no collision mesh)
    assert jaw and not np.allclose(jaw[0], jaw0[0])
    # what is left is that it has five joints: one line, naming the file and the field
    assert main(["arms", str(f)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert err.startswith(f"ers: error: {f}: joints: ") and "the analytical IK needs exactly 6" in err


def test_the_missing_model_hint_runs_as_written_for_an_arm_file(user_arm, cache, tmp_path, capsys, monkeypatch):
    import re
    import shlex

    from ease_of_reach.arm.catalog import shipped_arms_dir

    _, f, _ = user_arm
    monkeypatch.chdir(f.parent)
    from ease_of_reach.estimate import load_model

    # (the command line, with no --model or --model recheck, trains one on first use:
    # test_an_arm_with_no_model_...; the Python API refuses with this hint)
    with pytest.raises(ErsError) as refused:
        load_model("recheck", arm=f.name)
    err = str(refused.value)
    assert len(err.splitlines()) == 1 and "no trained model ships for the arm 'myjaco'" in err
    # a kind of shipped model the arm has none of, and no first use trains: the same hint
    assert main(["estimate", "default", "--arm", f.name, "--model", "eq4", "--out", str(tmp_path / "e")]) == 2
    e = capsys.readouterr().err
    assert "--model: no" in e and f"--arm {f.name} " in e and "No such file" not in e
    assert str(shipped_arms_dir().parent) not in e  # no path inside the package the user never named
    commands = re.search(r"train one: `([^`]*)`", err).group(1).split(" && ")
    assert commands[0].startswith(f"ers dataset --arm {f.name} --samples 100")
    monkeypatch.chdir(tmp_path)
    shutil.copy(f, tmp_path / f.name)  # the hint's relative path, from a folder of the user's
    small = {"dataset": ["--cells", "4", "--workers", "1", "--no-progress"], "train": ["--no-fine-map"]}
    for c in commands:
        argv = shlex.split(c)[1:]
        argv = [("3" if a == "100" and argv[i - 1] == "--samples" else a) for i, a in enumerate(argv)]
        assert main(argv + small[argv[0]]) == 0, capsys.readouterr().err
    out = re.search(r"give it with --model (\S+) ", err).group(1)
    assert main(["estimate", "default", "--arm", f.name, "--model", out, "--cells", "4", "--out", "e"]) == 0


def test_the_minimum_sample_count_is_checked_where_it_is_chosen_and_by_train(user_arm, cache, tmp_path, capsys):
    from ease_of_reach.blocking.dataset import DatasetConfig, run_dataset
    from ease_of_reach.training import min_samples

    assert min_samples("recheck") == 2 and min_samples("eq4") == 90 and min_samples("eq4", 0.5) == 18
    _, f, _ = user_arm
    assert main(["dataset", "--arm", str(f), "--samples", "1", "--out", str(tmp_path / "d")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--samples: 1: a dataset needs at least 2 samples" in err
    assert not (tmp_path / "d").exists()
    one = tmp_path / "one"  # a 1-sample dataset made another way (the API)
    run_dataset(one, DatasetConfig(samples=1, cells=4, arm=str(f.resolve())), workers=1, progress=False)
    assert main(["train", str(one), "--out", str(tmp_path / "m.json")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "samples: 1 sample(s); a per-direction model needs at least 2" in err
    assert main(["train", str(user_arm[0] / "ds"), "--kind", "eq4", "--out", str(tmp_path / "m.json")]) == 2
    assert "an Eq. 4 model needs at least 90 at span 0.1" in capsys.readouterr().err
    assert not (tmp_path / "m.json").exists()


@pytest.mark.slow
def test_train_computes_the_fine_map_on_its_workers_and_says_so(user_arm, cache, tmp_path, capsys):
    root, _, _ = user_arm
    model = tmp_path / "fine.json"
    assert main(["train", str(root / "ds"), "--out", str(model), "--workers", "1"]) == 0
    err = capsys.readouterr().err
    assert ("train: the fine map: the exact map of the empty training scene on the quadrant x > 0, y > 0 of its "
            "20 x 20 bases (10 x 10; its quarter turns give the rest), on 1 worker(s)") in err
    assert json.loads(model.read_text())["empty"].get("fine") is not None
    assert main(["train", str(root / "ds"), "--out", str(model), "--workers", "1"]) == 0  # cached: no step
    assert "the fine map" not in capsys.readouterr().err


def test_a_verified_cdgt_above_the_empty_max_is_a_warning_naming_the_grid(capsys):
    """A CDGT at the chosen base above the ERS's denominator (the empty scene's largest at the bases of the
    grid's spacing within the arm's reach: a base between them that reaches more) is one warning line naming
    the grid's fields; a denominator of 0 prints the CDGT and no ERS, never `of 0`."""
    from ease_of_reach.cli import _verify_line, _warn_grid_below_verify
    from ease_of_reach.scene import load_default_scene

    scene = load_default_scene().model_copy(update={"grid": load_default_scene().grid.model_copy(
        update={"cells": 3, "spacing": 0.05})})
    _warn_grid_below_verify("s.yaml", scene, [{"cdgt": 12, "cdgt_max_empty": 15}])
    _warn_grid_below_verify("s.yaml", scene, [{"cdgt": 13, "cdgt_max_empty": 13}])
    assert capsys.readouterr().err == ""
    _warn_grid_below_verify("s.yaml", scene, [{"cdgt": 13, "cdgt_max_empty": 12}])
    err = capsys.readouterr().err.strip()
    assert err.startswith("ers: warning: s.yaml: grid.cells, grid.spacing: the exact check finds CDGT 13 at the "
                          "chosen base, more than the empty scene's largest (12, the ERS's denominator) at the bases "
                          "0.05 m apart within the arm's reach")
    assert len(err.splitlines()) == 1
    _warn_grid_below_verify("s.yaml", scene, [{"index": 0, "cdgt": 3, "cdgt_max_empty": 4},
                                              {"index": 1, "cdgt": 9, "cdgt_max_empty": 7}])  # several targets
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "grid.spacing: target 1: the exact check finds CDGT 9" in err[0]
    assert _verify_line("verify: ", {"cdgt": 12, "cdgt_max_empty": 15, "ers": 0.8}) == \
        "verify: exact CDGT 12 of 15 (ERS 0.80)"
    none = _verify_line("verify: ", {"cdgt": 0, "cdgt_max_empty": 0, "ers": 0.0})
    assert "of 0" not in none and "no ERS" in none and "grid.spacing" in none


def test_a_place_on_a_tiny_grid_is_verified_against_the_empty_max_over_the_arms_reach(tmp_path, monkeypatch, capsys):
    """`ers place --verify --cells 3` (the grid 0.1 m about the cup, the JACO reaching 0.96 m; a UR10 of
    docs/ARMS.md printed `exact CDGT 9 of 0`, the JACO `12 of 9 (ERS 1.33)`): the placement searches bases
    off the grid, so the check's denominator is the empty scene's largest CDGT at the bases of the grid's
    spacing within the arm's reach, the default grid's 15, and the ERS at most 1."""
    from ease_of_reach.cli import main

    monkeypatch.setenv("ERS_CACHE_DIR", str(tmp_path / "cache"))
    assert main(["place", "default", "--cells", "3", "--verify", "--no-progress", "--out", str(tmp_path / "p")]) == 0
    out = capsys.readouterr().out
    line = next(s for s in out.splitlines() if s.startswith("verify:"))
    m = re.match(r"verify: exact CDGT (\d+) of (\d+) \(ERS ([0-9.]+)\)", line)
    assert m, line
    assert int(m.group(2)) == 15 and int(m.group(1)) <= 15 and float(m.group(3)) <= 1.0
    v = json.loads((tmp_path / "p" / "place.json").read_text())["verify"]
    assert v["cdgt_max_empty"] == 15 and v["ers"] == v["cdgt"] / 15


def test_an_estimate_on_a_grid_no_base_of_which_reaches_is_a_warning_naming_the_grid(tmp_path, capsys):
    """`ers estimate` of a 3 x 3 grid 2 cm apart (every base within 2 cm of the cup: the arm reaches it from
    none) wrote a map of zeros and said nothing; obstacles that block every base are an answer, not this."""
    from ease_of_reach.cli import main

    assert main(["estimate", "default", "--cells", "3", "--spacing", "0.02", "--out", str(tmp_path / "e")]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].endswith(
        "default.yaml: grid.cells, grid.spacing, arm.base_height: from no base of the grid does the arm reach the "
        "target, even with nothing on the table: every ERS_est is 0 (the 3 x 3 cells 0.02 m apart reach 0.02 m "
        "from the target); a wider grid, or another arm.base_height")
    assert main(["estimate", "default", "--cells", "4", "--out", str(tmp_path / "f")]) == 0
    assert "from no base" not in capsys.readouterr().err


def test_a_grid_that_cuts_the_arms_ring_off_is_a_warning_naming_its_fields(tmp_path, capsys):
    from ease_of_reach.arm.model import get_arm
    from ease_of_reach.cli import _warn_ring_cut
    from ease_of_reach.scene import load_default_scene

    scene = load_default_scene()  # 20 x 20 cells 0.1 m apart: 0.95 m each way from the cup
    reach = get_arm("jaco").horizontal_reach(scene.table.height + 0.06 - scene.base_height)
    assert 0.7 < reach < get_arm("jaco").ik().reach_radius + 1e-9
    ring = np.zeros((20, 20), dtype=int)
    ring[5:15, 5:15] = 15
    ring[0, 0] = 1  # a corner just reached: not a ring cut off
    _warn_ring_cut("s.yaml", scene, ring)
    assert capsys.readouterr().err == ""
    ring[:, 0] = 12  # the arm reaches well from the grid's edge
    _warn_ring_cut("s.yaml", scene, ring)
    err = capsys.readouterr().err.strip()
    assert err.startswith("ers: warning: s.yaml: grid.cells, grid.spacing: the arm 'jaco' reaches the target from "
                          "the grid's edge (empty-scene CDGT up to 12 there, of 15)")
    assert f"the arm up to {reach:.2f} m" in err and "grid.cells" in err and len(err.splitlines()) == 1
    # the command: a 3 x 3 grid 0.3 m apart is all edge
    assert main(["exact", "default", "--cells", "3", "--spacing", "0.3", "--out", str(tmp_path / "e"), "--workers",
                 "1", "--no-progress", "--cache-dir", str(tmp_path / "cache")]) == 0
    assert "grid.cells, grid.spacing: the arm 'jaco' reaches the target from the grid's edge" in capsys.readouterr().err
    # the estimate's and the placement's files keep the warning they print (map.json's, place.json's warnings)
    import json

    for cmd, name in (("estimate", "map.json"), ("place", "place.json")):
        assert main([cmd, "default", "--cells", "8", "--out", str(tmp_path / cmd)]) == 0
        printed = [line for line in capsys.readouterr().err.splitlines() if "ring of bases is cut off" in line]
        kept = [w for w in json.loads((tmp_path / cmd / name).read_text())["warnings"] if "ring of bases" in w]
        assert len(printed) == 1 and kept and printed[0].endswith(kept[0])
    # ers estimate and ers place say it from the estimate: 8 x 8 cells 0.1 m apart (0.35 m each way) hold the
    # best cell on their edge; the default grid does not warn
    assert main(["estimate", "default", "--cells", "8", "--spacing", "0.1", "--out", str(tmp_path / "s")]) == 0
    err = capsys.readouterr().err
    assert "reaches the target from the grid's edge (ERS_est up to 0.80 there, of 0.80)" in err, err
    assert main(["estimate", "default", "--out", str(tmp_path / "d")]) == 0
    assert "grid's edge" not in capsys.readouterr().err
    # ers place takes --cells and --spacing too (a wider grid without a scene file of one's own), and says so
    assert main(["place", "default", "--cells", "8", "--spacing", "0.1", "--out", str(tmp_path / "p"),
                 "--no-progress"]) == 0
    err = capsys.readouterr().err
    assert "reaches the target from the grid's edge (ERS_est up to 0.80 there" in err and ": --cells 21)" in err, err
    assert json.loads((tmp_path / "p" / "place.json").read_text())["scene"]["grid"]["cells"] == 8


def test_an_arm_with_no_model_is_trained_for_once_on_first_use(user_arm, cache, tmp_path, capsys, monkeypatch):
    """``ers place`` of an arm file with no ``--model`` and no model shipped: the first run trains one
    (a dataset of ``training.AUTO_SAMPLES`` samples, then ``train``; said on stderr) and keeps it under the
    arm's identity in the cache; the next runs read it and train nothing, also with ``--model recheck``
    (the default's name), which refused before. (The dataset and training are
    stood in for by the fixture's model here; they have tests of their own.)"""
    import shutil

    from ease_of_reach import training
    from ease_of_reach.blocking import dataset

    root, f, model = user_arm
    kept = training.arm_model_path(str(f))
    assert kept.parent.parent == Path(os.environ["ERS_CACHE_DIR"]) / "models"
    assert kept != training.arm_model_path("jaco") and "myjaco" in kept.parent.name
    if kept.exists():
        kept.unlink()
    calls = []
    monkeypatch.setattr(dataset, "run_dataset", lambda out, config, **kw: calls.append(("dataset", config.samples)))

    def train(data, out, **kw):
        calls.append(("train", kw.get("fine")))
        Path(out).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(model, out)

    monkeypatch.setattr(training, "train", train)
    # the next runs: no --model, or the default's name (README: "no --model, or --model recheck")
    for k, model_arg in enumerate([[], [], ["--model", "recheck"], ["--model", "directional"]]):
        code = main(["place", "default", "--arm", str(f), *model_arg, "--out", str(tmp_path / f"p{k}")])
        err = capsys.readouterr().err
        assert code == 0, err
        assert ("training one once" in err) == (k == 0)
        assert json.loads((tmp_path / f"p{k}" / "place.json").read_text())["feasible"] is True
    assert calls == [("dataset", training.AUTO_SAMPLES), ("train", "lazy")]
    assert kept.is_file()


def test_an_interrupted_first_use_resumes_and_says_how_many_samples_are_done(user_arm, cache, tmp_path, capsys,
                                                                            monkeypatch):
    """A first use interrupted after some samples (their files and the manifest kept, as Ctrl-C leaves
    them): the next run says it resumes and how many samples are done (on a pipe no bar shows it), and
    resumes. (The dataset and training are stood in for, as in the test above.)"""
    import shutil

    from ease_of_reach import training
    from ease_of_reach.blocking import dataset

    root, f, model = user_arm
    kept = training.arm_model_path(str(f))
    if kept.exists():
        kept.unlink()
    data = kept.parent / "dataset"
    data.mkdir(parents=True, exist_ok=True)
    try:
        (data / "manifest.json").write_text("{}\n")
        fields = dict(distance=0.3, size=0.1, bearing=0.0, position=np.zeros(2), x=np.zeros(4), y=np.zeros(4),
                      cdgt=np.zeros((4, 4)), empty_cdgt=np.zeros((4, 4)), cdgt_max_empty=1,
                      blocking=np.zeros((4, 4)), seconds=1.0)
        for i in (0, 3):  # two finished samples
            dataset.write_sample(data, {"index": i, **fields})
        calls = []
        monkeypatch.setattr(dataset, "run_dataset", lambda out, config, **kw: calls.append(kw["resume"]))
        monkeypatch.setattr(training, "train", lambda data, out, **kw: shutil.copy(model, out))
        assert main(["place", "default", "--arm", str(f), "--out", str(tmp_path / "p")]) == 0
        err = capsys.readouterr().err
        assert f"resuming the interrupted training of 'myjaco': 2 of {training.AUTO_SAMPLES} samples already done" in err
        assert calls == [True]
    finally:
        shutil.rmtree(data)
        kept.unlink(missing_ok=True)


def test_an_arm_with_no_model_and_a_cache_it_cannot_write_is_one_line(user_arm, tmp_path, capsys, monkeypatch):
    """Before the minutes of training: a cache folder that cannot be written (here below a file) ends in
    one line naming the folder and what to do, exit 2, nothing written."""
    _, f, _ = user_arm
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    monkeypatch.setenv("ERS_CACHE_DIR", str(blocker))
    assert main(["place", "default", "--arm", str(f), "--out", str(tmp_path / "p")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "cannot keep a trained model for the arm 'myjaco'" in err and "ERS_CACHE_DIR" in err
    assert not (tmp_path / "p").exists()


def test_a_copy_of_an_arm_file_gets_the_same_fingers(tmp_path):
    """Which of the hand's geometries are fingers (they may touch the unpadded target) is read from the
    hand, not from the arm's name: a copy of ur5.yaml under another name has the UR5's two plates as
    fingers (no geometry of that hand is named a finger: its jaws are), and the JACO's are its named ones."""
    from ease_of_reach.arm.catalog import shipped_arms_dir
    from ease_of_reach.arm.contact import finger_mask, hand_geometries
    from ease_of_reach.arm.model import shared_arm

    f = tmp_path / "myur5.yaml"
    f.write_text((shipped_arms_dir() / "ur5.yaml").read_text().replace("name: ur5\n", "name: myur5\n"))

    def fingers(arm):
        g = hand_geometries(arm)
        return [arm.collision_model.geometryObjects[i].name for i, m in zip(g, finger_mask(arm, g)) if m]

    assert fingers(shared_arm(str(f))) == fingers(shared_arm("ur5")) == ["tool0_0", "tool0_1"]
    jaco = fingers(shared_arm("jaco"))
    assert len(jaco) == 4 and all("finger" in n for n in jaco)


def test_the_reach_grid_adds_only_lattice_points_within_the_reach():
    """``reach_grid`` widens a grid by the lattice's points within the arm's reach: the default 20 x 20 grid
    (its outer cells 0.95 m out, the JACO reaching 0.96 m) is left as it is (the next points, 1.05 m out,
    are beyond the reach: widening it to 22 x 22 cost a new target's first check over a second), a 3 x 3
    grid 5 cm apart grows to the odd lattice out to 0.95 m."""
    from ease_of_reach.arm.model import get_arm
    from ease_of_reach.exact.engine import reach_grid
    from ease_of_reach.grasps import grasp_point
    from ease_of_reach.scene import load_default_scene

    scene = load_default_scene()
    reach = get_arm(scene.arm.name).horizontal_reach(float(grasp_point(scene)[2]) - scene.base_height)
    assert 0.95 < reach < 1.05
    assert reach_grid(scene) is scene
    tiny = scene.model_copy(update={"grid": scene.grid.model_copy(update={"cells": 3, "spacing": 0.05})})
    got = reach_grid(tiny).grid
    assert got.spacing == 0.05 and got.cells % 2 == 1
    assert (got.cells - 1) / 2 * 0.05 <= reach < (got.cells + 1) / 2 * 0.05
