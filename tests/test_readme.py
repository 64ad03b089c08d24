"""Every ``ers`` command of the README's shell blocks runs and exits 0, as written but on small grids.

The commands are read from README.md itself (a new one is tested without touching this file); each
is changed only where it would take minutes: ``--cells 4`` on the commands that take it, 4 samples
for ``ers dataset``, a scene file with a 4 x 4 grid where the README's ``scene.yaml`` is the user's,
the view served for a second on a free port. Usage lines with placeholders (``SCENE``, ``DIR``,
``[...]``) are not commands. ``ers evaluate`` and ``ers dataset && ers train`` are marked slow.
"""

from __future__ import annotations

import re
import shlex
import socket
from pathlib import Path

import pytest
import yaml

from ease_of_reach.cli import main

README = Path(__file__).resolve().parents[1] / "README.md"
REPO = README.parent
SLOW = ("evaluate", "dataset", "train")


def readme_commands() -> list[list[str]]:
    """The ``ers`` commands of the README's ``sh`` blocks, in order, each as argv (``&&`` splits)."""
    blocks = re.findall(r"```sh\n(.*?)```", README.read_text(), flags=re.S)
    out = []
    for line in "\n".join(blocks).splitlines():
        line = line.split(" #", 1)[0].strip()
        for part in line.split("&&"):
            part = part.strip()
            if not part.startswith("ers ") or re.search(r"\b(SCENE|DIR|N|S|SECONDS)\b|\[", part):
                continue
            out.append(shlex.split(part)[1:])
    return out


def test_the_readme_has_commands_of_every_kind():
    names = {argv[0] for argv in readme_commands()}
    assert {"place", "estimate", "exact", "evaluate", "dataset", "train", "view", "report", "arms",
            "scene-from-points"} <= names


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def small(argv: list[str]) -> list[str]:
    """``argv`` on a small grid (see the module docstring)."""
    cmd, argv = argv[0], list(argv)
    if cmd in ("exact", "estimate", "dataset") and "--cells" not in argv:
        argv += ["--cells", "4"]
    if cmd == "dataset":
        argv[argv.index("--samples") + 1] = "4"
    if cmd == "view":
        argv += ["--port", str(_free_port()), "--no-exact", "--duration", "1"]
    return argv


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    """A user's folder: ``scene.yaml`` (the default scene on a 4 x 4 grid), ``scan.ply`` (a synthetic
    scan of it), and ``benchmarks/scenes/*.yaml`` (the repository's, on a 3 x 3 grid)."""
    import trimesh

    from ease_of_reach.scan import sample_scan
    from ease_of_reach.scene import load_default_scene

    d = tmp_path_factory.mktemp("readme")
    scene = load_default_scene().to_dict()
    scene["grid"] = {"cells": 4, "spacing": 0.2}
    (d / "scene.yaml").write_text(yaml.safe_dump(scene))
    trimesh.PointCloud(sample_scan(load_default_scene(), seed=1)).export(d / "scan.ply")
    (d / "benchmarks" / "scenes").mkdir(parents=True)
    for f in sorted((REPO / "benchmarks" / "scenes").glob("*.yaml")):
        s = yaml.safe_load(f.read_text())
        s["grid"] = {"cells": 3, "spacing": 0.3}
        (d / "benchmarks" / "scenes" / f.name).write_text(yaml.safe_dump(s))
    return d


def _run(argv: list[str], workdir: Path, monkeypatch, capsys) -> None:
    monkeypatch.chdir(workdir)
    expanded = []
    for a in argv:  # the shell's glob
        expanded += sorted(str(p.relative_to(workdir)) for p in workdir.glob(a)) if "*" in a else [a]
    code = main(expanded)
    err = capsys.readouterr().err
    assert code == 0, f"ers {' '.join(argv)}: exit {code}: {err}"


def test_the_readmes_fast_commands_run(workdir, monkeypatch, capsys, tmp_path):
    ran = []
    for argv in readme_commands():
        if argv[0] in SLOW:
            continue
        if argv[0] == "scene-from-points":  # it writes scene.yaml: the later commands read the scan's
            argv = [*argv[:argv.index("--out") + 1], "scan-scene.yaml", *argv[argv.index("--out") + 2:]]
        _run(small(argv), workdir, monkeypatch, capsys)
        ran.append(argv[0])
    assert {"place", "estimate", "exact", "view", "report", "arms", "scene-from-points"} <= set(ran)
    assert (workdir / "runs" / "place" / "report.html").is_file()


@pytest.mark.slow
def test_the_readmes_evaluate_and_training_commands_run(workdir, monkeypatch, capsys):
    ran = []
    for argv in readme_commands():
        if argv[0] in SLOW:
            _run(small(argv), workdir, monkeypatch, capsys)
            ran.append(argv[0])
    assert set(ran) == set(SLOW)
    assert (workdir / "models" / "jaco.json").is_file() and (workdir / "runs" / "eval" / "summary.md").is_file()


def readme_python_blocks() -> list[str]:
    """The README's ``python`` blocks, in order, as written."""
    return re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)


def _run_block(code: str, workdir: Path, name: str) -> str:
    """Run one README block as a script of its own (``python NAME.py`` in the user's folder: its worker
    processes start with spawn and import it again), the test's cache; its stdout."""
    import subprocess
    import sys

    script = workdir / f"{name}.py"
    script.write_text(code)
    r = subprocess.run([sys.executable, str(script)], cwd=workdir, capture_output=True, text=True, timeout=1200)
    assert r.returncode == 0, f"README python block {name}: exit {r.returncode}: {r.stderr[-2000:]}"
    return r.stdout


def test_the_readme_has_its_python_blocks():
    """The two blocks the tests below run: the robot's loop and the Python API, each guarded for spawn."""
    blocks = readme_python_blocks()
    assert len(blocks) == 2
    assert all('if __name__ == "__main__":' in b for b in blocks)
    assert "estimate_targets" in blocks[0] and "compute_exact" in blocks[1]


def test_the_readmes_robot_loop_block_runs(workdir):
    """The README's first Python block (the estimate, the directions' chances, several targets' maps, a
    placement) runs as written, on the user's ``scene.yaml`` (the default scene, 4 x 4 cells)."""
    _run_block(readme_python_blocks()[0], workdir, "robot_loop")


@pytest.mark.slow  # the counter's box is a new target and mount: its own 20 x 20 empty map first
def test_the_readmes_python_api_block_runs(workdir):
    """The README's Python API block runs as written: the exact map saved and drawn, a placement with its
    exact check, a new target's estimate, and what it prints (the best pose, its exact ERS, the counter's
    best base and ERS)."""
    out = _run_block(readme_python_blocks()[1], workdir, "python_api")
    assert (workdir / "map.json").is_file() and (workdir / "heatmap.png").is_file()
    lines = out.strip().splitlines()
    assert len(lines) == 2 and lines[0].startswith("Pose(x=")  # the best pose, then its exact ERS
    assert 0.0 < float(lines[0].rsplit(" ", 1)[1]) <= 1.0
    numbers = [float(v) for v in re.findall(r"-?\d+(?:\.\d+)?(?:e-?\d+)?", lines[1])]  # argmax_xy(), ers.max()
    assert len(numbers) == 3 and 0.0 < numbers[2] <= 1.0
