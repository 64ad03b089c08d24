"""The process's caches: every one registered and bounded (memo.py), none of its own kind elsewhere."""

import ast
from pathlib import Path

import numpy as np
import pytest

from ease_of_reach import memo

SRC = Path(__file__).resolve().parents[1] / "src" / "ease_of_reach"


def _decorator_names(tree: ast.AST):
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            for d in node.decorator_list:
                target = d.func if isinstance(d, ast.Call) else d
                yield node.name, ast.unparse(target)


def test_no_cache_outside_the_registry():
    """No functools.lru_cache / functools.cache anywhere in src/ but memo.py: a new cache is registered."""
    found = []
    for path in SRC.rglob("*.py"):
        if path.name == "memo.py":
            continue
        tree = ast.parse(path.read_text())
        for fn, name in _decorator_names(tree):
            if name.split(".")[-1] in ("lru_cache", "cache"):
                found.append(f"{path.relative_to(SRC)}:{fn} ({name})")
        for node in ast.walk(tree):
            if isinstance(node, ast.Attribute) and node.attr in ("lru_cache",):
                found.append(f"{path.relative_to(SRC)}: {ast.unparse(node)}")
            # a cache written into another object's __dict__ (the old IK memo's way; an object's own derived
            # values in its own __dict__ live and die with it)
            if (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr == "setdefault"
                    and isinstance(node.func.value, ast.Attribute) and node.func.value.attr == "__dict__"
                    and not (isinstance(node.func.value.value, ast.Name) and node.func.value.value.id == "self")):
                found.append(f"{path.relative_to(SRC)}: {ast.unparse(node)}")
    assert not found, "caches outside ease_of_reach.memo: " + ", ".join(found)


def test_every_registered_function_is_listed_bounded_and_cleared():
    import ease_of_reach.arm.opening  # noqa: F401  (registers its caches)
    import ease_of_reach.grasps as grasps

    grasps.approach_directions()
    rows = {r["name"]: r for r in memo.describe() if r["kind"] is None}
    assert "grasps._approach_directions" in rows and "arm.opening.hand_opening" in rows
    assert all(r["bound"] and r["bound"] > 0 and r["what"] for r in rows.values())
    assert rows["grasps._approach_directions"]["entries"] == 1
    memo.clear_all()
    rows = {r["name"]: r for r in memo.describe() if r["kind"] is None}
    assert rows["grasps._approach_directions"]["entries"] == 0
    np.testing.assert_allclose(np.linalg.norm(grasps.approach_directions(), axis=1), 1.0)


def test_cached_refuses_a_second_name_and_an_unbounded_cache():
    with pytest.raises(ValueError, match="already registered"):
        memo.cached("grasps._approach_directions", 1, "again")(lambda: 0)
    with pytest.raises(ValueError, match="bounded"):
        memo.cached("test.unbounded", 0, "none")(lambda: 0)


def test_memo_bounds_entries_and_bytes_least_recently_used_first():
    m = memo.Memo({"a": 3, "big": 10}, max_bytes={"big": 2500}, name="test memo")
    for k in range(4):
        m.put("a", k, k)
    assert m.size("a") == 3 and m.peek("a", 0) is None and m.peek("a", 3) == 3
    m.put("big", "x", np.zeros(100))  # 800 bytes
    m.put("big", "y", np.zeros(100))
    m.peek("big", "x")  # x now the most recent
    m.put("big", "z", np.zeros(150))  # 1200 bytes: 2800 > 2500, y goes
    assert m.peek("big", "y") is None and m.peek("big", "x") is not None and m.bytes_held("big") == 2000
    m.put("big", "x", np.zeros(10))  # replacing an entry counts its new size
    assert m.bytes_held("big") == 1280
    listed = [r for r in memo.describe() if r["name"] == "test memo"]
    assert {r["kind"] for r in listed} == {"a", "big"}
    assert next(r for r in listed if r["kind"] == "big")["max_bytes"] == 2500
    memo.clear_all()
    assert m.size("a") == 0 and m.bytes_held("big") == 0
    with pytest.raises(ValueError, match="without a bound"):
        memo.Memo({"a": 1}, max_bytes={"b": 1})


def test_the_engine_and_body_caches_are_listed():
    """The exact engine's IK answers, an evaluator's homes and the body check's obstacles are Memo kinds."""
    from ease_of_reach.exact import ExactOptions
    from ease_of_reach.exact.evaluator import CellEvaluator
    from ease_of_reach.scene import load_default_scene

    scene = load_default_scene()
    ev = CellEvaluator(scene, ExactOptions())
    try:
        ev.solve_cell(ev.base_world(-0.35, 0.05))
        ev.home(ev.base_world(-0.35, 0.05))
        rows = [(r["name"], r["kind"]) for r in memo.describe()]
        assert ("exact evaluator", "home") in rows and ("exact engine IK (jaco)", "columns") in rows
        mine = [r for r in memo.describe() if r["kind"] == "columns"
                and r["name"] == f"exact engine IK ({ev.arm.arm.name})" and r["entries"] > 0]
        assert mine and all(0 < r["bytes"] <= r["max_bytes"] for r in mine)
    finally:
        ev.close()
