"""The optional extras: `make demo`'s path needs none of them, and each command that does says which."""

import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

BLOCK = """
import sys
class _Block:
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in {"dask", "distributed", "viser", "sklearn"}:
            raise ImportError(f"blocked for the test: {name}")
sys.meta_path.insert(0, _Block())
"""


def _extras() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"]


def test_the_heavy_single_command_dependencies_are_extras():
    core = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["dependencies"]
    names = {r.split("==")[0].lower() for r in core}
    assert not names & {"dask", "distributed", "viser", "scikit-learn"}
    extras = _extras()
    assert {r.split("==")[0] for r in extras["cluster"]} == {"dask", "distributed"}
    assert [r.split("==")[0] for r in extras["view"]] == ["viser"]


def test_the_demo_runs_without_any_extra(tmp_path):
    """`ers place default --verify` on a 4 x 4 grid, with dask, distributed, viser and sklearn unimportable."""
    code = BLOCK + "from ease_of_reach.cli import main; sys.exit(main(sys.argv[1:]))"
    env_cache = tmp_path / "cache"
    r = subprocess.run([sys.executable, "-c", code, "place", "default", "--out", str(tmp_path / "out")],
                       capture_output=True, text=True, timeout=600,
                       env={**__import__("os").environ, "ERS_CACHE_DIR": str(env_cache)})
    assert r.returncode == 0, r.stderr
    assert "place: park the wheelchair" in r.stdout
    assert (tmp_path / "out" / "place.json").is_file()


def test_a_scan_becomes_a_scene_without_scikit_learn(tmp_path):
    """`ers scene-from-points` with sklearn unimportable (its RANSAC and DBSCAN are the package's own)."""
    import trimesh

    from ease_of_reach.scan import sample_scan
    from ease_of_reach.scene import load_default_scene

    trimesh.PointCloud(sample_scan(load_default_scene(), spacing=0.01, seed=1)).export(tmp_path / "scan.ply")
    code = BLOCK + "from ease_of_reach.cli import main; sys.exit(main(sys.argv[1:]))"
    r = subprocess.run([sys.executable, "-c", code, "scene-from-points", str(tmp_path / "scan.ply"), "--target", "0,0",
                        "--out", str(tmp_path / "scene.yaml")], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert "target: radius 0.04" in r.stdout and (tmp_path / "scene.yaml").is_file()


@pytest.mark.parametrize("argv, extra", [
    (["view", "default", "--no-block", "--duration", "0.1"], "view"),
    (["dataset", "--samples", "2", "--cells", "2", "--scheduler", "local", "--out", "{out}"], "cluster"),
])
def test_a_command_without_its_extra_names_it(tmp_path, argv, extra):
    argv = [a.replace("{out}", str(tmp_path / "ds")) for a in argv]
    code = BLOCK + "from ease_of_reach.cli import main; sys.exit(main(sys.argv[1:]))"
    r = subprocess.run([sys.executable, "-c", code, *argv], capture_output=True, text=True, timeout=300,
                       env={**__import__("os").environ, "ERS_CACHE_DIR": str(tmp_path / "cache")})
    assert r.returncode == 2, (r.stdout, r.stderr)
    assert f"ease_of_reach[{extra}]" in r.stderr and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
