"""The per-direction estimate: the hand's sweep (blocking/hand.py) and the model (blocking/directional.py).

Synthetic datasets with known per-direction blocking rules check that the model learns them; the
hand's sweep is checked against coal on the real arm. No exact engine runs here.
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from ease_of_reach.blocking.dataset import DatasetConfig, write_manifest, write_sample
from ease_of_reach.blocking.directional import (
    AZIMUTH,
    GAUSSIAN_A_MAX,
    SIGMA_SEARCH,
    DirectionalModel,
    _gaussian_fit,
    obstacle_size,
    sample_terms,
)
from ease_of_reach.blocking.hand import TOP, TOP_BINS, hand_blocked, hand_sweeps, top_bin
from ease_of_reach.blocking.training_scene import TABLE_HEIGHT, TARGET
from ease_of_reach.errors import ErsError
from ease_of_reach.exact import ExactOptions
from ease_of_reach.scene import scene_from_dict

OPTIONS = {"padding": 0.01, "standoff": 0.10, "approach_step": 0.01}


def cup_scene(obstacles=(), cells=10, spacing=0.16):
    return scene_from_dict({"table": {"height": TABLE_HEIGHT}, "target": TARGET, "obstacles": list(obstacles),
                            "grid": {"cells": cells, "spacing": spacing}})


def cube(distance, bearing, size, height=None):
    return {"shape": "box", "position": [distance * np.cos(bearing), distance * np.sin(bearing)],
            "size": [size, size, size if height is None else height], "yaw": bearing}


# ---------------------------------------------------------------------------------------------
# The hand's sweep
# ---------------------------------------------------------------------------------------------

def test_the_compiled_sweep_test_is_the_numpy_one(monkeypatch):
    # 400 boxes and cylinders of every size, yaw and height around the cup: the compiled column test
    # (each column to its first point that meets the obstacle, z-sorted) marks the same columns as the
    # NumPy test of every point
    from ease_of_reach.arm import kernels

    if kernels._LIB is None:
        pytest.skip("the compiled kernels are not built")
    rng = np.random.default_rng(3)
    scene = cup_scene([cube(0.7, 0.0, 0.1), {"shape": "cylinder", "position": [-0.7, 0.0], "radius": 0.05,
                                              "height": 0.1}])
    box, cylinder = scene.obstacles
    obstacles = []  # (overlapping the cup too: each row depends on its obstacle alone)
    for i in range(400):
        p = tuple(float(v) for v in rng.uniform(-0.45, 0.45, 2))
        if i % 2:
            obstacles.append(box.model_copy(update={"position": p, "yaw": float(rng.uniform(-np.pi, np.pi)),
                                                    "size": tuple(float(v) for v in rng.uniform(0.02, 0.35, 3))}))
        else:
            obstacles.append(cylinder.model_copy(update={"position": p, "radius": float(rng.uniform(0.01, 0.15)),
                                                         "height": float(rng.uniform(0.01, 0.35))}))
    compiled = hand_blocked(scene, obstacles=obstacles)
    monkeypatch.setattr(kernels, "hand_columns", lambda *a, **k: None)
    numpy = hand_blocked(scene, obstacles=obstacles)
    assert compiled.any() and not compiled.all()
    assert np.array_equal(compiled, numpy)


def test_hand_sweep_blocks_the_directions_from_the_obstacles_side():
    # A cube 0.2 m on the +x side of the cup: the hands coming from azimuth 0 meet it, not those from -x.
    H = hand_blocked(cup_scene([cube(0.2, 0.0, 0.12)]))
    assert H.shape == (1, TOP + TOP_BINS)
    assert H[0, 0] and not H[0, 8]  # horizontal from +x; the hand from 45° above passes over it
    assert not H[0, 4] and not H[0, 12]  # from -x
    tall = hand_blocked(cup_scene([cube(0.2, 0.0, 0.12, height=0.3)]))[0]
    assert tall[0] and tall[8] and not tall[4] and not tall[12]
    # far away: nothing; none at all: an empty array
    assert not hand_blocked(cup_scene([cube(0.7, 0.0, 0.12)])).any()
    assert hand_blocked(cup_scene()).shape == (0, TOP + TOP_BINS)


def test_hand_sweep_sees_height_and_yaw():
    # A flat tray (1 cm high) beside the cup is under the horizontal hand, whose fingers are at the
    # cup's mid-height (6 cm): not blocked; the same footprint 20 cm high is.
    low = hand_blocked(cup_scene([cube(0.17, 0.0, 0.12, height=0.01)]))[0]
    high = hand_blocked(cup_scene([cube(0.17, 0.0, 0.12, height=0.20)]))[0]
    assert high[0] and not low[0]
    # a thin wall beside the cup along x blocks the hands from +x
    wall = {"shape": "box", "position": [0.16, 0.0], "size": [0.2, 0.02, 0.2], "yaw": 0.0}
    assert hand_blocked(cup_scene([wall]))[0, 0]


def test_hand_sweep_agrees_with_coal_on_the_real_arm():
    """Every direction the sweep marks as blocked has its hand colliding in coal along the approach."""
    from ease_of_reach.arm.collision import CollisionChecker, env_objects
    from ease_of_reach.exact import CellEvaluator, shared_arm

    scene = cup_scene([cube(0.22, 0.3, 0.14)])
    base_scene = cup_scene()
    ev = CellEvaluator(base_scene, ExactOptions(), arm=shared_arm())
    objs = [o for o in env_objects(scene, OPTIONS["padding"]) if o.kind == "obstacle"]
    cc = CollisionChecker(shared_arm(), objs, self_collision=False)
    H = hand_blocked(scene)[0]
    p_base = ev.base_world(-0.4, 0.0)
    sol_q, sol_ok = ev.solve_cell(p_base)
    cc.set_base(p_base)
    checked = 0
    for k in range(TOP):
        for b in np.nonzero(sol_ok[k, 0])[0]:
            configs = ev.approach_configs(sol_q, sol_ok, k, b)
            if configs is None:
                continue
            hand_hits = any(any(("link_6" in a or "finger" in a) for a, _ in cc.colliding_pairs(q)) for q in configs)
            assert hand_hits == bool(H[k]), (k, b)
            checked += 1
            break
    assert checked >= 4 and H[:TOP].any()
    # the top grasp, whose roll follows the base's bearing (here π: bin TOP_BINS / 2)
    top_checked = 0
    for b in np.nonzero(sol_ok[TOP, 0])[0]:
        configs = ev.approach_configs(sol_q, sol_ok, TOP, b)
        if configs is not None:
            hits = any(any(("link_6" in a or "finger" in a) for a, _ in cc.colliding_pairs(q)) for q in configs)
            assert hits == bool(H[TOP + top_bin(np.pi)])
            top_checked += 1
            break
    tall = cup_scene([cube(0.13, 0.0, 0.1, height=0.3)])  # a tall cube right beside the cup
    Ht = hand_blocked(tall)[0]
    cc_t = CollisionChecker(shared_arm(), [o for o in env_objects(tall, 0.01) if o.kind == "obstacle"],
                            self_collision=False)
    for bearing, p in ((np.pi, np.array([-0.45, 0.0])), (np.pi / 2, np.array([0.0, 0.45]))):
        pb = ev.base_world(*p)
        sq, so = ev.solve_cell(pb)
        cc_t.set_base(pb)
        for b in np.nonzero(so[TOP, 0])[0]:
            configs = ev.approach_configs(sq, so, TOP, b)
            if configs is not None:
                hits = any(any(("link_6" in a or "finger" in a) for a, _ in cc_t.colliding_pairs(q)) for q in configs)
                assert hits == bool(Ht[TOP + top_bin(bearing)]), bearing
                top_checked += 1
                break
    # both verdicts occur among the three checks (the tall cube blocks the top grasp seen from +y only)
    assert top_checked == 3 and not Ht[TOP + top_bin(np.pi)] and Ht[TOP + top_bin(np.pi / 2)]
    ev.close()


def test_top_bins():
    assert top_bin(np.array([0.0, 2 * np.pi - 1e-9, np.pi, -np.pi / 2])).tolist() == [0, 0, TOP_BINS // 2,
                                                                                       3 * TOP_BINS // 4]
    pts, d = hand_sweeps()
    assert set(np.unique(d)) == set(range(TOP + TOP_BINS))
    # the thinned sweep keeps real points of the cloud (to 0.1 mm), one per LATTICE cell and column
    from ease_of_reach.blocking.hand import LATTICE, urdf_sweep

    sw = urdf_sweep()
    assert len(sw.z) < len(pts) / 10
    cells = np.column_stack([sw.column, np.round(sw.xy / LATTICE).astype(np.int64)])
    assert len(np.unique(cells, axis=0)) == len(sw.z)
    k = 3
    mine = pts[d == k]
    for p_xy, p_z in zip(sw.xy[sw.index[k]][:50], sw.z[sw.index[k]][:50]):
        dist = np.hypot(*(mine[:, :2] - p_xy).T) + np.abs(mine[:, 2] - p_z)
        assert dist.min() < 2e-4


def test_obstacle_size_of_a_cube_is_its_side():
    s = cup_scene([cube(0.4, 1.0, 0.2), cube(0.4, -1.0, 0.2, height=0.05)])
    assert obstacle_size(s.obstacles[0]) == pytest.approx(0.2)
    assert obstacle_size(s.obstacles[1]) == pytest.approx(0.1)  # sqrt(0.2 * 0.05)


# ---------------------------------------------------------------------------------------------
# Learning from synthetic datasets with known rules
# ---------------------------------------------------------------------------------------------

CELLS, SPACING = 10, 0.16


def empty_status(cells=CELLS, spacing=SPACING):
    """A ring of feasible cells, every direction (0 = ok, 1 = unreachable)."""
    x = (np.arange(cells) - (cells - 1) / 2) * spacing
    X, Y = np.meshgrid(x, x)
    r = np.hypot(X, Y)
    ok = (r > 0.15) & (r < 0.75)
    st = np.where(ok[..., None], 0, 1).astype(np.int8) * np.ones(17, dtype=np.int8)
    return x, st


def synthetic_sample(index, d, s, bearing, rule):
    x, est = empty_status()
    X, Y = np.meshgrid(x, x)
    pos = np.array([d * np.cos(bearing), d * np.sin(bearing)])
    scene = cup_scene([cube(d, bearing, s)])
    H = hand_blocked(scene, **OPTIONS)[0]
    st = est.copy()
    for k in range(17):
        hand = H[TOP + top_bin(np.arctan2(Y, X))] if k == TOP else np.full(X.shape, H[k])
        blocked = hand | rule(k, X, Y, pos, d, s, bearing)
        st[..., k] = np.where((est[..., k] == 0) & blocked, 2, est[..., k])
    cdgt = (st == 0).sum(axis=2).astype(np.int16)
    ecdgt = (est == 0).sum(axis=2).astype(np.int16)
    cmax = int(ecdgt.max())
    return {"index": index, "distance": d, "size": s, "bearing": bearing, "position": pos, "x": x, "y": x.copy(),
            "cdgt": cdgt, "empty_cdgt": ecdgt, "cdgt_max_empty": cmax, "blocking": (ecdgt - cdgt) / cmax,
            "seconds": 0.0, "status": st, "empty_status": est}


def body_rule(k, X, Y, pos, d, s, bearing):
    """The arm's body: every direction blocked within 0.6·s + 0.05 m of the obstacle."""
    return np.hypot(X - pos[0], Y - pos[1]) < 0.6 * s + 0.05


def plateau_rule(k, X, Y, pos, d, s, bearing):
    """Near obstacles (d < 0.5 m) also block, at every base, the horizontal directions within π/5 of their bearing."""
    phi = np.angle(np.exp(1j * (AZIMUTH[k] - bearing)))
    return np.full(X.shape, k < 8 and d < 0.5 and abs(phi) < np.pi / 5) | body_rule(k, X, Y, pos, d, s, bearing)


def synthetic(n, rule, seed=0):
    """n samples; a cube that would overlap the cup is redrawn (as the real dataset does)."""
    from ease_of_reach.errors import SceneError

    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        d, s, b = rng.uniform(0.2, 0.75), rng.uniform(0.1, 0.5), rng.uniform(-np.pi, np.pi)
        try:
            out.append(synthetic_sample(len(out), d, s, b, rule))
        except SceneError:
            continue
    return out


@pytest.fixture(scope="module")
def plateau_model():
    # wider kernels than the shipped model's: 150 samples, not 1300
    return DirectionalModel(span=0.5, bandwidth=(0.08, 0.08, 0.3)).fit(synthetic(150, plateau_rule), OPTIONS)


def test_sample_terms_separate_the_plateau_from_the_body():
    # 0.38 m at bearing 0.5: beyond the hand's reach; the plateau rule takes directions 0 and 1 (φ < π/5)
    bearing = 0.5
    s = synthetic_sample(0, 0.38, 0.2, bearing, plateau_rule)
    t = sample_terms(s, OPTIONS)
    assert not t["hand"][:8].any()
    want = [1.0 if abs(np.angle(np.exp(1j * (AZIMUTH[k] - bearing)))) < np.pi / 5 else 0.0 for k in range(8)]
    assert want[:2] == [1.0, 1.0] and sum(want) == 2
    np.testing.assert_allclose(t["h"][:8], want, atol=0.05)
    assert 0.5 < t["A"] <= GAUSSIAN_A_MAX
    far = synthetic_sample(1, 0.7, 0.2, 0.0, plateau_rule)
    assert np.nanmax(sample_terms(far, OPTIONS)["h"]) < 0.05  # no plateau beyond 0.4 m


def test_gaussian_fit_recovers_a_clipped_gaussian_and_ignores_masked_cells():
    """ERS = E_h (1 - min(1, A exp(-r²/2σ²))) with A > 1 (blocked everywhere within a disc): the fit
    finds A and σ on its grids; cells outside ``cells`` (here set to nonsense) do not move it; with
    ``a_max`` 1 it cannot reach A."""
    x = np.linspace(-1.0, 1.0, 21)
    X, Y = np.meshgrid(x, x)
    r2 = (X - 0.3) ** 2 + (Y + 0.1) ** 2
    e_h = np.clip(1.0 - 0.2 * np.hypot(X, Y), 0.0, None)
    sigma = float(SIGMA_SEARCH[50])
    ers = e_h * (1.0 - np.minimum(1.0, 1.3 * np.exp(-r2 / (2 * sigma ** 2))))
    A, s = _gaussian_fit(ers, e_h, r2, a_max=1.5)
    assert abs(A - 1.3) < 1e-9 and s == sigma
    hidden = r2 < 0.15 ** 2
    garbage = np.where(hidden, e_h, ers)  # the hidden cells say "nothing blocked"
    assert _gaussian_fit(garbage, e_h, r2, ~hidden, 1.5) == (A, s)
    assert _gaussian_fit(garbage, e_h, r2, None, 1.5) != (A, s)
    assert _gaussian_fit(ers, e_h, r2, a_max=1.0)[0] <= 1.0


def test_sample_terms_leave_the_base_rings_footprint_out():
    """The cells where the arm's base ring stands in the cube are 0 by geometry (the estimate zeroes
    them too): with the ring, they are not fitted, and a narrow body rule gives a narrower Gaussian
    than when the Gaussian has to cover the whole footprint."""
    from ease_of_reach.training import arm_base_ring

    def narrow(k, X, Y, pos, d, s, bearing):  # the footprint (half a side) and 5 cm beyond
        return (np.abs(X - pos[0]) < s / 2 + 0.05) & (np.abs(Y - pos[1]) < s / 2 + 0.05)

    sample = synthetic_sample(0, 0.6, 0.45, 0.0, narrow)
    with_ring = sample_terms(sample, OPTIONS, ring=arm_base_ring(None))
    without = sample_terms(sample, OPTIONS)
    assert with_ring["sigma"] < without["sigma"]
    assert with_ring["rmse"] < without["rmse"]


def test_model_learns_the_plateau(plateau_model):
    # the rule: a cube nearer than 0.5 m blocks the horizontal directions within π/5 of its bearing
    r, s = np.array([0.42, 0.42, 0.65]), np.array([0.2, 0.2, 0.2])
    h = plateau_model.plateau(r, s, np.array([0.0, np.pi, 0.0]))
    assert h[0, 0] > 0.5  # direction 0 (azimuth 0), a near cube at bearing 0: blocked
    assert h[1, 0] < 0.1 and h[0, 4] < 0.1  # the cube behind the cup / direction 4 from the other side
    assert h[2, :8].max() < 0.1  # far cube: no plateau
    assert h[:, 8:].max() < 0.1  # the rule blocks no 45° direction


def test_model_predicts_held_out_synthetic_maps(plateau_model):
    from ease_of_reach.metrics import are

    errs, empty_errs = [], []
    for s in synthetic(20, plateau_rule, seed=99):
        scene = cup_scene([cube(s["distance"], s["bearing"], s["size"])])
        X, Y = np.meshgrid(s["x"], s["y"])
        est = plateau_model.ers_at(scene, np.column_stack([X.ravel(), Y.ravel()])).reshape(X.shape)
        act = s["cdgt"] / s["cdgt_max_empty"]
        errs.append(are(est, act))
        empty_errs.append(are(s["empty_cdgt"] / s["cdgt_max_empty"], act))
    # the rules' step edges are smoothed by the kernels; still far better than ignoring the obstacle
    assert np.mean(errs) < 0.4 * np.mean(empty_errs) and np.mean(errs) < 0.08, (np.mean(errs), np.mean(empty_errs))


def test_no_obstacle_is_the_empty_map_and_obstacles_only_remove(plateau_model):
    x, est = empty_status()
    X, Y = np.meshgrid(x, x)
    P = np.column_stack([X.ravel(), Y.ravel()])
    empty = plateau_model.ers_at(cup_scene(), P)
    assert np.allclose(empty, ((est == 0).sum(axis=2) / 17).ravel())
    one = plateau_model.ers_at(cup_scene([cube(0.35, 0.5, 0.2)]), P)
    two = plateau_model.ers_at(cup_scene([cube(0.35, 0.5, 0.2), cube(0.5, -2.0, 0.2)]), P)
    assert np.all(one <= empty + 1e-12) and np.all(two <= one + 1e-12) and two.sum() < one.sum() < empty.sum()


def test_obstacles_blocking_the_same_direction_count_once(plateau_model):
    """Composition per direction: a direction two obstacles both block is lost once, not twice."""
    m = DirectionalModel.from_dict(plateau_model.to_dict())
    m.ring_ = np.zeros_like(m.ring_)
    m.top_ = np.zeros_like(m.top_)
    g = m.gaussian
    g.A_table_ = np.zeros_like(g.A_table_)  # only the hand's sweep is left
    a, b = cube(0.18, -0.45, 0.1), cube(0.18, 0.45, 0.1)  # both on the +x side
    Ha, Hb = hand_blocked(cup_scene([a]))[0, :TOP], hand_blocked(cup_scene([b]))[0, :TOP]
    assert (Ha & Hb).any()
    p = np.array([[-0.4, 0.0]])  # a base where every direction is feasible in the empty ring
    both = m.ers_at(cup_scene([a, b]), p)[0]
    lost = (Ha | Hb).sum()
    top_lost = hand_blocked(cup_scene([a, b]))[0, TOP + top_bin(np.pi)]
    assert both * 17 == pytest.approx(17 - lost - top_lost)


def test_round_trip_and_bad_files(plateau_model, tmp_path):
    path = plateau_model.save(tmp_path / "m.json", provenance={"note": "test"})
    m = DirectionalModel.load(path)
    scene = cup_scene([cube(0.3, 1.0, 0.2), cube(0.5, -1.0, 0.3)])
    P = np.array([[-0.3, 0.2], [0.1, -0.5], [0.6, 0.6]])
    assert np.array_equal(m.ers_at(scene, P), plateau_model.ers_at(scene, P))
    assert m.provenance_ == {"note": "test"}
    d = json.loads(path.read_text())
    def set_in(part, **kw):
        return lambda d: (d[part] if part else d).update(**kw)

    def top_gaussian_centre(d):
        d["gaussian"]["centre"] = "cup"

    for field, mutate in (("format", set_in(None, format="nope")),
                          ("version", set_in(None, version=99)),
                          ("version", set_in(None, version=True)),
                          ("n_samples", set_in(None, n_samples="abc")),
                          ("empty.ok", set_in("empty", ok=[[[1]]])),
                          ("empty.ok", lambda d: d["empty"]["ok"][0][0].__setitem__(0, 2)),
                          ("empty.dx", set_in("empty", dx=[0.0, "0.1"])),
                          ("empty.dy", lambda d: d["empty"]["dy"].reverse()),
                          ("empty.cdgt_max_empty", set_in("empty", cdgt_max_empty=0)),
                          ("plateau.ring", set_in("plateau", ring=[[[[0.0]]]])),
                          ("plateau.ring", lambda d: d["plateau"]["ring"][0][0][0].__setitem__(0, 1.5)),
                          ("plateau.top", set_in("plateau", top=[[0.0]])),
                          ("plateau.phi_grid", lambda d: d["plateau"]["phi_grid"].__setitem__(1, -3.0)),
                          ("plateau.bandwidth", set_in("plateau", bandwidth=[0.1, 0.1])),
                          ("options.padding", lambda d: d["options"].pop("padding")),
                          ("options.approach_step", set_in("options", approach_step=0)),
                          ("gaussian.centre", top_gaussian_centre),
                          ("gaussian", set_in(None, gaussian=[1, 2])),
                          ("hand.column", lambda d: d["hand"]["column"].__setitem__(0, 0.5)),
                          ("hand", lambda d: d["hand"]["column"].reverse()),
                          ("hand", lambda d: d["hand"].update(z=d["hand"]["z"][:-1])),
                          ("hand.xy", lambda d: d["hand"].update(xy=[1.0, 2.0])),
                          ("plateau", lambda d: d.pop("plateau")),
                          ("version", set_in(None, version=1.0)),
                          ("options.padding", set_in("options", padding=10 ** 400)),
                          ("plateau.distance_grid", lambda d: d["plateau"]["distance_grid"].__setitem__(0, 10 ** 400)),
                          ("empty.cdgt_max_empty", set_in("empty", cdgt_max_empty=1)),
                          ("empty.cdgt_max_empty", set_in("empty", cdgt_max_empty=10 ** 400)),
                          ("hand.column", lambda d: d["hand"]["column"].__setitem__(-1, 10 ** 30)),
                          ("gaussian.span", lambda d: d["gaussian"].update(span=-0.5)),
                          ("gaussian.degree", lambda d: d["gaussian"].update(degree=-1))):
        bad = json.loads(json.dumps(d))
        mutate(bad)
        p = tmp_path / f"bad-{field}.json"
        p.write_text(json.dumps(bad))
        with pytest.raises(ErsError) as e:
            DirectionalModel.load(p)
        assert str(e.value).startswith(f"{p}: {field}: ") and "\n" not in str(e.value), str(e.value)
    with pytest.raises(ErsError, match="cannot read file"):
        DirectionalModel.load(tmp_path)  # a directory
    deep = tmp_path / "deep.json"
    deep.write_text("[" * 100_000 + "]" * 100_000)
    with pytest.raises(ErsError, match="nested too deeply"):
        DirectionalModel.load(deep)


def test_train_directional_needs_per_direction_statuses(tmp_path):
    from ease_of_reach.training import train
    from ease_of_reach.estimate import load_model

    config = DatasetConfig(samples=40, seed=0, cells=CELLS, spacing=SPACING)
    for s in synthetic(40, plateau_rule, seed=5):
        write_sample(tmp_path / "ds", s)
    write_manifest(tmp_path / "ds", config, set(range(40)))
    r = train(tmp_path / "ds", tmp_path / "m.json", span=0.8, fine=False)  # synthetic: no engine's fine map
    assert r["kind"] == "recheck"
    m = load_model(tmp_path / "m.json")
    assert isinstance(m, DirectionalModel) and m.n_samples_ == 40 and m.kind == "recheck"
    # the former name of the kind trains the same model
    old = train(tmp_path / "ds", tmp_path / "m2.json", span=0.8, fine=False, kind="directional")
    assert old["kind"] == "recheck" and isinstance(load_model(tmp_path / "m2.json"), DirectionalModel)
    # the fit's time is the whole model's, not a LOESS's (it has none where the body is checked)
    assert {"load", "gaussian_fits", "model_fit", "total"} == set(r["seconds"])
    # a version-1 sample (no statuses) is refused with the reason, for the directional kind only
    s = synthetic(1, plateau_rule, seed=6)[0]
    del s["status"], s["empty_status"]
    write_sample(tmp_path / "ds", s)
    with pytest.raises(ErsError, match="per-direction statuses"):
        train(tmp_path / "ds", tmp_path / "m2.json", span=0.8, fine=False)
    assert train(tmp_path / "ds", tmp_path / "m3.json", span=0.8, kind="eq4")["kind"] == "eq4"
    # the command line's --no-fine-map: no fine map computed nor written (the synthetic maps are no engine's)
    from ease_of_reach.cli import main

    ds2 = tmp_path / "ds2"
    for s in synthetic(40, plateau_rule, seed=5):
        write_sample(ds2, s)
    write_manifest(ds2, config, set(range(40)))
    assert main(["train", str(ds2), "--span", "0.8", "--out", str(tmp_path / "m4.json"), "--no-fine-map"]) == 0
    written = json.loads((tmp_path / "m4.json").read_text())
    assert "fine" not in written["empty"] and "fine_map" not in written["provenance"]["seconds"]
    assert "fine_map" not in written["provenance"]
    # fine="lazy" (a model trained on first use): none computed, and the model says its estimates compute
    # the training geometry's fine cells where they are read
    train(ds2, tmp_path / "m5.json", span=0.8, fine="lazy")
    lazy = json.loads((tmp_path / "m5.json").read_text())
    assert "fine" not in lazy["empty"] and lazy["provenance"]["fine_map"] == "lazy"


def test_plot_model_draws_the_plateau_of_a_directional_model(plateau_model, tmp_path):
    from ease_of_reach.training import plot_model

    path = plateau_model.save(tmp_path / "m.json")
    paths = plot_model(path, tmp_path / "figs")
    assert sorted(p.name for p in paths) == ["figure5.png", "plateau.png"]
    assert all(p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 1000 for p in paths)


def test_direction_survival_adds_up_to_the_estimate(plateau_model):
    scene = cup_scene([cube(0.2, 0.0, 0.12), cube(0.5, 2.0, 0.3)])
    rng = np.random.default_rng(1)
    P = rng.uniform(-0.8, 0.8, size=(40, 2))
    S = plateau_model.direction_survival(scene, P)
    assert S.shape == (40, 17) and np.all((S >= 0) & (S <= 1))
    np.testing.assert_allclose(S.sum(axis=1), plateau_model.ers_at(scene, P) * plateau_model.empty.cdgt_max_empty,
                               atol=1e-12)
    H = hand_blocked(scene)[0]
    assert H[:TOP].any() and np.all(S[:, :TOP][:, H[:TOP]] == 0)  # a direction the hand cannot take: 0 everywhere
    np.testing.assert_allclose(plateau_model.direction_survival(cup_scene(), P), plateau_model.empty.at(P))


def test_the_top_grasp_survives_when_one_of_its_rolls_clears():
    """The engine tries four rolls of the top grasp (k·π/4 added to the base's bearing): the estimate's
    top grasp is blocked at a bearing only if the roll-0 sweep is blocked at all four shifted bins
    (a roll 4.5 bins on needs both bins 4 and 5 clear)."""
    from ease_of_reach.blocking.hand import TOP_BINS, top_clear

    H = np.zeros((2, TOP_BINS))
    assert top_clear(H).min() == 1.0
    H[0, 10] = 1.0  # one obstacle meets the sweep at bin 10 only: the other rolls at bin 10 are clear
    assert top_clear(H)[10] == 1.0 and top_clear(H, rolls=1)[10] == 0.0
    H[1, :] = 1.0  # another meets it at every bearing: no roll is clear
    assert top_clear(H).max() == 0.0
    H[1, [14, 15, 19, 24]] = 0.0
    H[0, :] = 0.0
    # bins 10+4 and 10+5 are clear for both, so bin 10 is (its roll 1), bin 11 is not (15 and 16;
    # 20; 24 and 25), nor bin 9 (13 and 14; 18; 22 and 23), whose roll 1 has bin 14 clear alone
    assert top_clear(H)[10] == 1.0 and top_clear(H)[11] == 0.0 and top_clear(H)[9] == 0.0
    H[1, 19] = 1.0  # roll 2 of bin 10 (a whole 9 bins on) was not needed; roll 1's two bins still are
    assert top_clear(H)[10] == 1.0
    H[1, 15] = 1.0  # val06: the nearest bin (14) clear, the other one (15) blocked: roll 1 is blocked
    assert top_clear(H)[10] == 0.0


def test_obstacle_cache_gives_the_fresh_estimate():
    """A model that has seen other scenes (its per-obstacle cache full of their obstacles) estimates a
    scene exactly as a freshly loaded model does: one obstacle moved at a time, a changed table
    height, a new cylinder."""
    from ease_of_reach.blocking.directional import DirectionalModel
    from ease_of_reach.estimate import estimate, shipped_model_path
    from ease_of_reach.scene import load_scene

    path = shipped_model_path(None, "recheck")
    warm = DirectionalModel.load(path)
    scene = load_scene("benchmarks/scenes/scene7.yaml")
    d = scene.to_dict()
    rng = np.random.default_rng(3)
    scenes = []
    for k in range(6):
        obs = [dict(o) for o in d["obstacles"]]
        i = k % len(obs)
        obs[i]["position"] = [float(obs[i]["position"][0] + rng.normal(0, 0.03)),
                              float(obs[i]["position"][1] + rng.normal(0, 0.03))]
        d = {**d, "obstacles": obs}
        scenes.append(scene_from_dict(d))
    scenes.append(scene_from_dict({**d, "table": {**d["table"], "height": d["table"]["height"] + 0.05}}))
    cyl = {"shape": "cylinder", "position": [0.45, -0.35], "radius": 0.05, "height": 0.2}
    scenes.append(scene_from_dict({**d, "obstacles": d["obstacles"][:2] + [cyl]}))
    for s in scenes + scenes[::-1]:  # the second time round, every prepared scene is a cached one
        a = estimate(s, warm).ers
        b = estimate(s, DirectionalModel.load(path)).ers
        assert np.array_equal(a, b)
    assert warm.memo.size("obstacle") > len(scene.obstacles)
    assert warm.memo.size("prepared") == len(scenes)


def test_compiled_count_is_its_numpy_twin():
    """The compiled count (arm/kernels.directional_count) gives the NumPy code's numbers to 1e-12 at
    bases everywhere: inside obstacles' base regions, near and far from the Gaussians, beyond the
    reachable ring; and the same rounded map."""
    from ease_of_reach.arm import kernels
    from ease_of_reach.blocking.footprint import blocked
    from ease_of_reach.estimate import estimate, estimator, rounded_count
    from ease_of_reach.scene import load_scene

    if not kernels.COMPILED:
        pytest.skip("the compiled kernels are not built")
    rng = np.random.default_rng(5)
    for name in ("scene7", "validation/val03", "around/around02"):
        scene = load_scene(f"benchmarks/scenes/{name}.yaml")
        est = estimator(None, None, scene)
        ps = est.prepare(scene)
        assert ps.kernel is not None
        c = np.asarray(scene.target.position[:2])
        pos = ps.positions
        P = np.vstack([c + rng.uniform(-1.3, 1.3, (3000, 2)),  # around the cup, and beyond the ring
                       pos[rng.integers(len(pos), size=2000)] + rng.normal(0, 0.08, (2000, 2))])  # at the obstacles
        numpy_ps = dataclasses.replace(ps, kernel=None)  # the same prepared scene, read by the NumPy code
        fast, slow = est.ers_at(ps, P), est.ers_at(numpy_ps, P)
        np.testing.assert_allclose(fast, slow, rtol=0, atol=1e-12)
        # at the grid's cell centres, a hair off (the rounding of p - cup), both read the cell alone
        x, y = scene.grid_xy()
        G0 = np.column_stack([a.ravel() for a in np.meshgrid(x, y)])  # the bases estimate() reads
        G = G0 + 1e-15
        g_fast, g_slow = est.ers_at(ps, G), est.ers_at(numpy_ps, G)
        np.testing.assert_allclose(g_fast, g_slow, rtol=0, atol=1e-12)
        m_slow = rounded_count(est, est.ers_at(numpy_ps, G0).reshape(len(y), len(x)))
        assert est.empty.ok.shape[1:] == (len(y), len(x))  # the model's cells are the scene's
        zero = (est.empty.ok.sum(axis=0) == 0).ravel()  # cells the arm does not reach: exactly 0, not 1e-16
        assert zero.sum() > 20 and not g_fast[zero].any() and not g_slow[zero].any()
        assert np.array_equal(estimate(scene, est).ers, m_slow)
        assert (fast > 0).sum() > 500 and (fast == 0).sum() > 500
        assert blocked(ps.base_regions, P).sum() > 20  # the regions' test is exercised


def test_cup_grid_reads_a_cell_alone_at_its_centre():
    """A position within 1e-9 cells of a cell centre reads that cell alone (not its neighbour by the
    rounding of p − cup, which gave an ERS of 1e-16 next to a cell of 0); further off it interpolates."""
    from ease_of_reach.blocking.estimator import CupGrid

    d = np.arange(5) * 0.1 - 0.2
    v = np.zeros((5, 5))
    v[2, 3] = 1.0
    g = CupGrid(d, d, v)
    p = np.array([[0.1, 0.0], [0.0, 0.0], [0.2, 0.0]])
    assert np.array_equal(g.at(p + 1e-15), [1.0, 0.0, 0.0])  # exactly the cells
    assert np.array_equal(g.at(p - 1e-15), [1.0, 0.0, 0.0])
    off = g.at(np.array([[0.1 - 1e-7, 0.0]]))[0]  # 1e-6 cells off: interpolated
    assert 0.0 < 1.0 - off < 2e-6


def test_urdf_sweep_is_one_object_however_it_is_asked_for():
    """Defaults, positional and keyword arguments name the same cached sweep (one computation)."""
    from ease_of_reach.blocking.hand import urdf_sweep

    a = urdf_sweep()
    assert a is urdf_sweep(0.1, 0.01, None) is urdf_sweep(0.1, 0.01, None, None) is urdf_sweep(arm=None)


def test_the_top_grasps_stop_of_a_box_target_is_taken_per_bearing():
    """The top grasp's contact stop: one value for a cylinder (the same from every bearing); per
    bearing bin for a box, each the engine's own (HandContact at that bearing's pose)."""
    import json

    from ease_of_reach.arm.contact import HandContact, contact_target
    from ease_of_reach.arm.model import shared_arm
    from ease_of_reach.blocking.hand import TOP_BINS, contact_stops, target_scene, top_contact_stops
    from ease_of_reach.grasps import approach_directions, grasp_point, grasp_poses

    cup = top_contact_stops()
    assert cup.shape == (TOP_BINS,) and (cup == contact_stops()[TOP]).all()
    key = json.dumps({"shape": "box", "size": [0.2, 0.05, 0.15]}, sort_keys=True)  # a long, low bar
    got = top_contact_stops(None, 0.01, key)
    scene = target_scene(key)
    hc = HandContact(shared_arm(None), *contact_target(scene, 0.01))
    for b in (0, 9):
        T = grasp_poses(grasp_point(scene), 2 * np.pi * b / TOP_BINS, 0.0, [0.0])
        assert got[b] == hc.contact_offset(T[TOP, 0], approach_directions()[TOP])
    assert got[0] == contact_stops(None, 0.01, key)[TOP]
    assert got[9] > got[0] + 0.02  # across the bar the fingers land on its top 3 cm sooner


def test_a_model_without_its_gaussian_part_keeps_the_hand_and_the_plateau_alone(tmp_path):
    """``gaussian=False`` (`ers train`'s choice with the arm's body checked): every sample's A is 0 and its h
    the share of all its available cells lost; the model has no Gaussian, its file no ``gaussian`` section,
    and its estimate of every direction is the empty map times (1 - H)(1 - h) of each obstacle, no
    base-dependent term. Without the body check a model keeps its Gaussian (the paper's)."""
    samples = synthetic(60, plateau_rule, seed=3)
    s = samples[0]
    t = sample_terms(s, OPTIONS, gaussian=False)
    assert t["A"] == 0.0 and sample_terms(s, OPTIONS)["A"] > 0  # the synthetic body rule is a Gaussian's to take
    F = np.moveaxis(s["empty_status"] == 0, -1, 0)
    G = np.moveaxis(s["status"] == 0, -1, 0)
    k = int(np.nanargmax(t["h"][:TOP]))
    avail = F[k] & ~bool(t["hand"][k])
    assert t["h"][k] == pytest.approx(1.0 - (G[k] & avail).sum() / avail.sum())
    m = DirectionalModel(span=0.5, bandwidth=(0.08, 0.08, 0.3)).fit(samples, OPTIONS, gaussian=False)
    assert m.gaussian is None and m.fit_summary_["samples_for_sigma"] == 0
    # given such terms (A = 0 throughout), fit infers that there is no Gaussian part to learn
    terms = [sample_terms(smp, OPTIONS, gaussian=False) for smp in samples]
    assert DirectionalModel(span=0.5, bandwidth=(0.08, 0.08, 0.3)).fit(samples, OPTIONS, terms).gaussian is None
    path = m.save(tmp_path / "m.json")
    assert "gaussian" not in json.loads(path.read_text())
    back = DirectionalModel.load(path)
    from ease_of_reach.training import plot_model

    notes: list = []
    assert [p.name for p in plot_model(path, tmp_path / "figs", notes=notes)] == ["plateau.png"]
    assert any("figure5.png: skipped" in n and "no Gaussian part" in n for n in notes)
    from ease_of_reach.blocking.dataset import DatasetConfig, write_manifest, write_sample

    data = tmp_path / "data"  # with the dataset: Figure 4 (a sample's B and its own Gaussian fit) still drawn
    for smp in samples:
        write_sample(data, smp)
    write_manifest(data, DatasetConfig(samples=len(samples), cells=len(s["x"]), spacing=float(s["x"][1] - s["x"][0])),
                   set(range(len(samples))))
    assert sorted(p.name for p in plot_model(path, tmp_path / "figs", dataset_dir=data)) == ["figure4.png", "plateau.png"]
    scene = cup_scene([cube(0.3, 1.0, 0.2), cube(0.45, -2.0, 0.25)])
    rng = np.random.default_rng(2)
    P = rng.uniform(-0.8, 0.8, size=(60, 2))
    S = back.direction_survival(scene, P)
    H = hand_blocked(scene)  # (obstacles, columns)
    obs = scene.obstacles
    pos = np.array([o.position for o in obs]) - np.asarray(scene.target.position)[:2]
    h = back.plateau(np.hypot(pos[:, 0], pos[:, 1]), [obstacle_size(o) for o in obs], np.arctan2(pos[:, 1], pos[:, 0]))
    keep = ((1.0 - H[:, :TOP]) * (1.0 - h[:, :TOP])).prod(axis=0)
    want = back.empty.at(P)[:, :TOP] * keep
    np.testing.assert_allclose(S[:, :TOP], want, atol=1e-12)
    assert (want > 0).sum() > 100 and (keep < 1).any()
    np.testing.assert_allclose(back.ers_at(scene, P) * back.cdgt_max_empty, S.sum(axis=1), atol=1e-9)  # compiled
    assert DirectionalModel(span=0.5, bandwidth=(0.08, 0.08, 0.3)).fit(samples, OPTIONS).gaussian is not None
