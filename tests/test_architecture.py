"""The import graph of ``src/ease_of_reach`` keeps docs/ARCHITECTURE.md's rules: no circle, and no
module imports a layer above its own (imports inside functions count: they are edges all the same;
those under ``if TYPE_CHECKING:``, for annotations, never run and do not)."""

from __future__ import annotations

import ast
from pathlib import Path

import ease_of_reach

ROOT = Path(ease_of_reach.__file__).resolve().parent

#: docs/ARCHITECTURE.md's layers, bottom up: a module imports only modules of its own layer or below.
LAYERS = [
    ["errors", "memo", "fileio", "datafile", "grasps", "blocking.training_scene"],
    ["shapes", "scene", "grid", "metrics", "target_maps", "arm.catalog", "room"],
    ["arm", "planning"],
    ["exact"],
    ["blocking"],
    ["estimate"],
    ["targets"],
    ["placement"],
    ["cli", "viewer", "report", "plots", "evaluate", "training", "model_figures", "scan", "__main__", "__init__"],
]


def layer(module: str) -> int:
    """The layer of ``module`` (dotted, relative to the package): the longest prefix that is listed."""
    best, depth = None, -1
    for i, names in enumerate(LAYERS):
        for name in names:
            if (module == name or module.startswith(name + ".")) and name.count(".") > depth:
                best, depth = i, name.count(".")
    assert best is not None, f"{module}: in no layer of docs/ARCHITECTURE.md (add it to LAYERS)"
    return best


def modules() -> dict[str, Path]:
    """Every module of the package, dotted (``blocking.body``; a package's ``__init__`` as its name)."""
    out = {}
    for path in ROOT.rglob("*.py"):
        parts = list(path.relative_to(ROOT).with_suffix("").parts)
        if parts[-1] == "__init__" and len(parts) > 1:
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def imports(module: str, path: Path, known: set[str]) -> set[str]:
    """The package's modules that ``module`` imports anywhere in its file (top level or in a function)."""
    package = module.split(".")[:-1] if path.name != "__init__.py" else module.split(".")
    if module == "__init__":
        package = []
    out = set()
    tree = ast.parse(path.read_text(), str(path))
    for node in ast.walk(tree):  # ``if TYPE_CHECKING:`` imports never run: not edges
        if isinstance(node, ast.If) and getattr(node.test, "id", getattr(node.test, "attr", None)) == "TYPE_CHECKING":
            node.body = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[:len(package) - (node.level - 1)] if node.level > 1 else package
                target = base + (node.module.split(".") if node.module else [])
            elif node.module and node.module.startswith("ease_of_reach"):
                target = node.module.split(".")[1:]
            else:
                continue
            names = [".".join(target + [a.name]) for a in node.names]
            hit = [n for n in names if n in known]
            out |= set(hit) if hit else {".".join(target)}
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name.startswith("ease_of_reach."):
                    out.add(a.name.split(".", 1)[1])
    return {m for m in out if m in known and m != module}


def graph() -> dict[str, set[str]]:
    mods = modules()
    return {m: imports(m, p, set(mods)) for m, p in mods.items()}


#: Edges that break the rules today, each to be removed with its fix (the test fails if one is fixed
#: and still listed, or if another appears).
KNOWN_UP: set[str] = set()
KNOWN_CIRCLES: set[str] = set()


def test_no_module_imports_a_layer_above_its_own() -> None:
    g = graph()
    up = {f"{m} -> {t}" for m, ts in g.items() for t in ts if layer(t) > layer(m)}
    assert up == KNOWN_UP, ("imports that run up a layer (docs/ARCHITECTURE.md), new: " + ", ".join(sorted(up - KNOWN_UP))
                            + "; fixed (drop from KNOWN_UP): " + ", ".join(sorted(KNOWN_UP - up)))


def test_no_import_circle() -> None:
    g = graph()
    state: dict[str, int] = {}
    path: list[str] = []
    circles = []

    def visit(m: str) -> None:
        state[m] = 1
        path.append(m)
        for t in sorted(g[m]):
            if state.get(t) == 1:
                circles.append(" -> ".join(path[path.index(t):] + [t]))
            elif t not in state:
                visit(t)
        path.pop()
        state[m] = 2

    for m in sorted(g):
        if m not in state:
            visit(m)
    assert set(circles) == KNOWN_CIRCLES, ("import circles, new: " + ", ".join(sorted(set(circles) - KNOWN_CIRCLES))
                                           + "; fixed (drop from KNOWN_CIRCLES): " + ", ".join(sorted(KNOWN_CIRCLES - set(circles))))


def test_the_graph_sees_local_imports() -> None:
    """The checker itself: a function-local relative import is an edge (body_of's import of the estimate
    was one), and a module with none has none."""
    g = graph()
    assert "blocking.body" in g["blocking.directional"]  # imported at the top
    assert "exact.cache" in g["blocking.body"]  # imported only inside functions
    assert g["errors"] == set()


def test_no_dates_in_the_code() -> None:
    """History lives in git and CHANGELOG.md, not in src/: no docstring or comment carries a date (a
    docstring states the contract; a figure that chose a value points to the doc that holds it)."""
    import re

    date = re.compile(r"\b20\d\d-[01]\d-[0-3]\d\b")
    hits = [f"{path.relative_to(ROOT)}:{i}" for path in sorted(ROOT.rglob("*.py"))
            for i, line in enumerate(path.read_text().splitlines(), start=1) if date.search(line)]
    assert not hits, "dates in src/ (history belongs in CHANGELOG.md): " + ", ".join(hits)
