"""docs/ARMS.md's worked example, read from the page itself: the UR3 arm file it prints, the UR10 it
derives from it in words, and its ``bottle.yaml`` load and give the lines the page shows (a new user
writes these files from the page alone; a field renamed in the code, or a line of ``ers arms``
changed, fails here rather than in a user's first try)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from ease_of_reach.cli import main

ARMS = Path(__file__).resolve().parents[1] / "docs" / "ARMS.md"


def _block_after(text: str, marker: str, lang: str = "yaml") -> str:
    """The first fenced block of ``lang`` after ``marker`` in ``text``."""
    i = text.index(marker)
    return re.search(rf"```{lang}\n(.*?)```", text[i:], flags=re.S).group(1)


@pytest.fixture
def doc_files(tmp_path, monkeypatch):
    """``(folder, page text)``: ur3.yaml, ur10.yaml and bottle.yaml written as the page says, an empty cache."""
    monkeypatch.setenv("ERS_CACHE_DIR", str(tmp_path / "cache"))
    # the arm files this process reads are kept in the environment (catalog.read_arm_files): restored
    # afterwards, so that no later test finds the page's 'ur3' by its name
    from ease_of_reach.arm.catalog import ARM_FILES_ENV

    monkeypatch.setenv(ARM_FILES_ENV, "{}")
    text = ARMS.read_text()
    ur3 = _block_after(text, "A UR3 with its gripper (`ur3.yaml`):")
    (tmp_path / "ur3.yaml").write_text(ur3)
    # "the same with `name: ur10`, `description: ...` and `urdf: ...`": each field the sentence names replaced
    sentence = text[text.index("A UR10 with its bare flange (`ur10.yaml`): the same with"):].split("\n\n")[0]
    ur10 = ur3
    for field, value in re.findall(r"`(name|description|urdf): ([^`]+)`", sentence):
        ur10, n = re.subn(rf"^{field}: .*$", f"{field}: {value}", ur10, flags=re.M)
        assert n == 1, field
    (tmp_path / "ur10.yaml").write_text(ur10)
    (tmp_path / "bottle.yaml").write_text(_block_after(text, "`bottle.yaml` (a scene's arm file is found"))
    monkeypatch.chdir(tmp_path)
    return tmp_path, text


def test_the_pages_arm_files_give_the_lines_the_page_shows(doc_files, capsys):
    _, text = doc_files
    assert main(["arms", "ur3.yaml", "ur10.yaml"]) == 0
    got = {line.split(":", 1)[0]: line for line in capsys.readouterr().out.splitlines()}
    shown = _block_after(text, "### 2. Check it: `ers arms ur3.yaml ur10.yaml`", "")
    for line in shown.splitlines():
        name = line.split(":", 1)[0]
        if name not in ("ur3", "ur10"):
            continue
        # everything up to the models (the page abbreviates the UR10's), and the description at the end
        assert got[name].split(", models:")[0] == line.split(", models:")[0]
        assert got[name].rsplit("; ", 1)[1] == line.rsplit("; ", 1)[1]
        assert "models: none shipped" in got[name]


def test_the_pages_bottle_scene_names_its_arm_file_and_the_default_cup_is_refused(doc_files, capsys):
    from ease_of_reach.scene import load_scene

    folder, _ = doc_files
    scene = load_scene(folder / "bottle.yaml")
    assert Path(scene.arm.name).resolve() == (folder / "ur3.yaml").resolve()
    # "`ers exact default --arm ur3.yaml` exits 2 saying so": one line, naming the field and the opening
    assert main(["exact", "default", "--arm", "ur3.yaml", "--out", str(folder / "e"), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "target.radius" in err and "0.055 m" in err
    assert not (folder / "e").exists()
