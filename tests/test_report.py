"""``ers report``: a self-contained HTML page of a run folder, loaded in a real headless Chromium."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import pytest

from ease_of_reach.cli import main
from ease_of_reach.report import build_report, run_kind, write_report

from conftest import CHROMIUM_FLAGS as _BASE_FLAGS, chromium  # noqa: E402

CHROMIUM_FLAGS = _BASE_FLAGS


def screenshot(url: str, out: Path, timeout: float = 60.0) -> None:
    exe = chromium()
    # Chromium's helper processes can still be writing into the profile when the browser has exited:
    # a profile left in /tmp is no failure of the page (a fresh-clone CI run once failed on that cleanup)
    with tempfile.TemporaryDirectory(prefix="ers-chromium-", ignore_cleanup_errors=True) as profile:
        cmd = [exe, *CHROMIUM_FLAGS, f"--user-data-dir={profile}", f"--screenshot={out}", url]
        subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, timeout=timeout, check=False)
    assert out.is_file() and out.stat().st_size > 0, f"chromium wrote no screenshot of {url}"


def distinct_colours(png: Path) -> int:
    from PIL import Image

    im = np.asarray(Image.open(png).convert("RGB"))
    return len(np.unique(im.reshape(-1, 3), axis=0))


@pytest.fixture(scope="module")
def estimate_run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("run") / "est"
    assert main(["estimate", "default", "--out", str(out)]) == 0
    return out


def test_report_of_estimate_run(estimate_run, capsys):
    assert run_kind(estimate_run) == "estimate"
    capsys.readouterr()
    assert main(["report", str(estimate_run)]) == 0
    out = estimate_run / "report.html"
    assert f"report: {out}" in capsys.readouterr().out
    text = out.read_text(encoding="utf-8")
    assert "data:image/png;base64," in text
    assert not re.search(r"(src|href)=['\"]https?:", text)  # nothing from the network
    m = json.loads((estimate_run / "map.json").read_text())
    ers = np.asarray(m["ers"])
    iy, ix = np.unravel_index(int(np.argmax(ers)), ers.shape)
    assert f"{float(ers.max()):.4g}" in text  # max ERS
    assert f"{m['x'][ix]:.4g}" in text and f"{m['y'][iy]:.4g}" in text  # best cell
    assert "20 × 20" in text
    assert "<pre class='scene'>" in text and "obstacles:" in text and "footprint:" in text
    assert not list(estimate_run.glob(".report.html.*"))  # atomic: no temporary left behind


def test_report_renders_in_chromium(estimate_run, tmp_path):
    chromium()
    html = tmp_path / "page.html"
    write_report(estimate_run, html)
    png = tmp_path / "report.png"
    screenshot(html.as_uri(), png)
    n = distinct_colours(png)
    assert n > 20, f"the report looks blank ({n} colours)"


def test_report_of_place_run(tmp_path):
    run = tmp_path / "place"
    assert main(["place", "default", "--out", str(run)]) == 0
    out = tmp_path / "elsewhere" / "p.html"
    assert main(["report", str(run), "--out", str(out)]) == 0
    text = out.read_text(encoding="utf-8")
    d = json.loads((run / "place.json").read_text())
    assert "Wheelchair placement" in text and "data:image/png;base64," in text
    assert f"{d['best']['x']:.4g}" in text and f"{d['best']['robust_ers']:.4g}" in text
    assert "Runners-up" in text


def test_report_of_evaluate_run(tmp_path, estimate_run):
    # A hand-made evaluate folder of the documented shape (the real command takes minutes).
    run = tmp_path / "ev"
    (run / "s1").mkdir(parents=True)
    png = (estimate_run / "heatmap.png").read_bytes()
    (run / "s1" / "figure6.png").write_bytes(png)
    (run / "s1" / "figure7.png").write_bytes(png)
    shutil.copy(estimate_run / "map.json", run / "s1" / "estimate.json")
    row = {"scene": "s1", "obstacles": 3, "are": 0.1234, "type1": 5, "type2": 2, "type3": 1,
           "placement_quality": 0.875}
    (run / "summary.json").write_text(json.dumps({"scenes": [row], "mean_are": 0.1234, "paper_are": [0.2]}))
    (run / "summary.md").write_text("| scene | ARE |\n|---|---|\n| s1 | 0.123 |\n")
    text = build_report(run)
    assert "Evaluation" in text and "0.1234" in text and "0.875" in text
    assert text.count("data:image/png;base64,") == 2
    assert "obstacles:" in text  # the scene from estimate.json


def test_not_a_run_folder(tmp_path, capsys):
    (tmp_path / "notes.txt").write_text("hello")
    assert main(["report", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("ers: error: ") and "not a run folder" in err and err.count("\n") == 1
    assert main(["report", str(tmp_path / "missing")]) == 2
    assert not (tmp_path / "report.html").exists()


def test_report_leaves_out_another_runs_grasps(tmp_path, capsys):
    """A folder an exact map was written to, then an estimate: the exact run's grasps.jsonl is not the
    estimate's, and the report says so (one warning) instead of counting it under the estimate."""
    from ease_of_reach.grid import ErsMap

    x = y = np.array([-0.05, 0.05])
    rec = lambda bx, by, st: json.dumps({"ix": 0, "iy": 0, "base_world": [bx, by, 0.75], "direction": 0,  # noqa: E731
                                         "status": st})
    (tmp_path / "grasps.jsonl").write_text("\n".join(rec(0.05, 0.05, "ok") for _ in range(3)) + "\n")
    ErsMap(kind="exact", x=x, y=y, ers=np.zeros((2, 2)), cdgt=np.zeros((2, 2), dtype=int)).save(tmp_path / "map.json")
    assert "Grasp outcomes (all cells" in build_report(tmp_path) and capsys.readouterr().err == ""
    ErsMap(kind="estimate", x=x, y=y, ers=np.zeros((2, 2))).save(tmp_path / "map.json")
    page = build_report(tmp_path)
    assert "Grasp outcomes (all cells" not in page and "is left out" in page
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "grasps.jsonl: not this map's grasps" in err
    (tmp_path / "grasps.jsonl").write_text(rec(0.35, 0.05, "ok") + "\n")  # an exact map's, of other cells
    ErsMap(kind="exact", x=x, y=y, ers=np.zeros((2, 2)), cdgt=np.zeros((2, 2), dtype=int)).save(tmp_path / "map.json")
    assert "is left out" in build_report(tmp_path)
