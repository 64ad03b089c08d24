"""Bring the shipped models' engine-dependent parts up to the current exact engine, keeping what they learned.

    .venv/bin/python benchmarks/refresh_models.py [ARM ...]      # default: jaco ur5 panda

A per-direction model (``data/models/<arm>.json``) carries two things the exact engine decides rather
than the dataset teaches: the **empty map per direction** (F_d) and the **hand's sweep** (the approach
the engine checks). When the engine's answer changes (``ENGINE_VERSION``: engine 4 stops the approach
at the hand's first contact and tries four top rolls), both are recomputed here: the empty map from
the shipped empty-scene cache of the default grid (``data/empty``, computed by the current engine),
the sweep from the arm's hulls (:func:`~ease_of_reach.blocking.hand.urdf_sweep`), and the empty map's
fine map (``empty.fine``, the same scene on cells five times finer: :func:`~ease_of_reach.estimate.add_fine_empty`;
how the shipped JACO and Panda models got theirs on 2026-12-23). The learned terms (the
plateau, the Gaussians) stay as trained, and ``provenance.refreshed`` says so. Eq. 4's empty map
(``<arm>-empty-map.json``, where one ships) is rewritten from the same records. Both models record the
hand's opening (``provenance.arm.hand_opening``, m), so that an estimate refuses a target wider than
the open hand without loading the arm.

No model is retrained: retraining needs each arm's dataset recomputed with the current engine
(``ers dataset``: about 20 minutes an arm on 2 cores since 2026-12-17).
"""

from __future__ import annotations

import json
import sys

import numpy as np


def refresh(arm: str) -> None:
    from ease_of_reach.blocking.directional import DirectionalModel
    from ease_of_reach.blocking.hand import urdf_sweep
    from ease_of_reach.estimate import add_fine_empty, shipped_model_path
    from ease_of_reach.exact.cache import find_empty
    from ease_of_reach.exact.records import ENGINE_VERSION, OK, ExactOptions
    from ease_of_reach.fileio import atomic_write_text
    from ease_of_reach.grid import ErsMap, ers_from_cdgt
    from ease_of_reach.grasps import approach_directions
    from ease_of_reach.scene import load_default_scene

    scene = load_default_scene().with_arm(arm).empty()
    options = ExactOptions()
    from ease_of_reach.arm.opening import check_target_fits
    from ease_of_reach.errors import ErsError

    try:
        check_target_fits(scene)
    except ErsError as exc:  # the default cup does not fit this arm's hand: record the opening only
        print(f"{arm}: {exc}; only the hand's opening is recorded")
        _record_opening(arm)
        return
    recs = find_empty(scene, options, 0)
    if recs is None:
        sys.exit(f"{arm}: no shipped empty map of the current engine (run `ers exact default --arm {arm}` and copy "
                 "its cache file into src/ease_of_reach/data/empty)")
    n = scene.grid.cells
    ok = np.zeros((17, n, n), dtype=int)
    for (ix, iy), rows in recs.items():
        for r in rows:
            ok[r.direction, iy, ix] = int(r.status == OK)
    cmax = int(ok.sum(axis=0).max())
    x, y = scene.grid_xy()
    path = shipped_model_path(arm)
    d = json.loads(path.read_text())
    old = np.asarray(d["empty"]["ok"])
    assert np.allclose(d["empty"]["dx"], x - scene.target.position[0]) and np.allclose(d["empty"]["dy"], y - scene.target.position[1])
    d["empty"] = {"dx": d["empty"]["dx"], "dy": d["empty"]["dy"], "ok": ok.tolist(), "cdgt_max_empty": cmax}
    opts = d["options"]
    sw = urdf_sweep(opts["standoff"], opts["approach_step"], arm)
    d["hand"] = {"xy": sw.xy.tolist(), "z": sw.z.tolist(), "column": sw.column.tolist()}
    d["provenance"]["refreshed"] = {
        "engine_version": ENGINE_VERSION,
        "what": "the empty map per direction and the hand's sweep recomputed by this engine version "
                "(benchmarks/refresh_models.py); the learned plateau and Gaussians are the dataset's "
                f"(engine {d['provenance'].get('arm', {}).get('engine_version', '?')})"}
    _record_identity(d, arm)
    atomic_write_text(path, json.dumps(d) + "\n")
    # the same empty scene's map on cells five times finer, which the model is read with between its cells
    # (DirectionalEmpty; from the empty-map cache or computed: a minute or two for the JACO, more for the Panda)
    model = DirectionalModel.load(path)
    model = add_fine_empty(model, scene, quarter=False)  # whole, as the shipped fine maps were computed
    model.save(path)
    _record_opening(arm)
    print(f"{path}: {int((old != ok).sum())} of {ok.size} empty-map entries changed; CDGT_max {cmax}; fine map added")
    eq4 = shipped_model_path(arm, "empty")
    if eq4.is_file():
        cdgt = ok.sum(axis=0)
        m = ErsMap(kind="exact", x=x, y=y, ers=ers_from_cdgt(cdgt, cmax), cdgt=cdgt, cdgt_max_empty=cmax,
                   directions=approach_directions(), seconds=0.0,
                   meta={"seed": 0, "options": options.to_dict(), "scene": scene.to_dict(),
                         "engine_version": ENGINE_VERSION})
        m.save(eq4)
        print(f"{eq4}: rewritten")


def _record_identity(d: dict, arm: str) -> None:
    """Where the arm file changed what the exact engine computes but not what the dataset taught (the
    Panda's joint 7 searched instead of locked at four values, issue 29), record the arm file's identity
    now, and the one the model was trained with, in its provenance (``arm.identity_sha256``,
    ``refreshed.trained_identity_sha256``)."""
    from ease_of_reach.arm.catalog import describe_arm

    a = d["provenance"].setdefault("arm", {})
    now = describe_arm(arm).identity_sha256
    if a.get("identity_sha256") not in (None, now):
        r = d["provenance"].setdefault("refreshed", {})
        r.setdefault("trained_identity_sha256", a["identity_sha256"])
        r["arm_file"] = ("the arm file's IK changed since training (docs/MODEL.md); the engine-dependent parts "
                         "above are this arm file's, the learned terms the trained one's")
    a["identity_sha256"] = now


def _record_opening(arm: str) -> None:
    """Write the hand's opening into both models' provenance (``arm.hand_opening``, m)."""
    from ease_of_reach.estimate import shipped_model_path
    from ease_of_reach.fileio import atomic_write_text
    from ease_of_reach.training import _hand_opening

    for kind, indent in (("recheck", None), ("eq4", 1)):
        q = shipped_model_path(arm, kind)
        if q.is_file():
            e = json.loads(q.read_text())
            e["provenance"].setdefault("arm", {})["hand_opening"] = _hand_opening(arm)
            _record_identity(e, arm)
            atomic_write_text(q, json.dumps(e, indent=indent) + "\n")


if __name__ == "__main__":
    for a in sys.argv[1:] or ["jaco", "ur5", "panda"]:
        refresh(a)
