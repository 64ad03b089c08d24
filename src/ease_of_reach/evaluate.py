"""The paper's evaluation: exact vs estimated maps of a collection of scenes (Table 1, Figures 6–7).

For each scene: the exact map (:func:`~ease_of_reach.exact.compute_exact`), the estimate
(:func:`~ease_of_reach.estimate.estimate`), the ARE and the Type 1/2/3 counts
(:mod:`~ease_of_reach.metrics`), and the placement quality: the exact ERS at the arm base chosen from
the estimate (:func:`~ease_of_reach.placement.place`, checked by
:func:`~ease_of_reach.exact.verify_bases`) divided by the best exact ERS over the grid cells where the
wheelchair can put its arm base. An exact map already in the output folder for the same scene,
settings, seed and engine version is reused (an interrupted evaluation resumes; a new model is
evaluated in seconds). Writes per scene ``<name>/exact.json``, ``<name>/estimate.json``,
``<name>/figure6.png``, ``<name>/figure7.png``, and ``summary.json`` and ``summary.md`` for all.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from .fileio import atomic_write_text

#: The paper's Table 1: ARE per scene (obstacle counts 3, 3, 2, 2, 4, 4, 8).
PAPER_ARE = (0.086, 0.091, 0.085, 0.039, 0.128, 0.106, 0.206)

#: How far (m) :func:`shifted` moves an obstacle per call: far below any effect on a verdict, enough
#: to make it a new obstacle to every memo of the estimate (they key on the obstacle's exact numbers).
SHIFT = 1e-7
_shifts = [0]


def shifted(scene, which=None):
    """``scene`` with the obstacles ``which`` (indices; None: all) moved along x by a distance no earlier
    call used (a multiple of :data:`SHIFT`, m): a scene no memo of the estimate has seen, with the same
    work. Obstacles without a ``position`` (point clouds, which no memo keeps) stay."""
    _shifts[0] += 1
    dx = _shifts[0] * SHIFT
    obs = [o.model_copy(update={"position": (o.position[0] + dx, o.position[1])})
           if hasattr(o, "position") and (which is None or i in which) else o
           for i, o in enumerate(scene.obstacles)]
    return scene.model_copy(update={"obstacles": type(scene.obstacles)(obs)})


def estimate_timings(scene, model=None, repeat: int = 5) -> dict:
    """What one estimate of ``scene`` costs a user whose process has already estimated once (the model
    loaded, the arm's grasp checker built), in seconds, the median of ``repeat`` timed calls each:

    * ``new_scene``: a scene no memo has seen (every obstacle moved by :func:`shifted`);
    * ``same_scene``: the same scene again (every memo of it warm);
    * ``one_moved``: the previous scene with one obstacle moved (the others memoised; None without
      obstacles), what a viewer or a robot's loop pays.
    """
    from .estimate import estimate

    estimate(shifted(scene), model)  # the process's first call: loading and building, not timed here

    def median(scenes):
        out = []
        for sc in scenes:
            t = time.perf_counter()
            estimate(sc, model)
            out.append(time.perf_counter() - t)
        return float(np.median(out))

    new = median(shifted(scene) for _ in range(repeat))
    estimate(scene, model)
    same = median(scene for _ in range(repeat))
    moved = None
    if scene.obstacles:
        base = shifted(scene)
        estimate(base, model)

        moved = median(shifted(base, which={0}) for _ in range(repeat))
    return {"new_scene": new, "same_scene": same, "one_moved": moved}


def feasible_cells(scene, exact_map, placement_options=None) -> np.ndarray:
    """(ny, nx) whether the wheelchair can put its arm base at each cell centre (some yaw)."""
    from .placement import PlacementOptions, free_yaws

    X, Y = np.meshgrid(np.asarray(exact_map.x, float), np.asarray(exact_map.y, float))
    base = np.stack([X.ravel(), Y.ravel()], -1)
    return free_yaws(scene, base, placement_options or PlacementOptions()).any(axis=1).reshape(X.shape)


def _reusable_exact(path: Path, scene, options, seed: int):
    """A previous run's exact map of the same scene, settings, seed, engine, arm (file and URDF) and
    library versions, or None."""
    from .errors import ErsError
    from .exact import ENGINE_VERSION
    from .grid import ErsMap

    if not path.is_file():
        return None
    try:
        m = ErsMap.load(path)
    except ErsError:
        return None
    from .arm.catalog import describe_arm
    from .exact import library_versions

    same = (m.kind == "exact" and m.meta.get("scene") == scene.to_dict() and m.meta.get("options") == options.to_dict()
            and m.meta.get("obstacle_files", {}) == scene.file_hashes()  # a mesh or cloud file edited since
            and m.meta.get("seed") == seed and m.meta.get("engine_version") == ENGINE_VERSION
            and m.meta.get("arm") == describe_arm(scene.arm.name).identity()
            and m.meta.get("versions") == library_versions())
    return m if same else None


def evaluate_scene(scene, name: str, out: Path, options=None, seed: int = 0, workers: int | None = None,
                   model=None, progress: bool = False) -> dict:
    """Evaluate one scene; returns its summary row. A scene of several targets is scored on their
    combined maps (the weighted mean of each target's ERS, :mod:`~ease_of_reach.targets`), exact and
    estimated, and its placement on the exact weighted mean at the chosen base."""
    from .estimate import estimate, estimator
    from .exact import ExactOptions, compute_exact
    from .metrics import accuracy
    from .exact import verify_bases
    from .placement import place
    from .plots import plot_exact_vs_estimate, plot_error_types

    options = options or ExactOptions()
    d = out / name
    several = len(scene.targets) > 1
    exact_map = _reusable_exact(d / "exact.json", scene, options, seed)
    if exact_map is None and several:  # the targets' combined map (the weighted mean), as the estimate's
        from .arm.catalog import describe_arm
        from .exact import ENGINE_VERSION, library_versions
        from .targets import compute_exact_targets

        exact_map = compute_exact_targets(scene, options, seed=seed, workers=workers, progress=progress).combined
        exact_map.meta.update({"seed": int(seed), "options": options.to_dict(), "scene": scene.to_dict(),
                               **({"obstacle_files": files} if (files := scene.file_hashes()) else {}),
                               "engine_version": ENGINE_VERSION, "arm": describe_arm(scene.arm.name).identity(),
                               "versions": library_versions()})
        d.mkdir(parents=True, exist_ok=True)
        exact_map.save(d / "exact.json")
    elif exact_map is None:
        exact_map = compute_exact(scene, options, seed=seed, workers=workers, progress=progress).map
        d.mkdir(parents=True, exist_ok=True)
        exact_map.save(d / "exact.json")  # written first: a rerun after an interruption reuses it
    est = estimate(scene, model)
    times = estimate_timings(scene, model)
    acc = accuracy(est.ers, exact_map.ers)
    placement = place(scene, model=model)
    row = {"scene": name, "obstacles": len(scene.obstacles),
           "estimator": estimator(model, scene=scene).kind, **acc.to_dict(),
           "exact_seconds": exact_map.seconds, "estimate_seconds": times["new_scene"],
           "estimate_seconds_same": times["same_scene"], "estimate_seconds_moved": times["one_moved"]}
    if placement.best is not None:
        # The chosen base checked exactly, and the runners-up too (`ers place --rerank` keeps the best).
        bases = [p.base_xy for p in [placement.best, *placement.runners_up]]
        if several:  # the placement's objective (the weighted mean) at each base, checked exactly
            from .targets import verify_targets

            checks = verify_targets(scene, bases, seed, options=options)
        else:
            checks = verify_bases(scene, bases, seed, options)
        v = checks[0]
        cand = [c["ers"] for c in checks]
        feas = feasible_cells(scene, exact_map)
        best_exact = float(np.max(np.where(feas, exact_map.ers, 0.0)))
        row.update({"chosen_base": list(placement.best.base_xy), "chosen_ers_est": placement.best.ers,
                    "chosen_ers_exact": v["ers"], "best_feasible_exact": best_exact,
                    "placement_quality": v["ers"] / best_exact if best_exact > 0 else None,
                    "reranked_ers_exact": max(cand),
                    "reranked_quality": max(cand) / best_exact if best_exact > 0 else None})
    else:
        row.update({"chosen_base": None, "placement_quality": None})
    d.mkdir(parents=True, exist_ok=True)
    estimate(scene, model, provenance=True).save(d / "estimate.json")
    plot_exact_vs_estimate(exact_map, est, scene, d / "figure6.png")
    plot_error_types(exact_map, est, scene, d / "figure7.png")
    atomic_write_text(d / "summary.json", json.dumps(row, indent=1) + "\n")
    return row


def paper_are(scene_name: str) -> float | None:
    """The paper's Table 1 ARE for our scene ``scene1`` .. ``scene7`` (benchmarks/scenes), else None."""
    import re

    m = re.fullmatch(r"scene([1-7])", scene_name)
    return PAPER_ARE[int(m.group(1)) - 1] if m else None


def summary_markdown(rows: list[dict]) -> str:
    """Table 1 beside the paper's figures, as Markdown; the estimate's times are those of a new scene, of
    one obstacle moved and of the same scene again (:func:`estimate_timings`), in ms, and the estimator's
    kind (``recheck``: the grasp re-check; ``eq4``: the paper's Eq. 4)."""
    lines = ["| scene | obstacles | ARE | paper's ARE | #P | Type 1 | Type 2 | Type 3 | placement quality | after exact re-rank | exact s | estimate ms: new scene | one obstacle moved | same scene again | estimator |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    papers = []
    for r in rows:
        p = paper_are(r["scene"])
        papers.append(p)
        paper = f"{p:.3f}" if p is not None else ""
        q = f"{r['placement_quality']:.2f}" if r.get("placement_quality") is not None else "infeasible"
        rq = f"{r['reranked_quality']:.2f}" if r.get("reranked_quality") is not None else ""
        same = f"{r['estimate_seconds_same'] * 1e3:.2f}" if r.get("estimate_seconds_same") is not None else ""
        moved = f"{r['estimate_seconds_moved'] * 1e3:.1f}" if r.get("estimate_seconds_moved") is not None else ""
        lines.append(f"| {r['scene']} | {r['obstacles']} | {r['are']:.3f} | {paper} | {r['relevant']} | {r['type1']} | "
                     f"{r['type2']} | {r['type3']} | {q} | {rq} | {r['exact_seconds']:.1f} | {r['estimate_seconds'] * 1e3:.1f} | {moved} | {same} | "
                     f"{r.get('estimator', '')} |")
    mean = float(np.mean([r["are"] for r in rows])) if rows else float("nan")
    # the paper's mean only over the same scenes as ours: every row must be one of its scenes
    paper_mean = f"{np.mean(papers):.3f}" if papers and all(p is not None for p in papers) else ""
    lines.append(f"| mean | | {mean:.3f} | {paper_mean} | | | | | | | | | | | |")
    return "\n".join(lines) + "\n"


def scene_names(scene_paths: list) -> list[str]:
    """Each scene file's name in ``ers evaluate``'s output (its folder, its row), all different: the file's
    stem; for different files of one stem the stem after as many of their parent folders as tell them
    apart (``docrun/scene.yaml`` and ``docrun/sc/scene.yaml``: ``docrun_scene``, ``sc_scene``), with the
    suffix where only it does (``scene_yaml``, ``scene_json``); then a count for any name taken already
    (the same file given twice: ``scene``, ``scene-2``)."""
    paths = [Path(p).resolve() for p in scene_paths]
    names = [p.stem for p in paths]
    groups: dict = {}
    for i, p in enumerate(paths):
        groups.setdefault(p.stem, []).append(i)
    for ix in groups.values():
        files = sorted({paths[i] for i in ix})
        if len(files) < 2:
            continue
        parts = {f: [q for q in f.parent.parts if q != f.anchor] for f in files}
        cand = {f: f.stem for f in files}
        for depth in range(1, max(len(v) for v in parts.values()) + 1):
            if len(set(cand.values())) == len(files):
                break
            cand = {f: "_".join([*parts[f][-depth:], f.stem]) for f in files}
        if len(set(cand.values())) < len(files):  # files of one folder: their suffixes tell them apart
            cand = {f: f"{f.stem}_{f.suffix.lstrip('.')}" if f.suffix else f.stem for f in files}
        for i in ix:
            names[i] = cand[paths[i]]
    out: list[str] = []
    taken: set = set()
    base = set(names)  # a repeat's count never takes another file's own name
    for n in names:
        name, k = n, 1
        while name in taken or (k > 1 and name in base):
            k += 1
            name = f"{n}-{k}"
        taken.add(name)
        out.append(name)
    return out


def evaluate(scene_paths: list[str], out, options=None, seed: int = 0, workers: int | None = None,
             model=None, progress: bool = False, arm: str | None = None) -> list[dict]:
    """Evaluate every scene file (with the arm ``arm``, a name or file, instead of the scenes' own);
    writes ``summary.json`` and ``summary.md`` in ``out``, each scene's files in a folder named after
    its file (:func:`scene_names`: two files of one name in folders of their own)."""
    from .scene import load_scene

    out = Path(out)
    names = scene_names(scene_paths)
    scenes = [(n, load_scene(p).with_arm(arm)) for n, p in zip(names, scene_paths)]  # validate all before computing
    rows = [evaluate_scene(sc, name, out, options, seed, workers, model, progress) for name, sc in scenes]
    for r, p in zip(rows, scene_paths):
        r["file"] = str(p)
    atomic_write_text(out / "summary.json", json.dumps({"scenes": rows, "mean_are": float(np.mean([r["are"] for r in rows])),
                                                        "paper_are": list(PAPER_ARE)}, indent=1) + "\n")
    atomic_write_text(out / "summary.md", summary_markdown(rows))
    return rows
