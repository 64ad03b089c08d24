"""The held-out families (benchmarks/scenes/heldout*/) are what their generator draws from their seeds:
the frozen files reproduce, the JACO's families unchanged by the options added for other arms."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

BENCH = Path(__file__).resolve().parents[1] / "benchmarks"


@pytest.fixture
def make_heldout(monkeypatch):
    monkeypatch.syspath_prepend(str(BENCH))  # the script imports its neighbour make_scenes
    import make_heldout

    return make_heldout


@pytest.mark.parametrize("folder, options", [
    ("heldout2", {"seed_base": 6000}),
    ("heldout_ur5", {"seed_base": 7000, "arm": "ur5", "narrow": True, "cells": 12}),
    ("heldout_ur5b", {"seed_base": 7100, "arm": "ur5", "narrow": True, "cells": 12}),
])
def test_a_family_reproduces_from_its_seeds(make_heldout, folder, options):
    """Scenes 1 and 3 (one target; two) of a frozen family, drawn again, are its files byte for byte."""
    out = BENCH / "scenes" / folder
    for i in (1, 3):
        scene, header = make_heldout.make_heldout(i, make_heldout.COUNTS[i - 1], out=out, **options)
        assert (out / f"heldout{i:02d}.yaml").read_text() == header + "\n" + yaml.safe_dump(scene, sort_keys=False)


def test_the_ur5_family_is_the_ur5s_with_targets_its_plates_fit(make_heldout):
    """Every scene of heldout_ur5 and heldout_ur5b names the UR5 and its 12 x 12 grid, and every target is one of the
    narrow four, at most 5 cm across (the UR5's plates open 5.5 cm); the JACO's families name no arm."""
    narrow = [{k: v for k, v in t.items()} for t in make_heldout.NARROW_TARGETS]
    paths = [*sorted((BENCH / "scenes" / "heldout_ur5").glob("heldout*.yaml")),
             *sorted((BENCH / "scenes" / "heldout_ur5b").glob("heldout*.yaml"))]
    assert len(paths) == 24
    for path in paths:
        d = yaml.safe_load(path.read_text())
        assert d["arm"]["name"] == "ur5" and d["grid"] == {"cells": 12, "spacing": 0.1}, path.name
        targets = d["target"] if isinstance(d["target"], list) else [d["target"]]
        for t in targets:
            shape = {k: v for k, v in t.items() if k not in ("position", "yaw", "weight")}
            assert shape in narrow, (path.name, t)
            width = min(t["size"][:2]) if t.get("shape") == "box" else 2 * t["radius"]
            assert width <= 0.05
    for path in sorted((BENCH / "scenes" / "heldout2").glob("heldout*.yaml")):
        assert "name" not in (yaml.safe_load(path.read_text()).get("arm") or {}), path.name
