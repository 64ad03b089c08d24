"""Tests of the ``ers`` command line: error handling (exit 2, one line, nothing written) and a tiny run."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from ease_of_reach import __version__
from ease_of_reach.cli import main
from ease_of_reach.exact import STATUSES
from ease_of_reach.grasps import N_DIRECTIONS
from ease_of_reach.scene import default_scene_path

ERS = Path(sys.executable).parent / "ers"


def run_ers(*args: str, cwd: Path | None = None, timeout: float = 600) -> subprocess.CompletedProcess:
    """Run the installed console script (falls back to ``python -m ease_of_reach``)."""
    cmd = [str(ERS)] if ERS.exists() else [sys.executable, "-m", "ease_of_reach"]
    return subprocess.run([*cmd, *args], capture_output=True, text=True, cwd=cwd, timeout=timeout)


def files_in(folder: Path) -> list[str]:
    """Every file (hidden ones included) under folder; [] if it does not exist."""
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*")) if folder.exists() else []


def default_data() -> dict:
    return yaml.safe_load(default_scene_path().read_text())


# ---------------------------------------------------------------------------------------------
# Bad scene files: exit 2, one line naming file and field, no traceback, no output files.
# ---------------------------------------------------------------------------------------------


def _write_bad_scenes(tmp_path: Path) -> dict[str, tuple[Path, str]]:
    """name -> (scene path, text the error line must contain besides the path)."""
    cases: dict[str, tuple[Path, str]] = {}
    missing = tmp_path / "missing.yaml"
    cases["missing"] = (missing, "cannot read file")

    malformed = tmp_path / "malformed.yaml"
    malformed.write_text("table: {height: 0.75\ntarget: [\n")
    cases["malformed"] = (malformed, "invalid YAML")

    unknown = tmp_path / "unknown.yaml"
    data = default_data()
    data["table"]["colour"] = "red"
    unknown.write_text(yaml.safe_dump(data))
    cases["unknown"] = (unknown, "table.colour")

    nan = tmp_path / "nan.yaml"
    data = default_data()
    data["obstacles"][1]["radius"] = float("nan")
    nan.write_text(yaml.safe_dump(data))  # written as .nan
    cases["nan"] = (nan, "obstacles[1].radius")
    return cases


@pytest.mark.parametrize("case", ["missing", "malformed", "unknown", "nan"])
def test_bad_scene_subprocess(tmp_path: Path, case: str) -> None:
    scene, field = _write_bad_scenes(tmp_path)[case]
    out = tmp_path / "out"
    r = run_ers("exact", str(scene), "--out", str(out), "--workers", "1", "--no-progress",
                "--cache-dir", str(tmp_path / "cache"))
    assert r.returncode == 2, r.stderr
    assert "Traceback" not in r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert lines[0].startswith("ers: error: ")
    assert str(scene) in lines[0]
    assert field in lines[0]
    assert r.stdout == ""
    assert files_in(out) == []


@pytest.mark.parametrize("case", ["missing", "malformed", "unknown", "nan"])
def test_bad_scene_in_process(tmp_path: Path, case: str, capsys: pytest.CaptureFixture) -> None:
    scene, field = _write_bad_scenes(tmp_path)[case]
    out = tmp_path / "out"
    out.mkdir()
    code = main(["exact", str(scene), "--out", str(out), "--workers", "1", "--no-progress"])
    captured = capsys.readouterr()
    assert code == 2
    assert captured.err.count("\n") == 1 and captured.err.startswith("ers: error: ")
    assert str(scene) in captured.err and field in captured.err
    assert "Traceback" not in captured.err
    assert files_in(out) == []


def test_overlapping_obstacles_name_field(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    data = default_data()
    data["obstacles"][0]["position"] = [0.02, 0.0]  # on top of the cup
    scene = tmp_path / "overlap.yaml"
    scene.write_text(yaml.safe_dump(data))
    assert main(["exact", str(scene), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "obstacles[0]" in err and "overlaps the target" in err
    assert files_in(tmp_path / "out") == []


# ---------------------------------------------------------------------------------------------
# Bad options.
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "option, value",
    [
        ("--cells", "0"),
        ("--cells", "2.5"),
        ("--spacing", "-1"),
        ("--spacing", "0"),
        ("--spacing", "inf"),
        ("--workers", "0"),
        ("--workers", "many"),
        ("--planning-time", "nan"),
        ("--planning-time", "-0.5"),
        ("--seed", "-1"),
    ],
)
def test_bad_numeric_option(tmp_path: Path, capsys: pytest.CaptureFixture, option: str, value: str) -> None:
    out = tmp_path / "out"
    code = main(["exact", "default", "--out", str(out), f"{option}={value}"])
    err = capsys.readouterr().err
    assert code == 2
    assert f"argument {option}" in err
    assert "Traceback" not in err
    assert not out.exists()


def test_bad_option_subprocess(tmp_path: Path) -> None:
    r = run_ers("exact", "default", "--out", str(tmp_path / "out"), "--cells", "0")
    assert r.returncode == 2
    assert "argument --cells" in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "out").exists()


def test_unknown_option_shows_the_commands_usage(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    assert main(["place", "default", "--frobnicate", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("usage: ers place ") and err.strip().endswith("ers place: error: unrecognized arguments: --frobnicate")
    assert not (tmp_path / "o").exists()
    assert main(["--frobnicate", "place", "default", "--out", str(tmp_path / "o")]) == 2  # before it: the top level's
    err = capsys.readouterr().err
    assert err.startswith("usage: ers [") and err.strip().endswith("ers: error: unrecognized arguments: --frobnicate")


def test_out_is_a_file(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    f = tmp_path / "not_a_dir"
    f.write_text("keep me")
    assert main(["exact", "default", "--out", str(f)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(f) in err and "not a directory" in err
    assert f.read_text() == "keep me"
    assert main(["exact", "default", "--out", str(f / "sub")]) == 2
    assert "not a directory" in capsys.readouterr().err


def test_missing_arguments_and_version(capsys: pytest.CaptureFixture) -> None:
    assert main([]) == 2
    assert main(["exact", "default"]) == 2  # --out is required
    assert "--out" in capsys.readouterr().err
    assert main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"ers {__version__}"


def test_python_dash_m_version() -> None:
    r = subprocess.run([sys.executable, "-m", "ease_of_reach", "--version"], capture_output=True, text=True)
    assert r.returncode == 0 and r.stdout.strip() == f"ers {__version__}"


def test_write_failure_leaves_nothing(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                      capsys: pytest.CaptureFixture) -> None:
    """If rendering the heatmap fails after map.json and grasps.jsonl were rendered, no file appears."""
    import ease_of_reach.cli as cli
    import ease_of_reach.plots as plots
    from ease_of_reach.exact import ExactResult
    from ease_of_reach.grid import ErsMap

    n = 2
    fake = ExactResult(
        map=ErsMap(kind="exact", x=np.arange(n) * 0.1, y=np.arange(n) * 0.1, ers=np.zeros((n, n)),
                   cdgt=np.zeros((n, n), dtype=int), cdgt_max_empty=1),
        records=[], empty_cdgt=np.zeros((n, n), dtype=int), empty_from_cache=True, base_z=0.75,
    )
    monkeypatch.setattr("ease_of_reach.exact.compute_exact", lambda *a, **k: fake)

    def boom(*a, **k):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(plots, "plot_heatmap", boom)
    out = tmp_path / "out"
    assert cli.main(["exact", "default", "--out", str(out), "--cells", "2", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "No space left on device" in err
    assert files_in(out) == []


def test_interrupt_leaves_nothing(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                  capsys: pytest.CaptureFixture) -> None:
    import ease_of_reach.cli as cli

    def interrupted(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr("ease_of_reach.exact.compute_exact", interrupted)
    out = tmp_path / "out"
    assert cli.main(["exact", "default", "--out", str(out), "--no-progress"]) == 130
    assert capsys.readouterr().err.strip() == "ers: interrupted"
    assert files_in(out) == []


# ---------------------------------------------------------------------------------------------
# A tiny end-to-end run (4 x 4 cells, one worker).
# ---------------------------------------------------------------------------------------------


def test_exact_end_to_end(tmp_path: Path) -> None:
    data = default_data()
    data["grid"] = {"cells": 4, "spacing": 0.2}
    scene = tmp_path / "scene.yaml"
    scene.write_text(yaml.safe_dump(data))
    out = tmp_path / "run"
    # A short planning budget keeps this test at ~10 s (it computes the empty-scene map, then the scene).
    r = run_ers("exact", str(scene), "--out", str(out), "--workers", "1", "--no-progress",
                "--planning-time", "0.2", "--cache-dir", str(tmp_path / "cache"))
    assert r.returncode == 0, r.stderr
    assert "Traceback" not in r.stderr
    assert sorted(files_in(out)) == ["grasps.jsonl", "heatmap.png", "map.json"]  # no temporary files left
    for name in ("map.json", "grasps.jsonl", "heatmap.png"):
        assert str(out / name) in r.stdout
    assert "best cell" in r.stdout and "max CDGT" in r.stdout

    m = json.loads((out / "map.json").read_text())
    assert m["kind"] == "exact"
    assert len(m["x"]) == 4 and len(m["y"]) == 4
    ers = np.asarray(m["ers"], dtype=float)
    cdgt = np.asarray(m["cdgt"])
    assert ers.shape == (4, 4) and cdgt.shape == (4, 4)
    assert np.all((ers >= 0) & (ers <= 1))
    assert cdgt.dtype.kind == "i" and np.all((cdgt >= 0) & (cdgt <= N_DIRECTIONS))
    assert 0 < m["cdgt_max_empty"] <= N_DIRECTIONS
    assert np.allclose(ers, cdgt / m["cdgt_max_empty"])
    assert len(m["directions"]) == N_DIRECTIONS
    assert m["options"]["planning_time"] == 0.2 and m["seed"] == 0
    assert list((tmp_path / "cache").glob("empty-*.npz"))  # the empty-scene map went to --cache-dir

    lines = (out / "grasps.jsonl").read_text().splitlines()
    assert len(lines) == 4 * 4 * N_DIRECTIONS
    ok = np.zeros((4, 4), dtype=int)
    seen = set()
    for line in lines:
        g = json.loads(line)
        assert g["status"] in STATUSES
        assert 0 <= g["ix"] < 4 and 0 <= g["iy"] < 4 and 0 <= g["direction"] < N_DIRECTIONS
        assert len(g["base_world"]) == 3
        seen.add((g["ix"], g["iy"], g["direction"]))
        if g["status"] == "ok":
            ok[g["iy"], g["ix"]] += 1
            assert len(g["q"]) == 6
            assert len(g["path"]) >= 2 and all(len(row) == 6 for row in g["path"])
            assert np.allclose(g["path"][-1], g["q"])
        else:
            assert "q" not in g and "path" not in g
    assert len(seen) == 4 * 4 * N_DIRECTIONS
    assert np.array_equal(ok, cdgt)

    png = (out / "heatmap.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"


def test_plot_heatmap_atomic(tmp_path: Path) -> None:
    from ease_of_reach.grid import ErsMap
    from ease_of_reach.plots import cell_edges, plot_heatmap
    from ease_of_reach.scene import load_default_scene

    scene = load_default_scene()
    x, y = scene.grid_xy()
    rng = np.random.default_rng(0)
    m = ErsMap(kind="exact", x=x, y=y, ers=rng.random((len(y), len(x))))
    path = plot_heatmap(m, scene, tmp_path / "h.png", title="test")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert files_in(tmp_path) == ["h.png"]
    assert np.allclose(cell_edges(np.array([0.0, 0.1, 0.2])), [-0.05, 0.05, 0.15, 0.25])
    assert np.allclose(cell_edges(np.array([1.0]), 0.2), [0.9, 1.1])


def test_evaluate_names_two_scenes_of_one_file_name_apart(tmp_path):
    # docrun/scene.yaml and docrun/sc/scene.yaml: two folders (one had overwritten the other), each named
    # after as many parent folders as tell them apart; the same file twice: a count
    from ease_of_reach.evaluate import scene_names

    a, b = tmp_path / "docrun" / "scene.yaml", tmp_path / "docrun" / "sc" / "scene.yaml"
    assert scene_names([a, b, tmp_path / "other.yaml"]) == ["docrun_scene", "sc_scene", "other"]
    assert scene_names([a, a]) == ["scene", "scene-2"]
    assert scene_names([tmp_path / "p" / "a" / "x.yaml", tmp_path / "q" / "a" / "x.yaml"]) == ["p_a_x", "q_a_x"]
    # a repeat's count never takes another file's name; files of one folder told apart by their suffix
    assert scene_names([a, a, tmp_path / "b" / "scene-2.yaml"]) == ["scene", "scene-3", "scene-2"]
    assert scene_names([tmp_path / "d" / "s.yaml", tmp_path / "d" / "s.json"]) == ["s_yaml", "s_json"]


def test_exact_draws_no_bar_into_a_log_file(tmp_path, capsys):
    # stderr redirected (here: captured, not a terminal): the summary and the lines, no bar's carriage returns
    assert main(["exact", "default", "--cells", "3", "--spacing", "0.3", "--out", str(tmp_path / "e"), "--workers",
                 "1", "--cache-dir", str(tmp_path / "cache")]) == 0
    captured = capsys.readouterr()
    assert "\r" not in captured.err and "cell/s" not in captured.err and "map:" in captured.out


@pytest.mark.slow
def test_estimate_cache_dir_keeps_a_new_targets_maps_there(tmp_path: Path, monkeypatch) -> None:
    """``ers estimate --cache-dir DIR``: a target never seen computes its own empty map into DIR (as
    $ERS_CACHE_DIR would), and the process's own setting is back afterwards."""
    import yaml

    from ease_of_reach.scene import load_default_scene

    d = load_default_scene().to_dict()
    d["target"] = {"position": [0.0, 0.0], "radius": 0.035, "height": 0.125}
    d["grid"] = {"cells": 20, "spacing": 0.1}
    (tmp_path / "s.yaml").write_text(yaml.safe_dump(d))
    before = os.environ.get("ERS_CACHE_DIR")
    assert main(["estimate", str(tmp_path / "s.yaml"), "--out", str(tmp_path / "o"), "--cache-dir",
                 str(tmp_path / "c"), "--no-progress"]) == 0
    assert any(p.name.startswith("empty-") for p in (tmp_path / "c").iterdir())
    assert os.environ.get("ERS_CACHE_DIR") == before
