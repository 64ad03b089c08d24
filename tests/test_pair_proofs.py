"""The exact engine's flagged pairs proven apart before coal (arm/spheres.py ``PairProofs``, the kernel
``ers_pairs_apart``): a pair is dropped only where coal finds it apart, so coal's verdict on what is
left is the configuration's; and the proofs take most of the pairs that are not near contact."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from ease_of_reach.arm import kernels
from ease_of_reach.scene import load_default_scene, load_scene

pytestmark = pytest.mark.skipif(not kernels.COMPILED, reason="the compiled kernels are not built")

ROOT = Path(__file__).resolve().parents[1]


def _evaluator(scene):
    from ease_of_reach.exact import ExactOptions
    from ease_of_reach.exact.engine import evaluator_for

    return evaluator_for(scene.to_dict(), ExactOptions().to_dict())


def _near_contact(ev, rng, bases: int, per_base: int):
    """Configurations at and around the boundary between free and colliding (bisection along random
    segments from a free configuration to a colliding one, then steps of 0.2 mrad about the boundary),
    each base with its own set: yields (base, Q (n, dof))."""
    ch, home = ev.checker, ev.arm.arm.home_q
    cx, cy = ev.scene.target.position
    done = 0
    while done < bases:
        a = rng.uniform(0.6 * np.pi, 1.4 * np.pi)  # the wheelchair's side of the cup (not in an obstacle)
        base = ev.base_world(cx + 0.45 * np.cos(a), cy + 0.45 * np.sin(a))
        ev.set_base(base)
        out, tries = [], 0
        while len(out) < per_base * 5 and tries < 2000:
            tries += 1
            q0, q1 = home + rng.normal(0, 0.3, len(home)), home + rng.normal(0, 1.0, len(home))
            if ch.in_collision(q0) or not ch.in_collision(q1):
                continue
            lo, hi = 0.0, 1.0
            for _ in range(14):
                mid = 0.5 * (lo + hi)
                lo, hi = (lo, mid) if ch.in_collision(q0 + mid * (q1 - q0)) else (mid, hi)
            d = (q1 - q0) / np.linalg.norm(q1 - q0)
            out.extend(q0 + hi * (q1 - q0) + k * 2e-4 * d for k in (-4, -1, 0, 1, 4))
        if len(out) >= per_base * 5:
            done += 1
            yield base, np.array(out)


def _check(ev, Q, approach, tally):
    """Each flagged pair of each configuration: dropped only where coal calls it apart (collision test
    and distance), and coal on what is left gives the whole test's verdict; with the configurations in
    one call (which ends at the first pair GJK finds overlapping: the later ones keep their lists) and
    one by one (where the tallies are counted)."""
    ch, cs, pp = ev.checker, ev.config_spheres, ev.pair_proofs
    hit, count, ids = cs.maybe_hit_pairs(Q, approach=approach)
    hit2, count2, ids2 = cs.maybe_hit_pairs(Q, approach=approach, proofs=pp)
    assert np.array_equal(hit, hit2) and (count2 <= count).all() and ((count2 < 0) == (count < 0)).all()
    one = [cs.maybe_hit_pairs(Q[n:n + 1], approach=approach, proofs=pp) for n in range(len(Q))]
    gm, gd = ch.geom_model, ch._data_for(False, approach)[0]
    for n, (q, c, row) in enumerate(zip(Q, count, ids)):
        if c < 0:
            continue
        whole = ch.in_collision(q, approach=approach)
        pin.updateGeometryPlacements(ch.model, ch.data, gm, gd, q)
        coal = {p: (pin.computeCollision(gm, gd, p), pin.computeDistance(gm, gd, p).min_distance)
                for p in row[:c].tolist()}
        for c2, row2, counted in ((count2[n], ids2[n], False), (one[n][1][0], one[n][2][0], True)):
            kept = row2[:c2].tolist()
            assert kept == [p for p in row[:c].tolist() if p in set(kept)]  # the rest, in order
            assert (c2 > 0 and ch.pairs_collide(q, kept, approach=approach)) == whole
            for p, (collides, distance) in coal.items():
                if p not in kept:
                    assert not collides and distance > 0, (ch.pairs[p], distance)
                if not counted:
                    continue
                kind = int(pp.kind[p])
                if p not in kept:
                    tally["dropped", kind] = tally.get(("dropped", kind), 0) + 1
                tally["collides"] = tally.get("collides", 0) + collides
                if distance > 5e-3 and not whole:  # (a colliding one's proofs end at its overlap)
                    tally["far"] = tally.get("far", 0) + 1
                    tally["far kept"] = tally.get("far kept", 0) + (p in kept)
                elif distance < 1e-3:
                    tally["near"] = tally.get("near", 0) + 1


def test_proofs_never_drop_a_pair_coal_calls_colliding():
    """On configurations near contact in the default scene (its table, padded cup, a box, a cylinder
    and a turned box), under both target rules (the approach's: the fingers against the unpadded cup),
    no pair coal calls colliding (or finds at distance 0) is dropped, the lists left give coal's whole
    verdict, every kind of pair (a hull and a box, a cylinder, another hull) is proven apart somewhere,
    and of the flagged pairs more than 5 mm apart in the configurations coal calls free at most 1 %
    stays with coal."""
    ev = _evaluator(load_default_scene())
    rng = np.random.default_rng(28)
    tally: dict = {}
    for _, Q in _near_contact(ev, rng, bases=4, per_base=12):
        for approach in (False, True):
            _check(ev, Q, approach, tally)
    assert tally["collides"] > 100 and tally.get("near", 0) > 50, tally
    assert all(tally.get(("dropped", k), 0) > 20 for k in (0, 1, 2)), tally
    assert tally["far"] > 20 and tally["far kept"] <= 0.01 * tally["far"], tally  # (the tight cover flags few)
    assert ev.pair_proofs.stats[1] > 0


def test_proofs_on_a_table_slab_and_random_configurations():
    """The same on a scene whose arm base is below a table slab (the slab's box padded on every side,
    the base link checked against it), at random configurations (many pairs deep in collision)."""
    data = load_default_scene().to_dict()
    data["arm"] = {"base_height": data["table"]["height"] - 0.2}
    from ease_of_reach.scene import Scene

    slab = Scene.model_validate(data)
    assert slab.table_is_slab
    ev = _evaluator(slab)
    rng = np.random.default_rng(5)
    tally: dict = {}
    cx, cy = slab.target.position
    for k in range(3):
        ev.set_base(ev.base_world(cx - 0.45, cy + 0.2 * (k - 1)))
        Q = ev.arm.arm.home_q + rng.normal(0, 0.8, (60, len(ev.arm.arm.home_q)))
        for approach in (False, True):
            _check(ev, Q, approach, tally)
    assert tally["collides"] > 50 and sum(tally.get(("dropped", k), 0) for k in (0, 1, 2)) > 20, tally


def test_meshes_and_point_clouds_stay_with_coal():
    """A mesh obstacle's pairs are never tried (kind -1: coal alone), a box's and the table's are."""
    ev = _evaluator(load_scene(ROOT / "benchmarks/scenes/heldout/heldout01.yaml"))
    ch, pp = ev.checker, ev.pair_proofs
    names = [ch.geom_model.geometryObjects[j].name for _, j in ch.pairs]
    mesh = [k for k, n in enumerate(names) if n.startswith("obstacle_")]
    assert mesh and (pp.kind[mesh] == -1).all()
    assert (pp.kind[[k for k, n in enumerate(names) if n == "table"]] == 0).all()


def test_bad_lists_are_refused():
    """The kernel trusts its lists: a pair index beyond the checker's, or counts longer than the rows,
    are a ValueError before the call."""
    ev = _evaluator(load_default_scene())
    pp = ev.pair_proofs
    Q = np.atleast_2d(ev.arm.arm.home_q)
    with pytest.raises(ValueError, match="beyond"):
        pp.prove(Q, np.array([1], dtype=np.int64), np.array([[len(ev.checker.pairs)]], dtype=np.int64))
    with pytest.raises(ValueError, match="counts"):
        pp.prove(Q, np.array([3], dtype=np.int64), np.zeros((1, 2), dtype=np.int64))
    count = np.array([-1], dtype=np.int64)  # the whole test: untouched
    assert pp.prove(Q, count, np.zeros((1, 2), dtype=np.int64)) and count[0] == -1


def test_the_pandas_box_fingers_are_proven_too():
    """The Panda's fingers are coal boxes, not convex hulls: their corners are their hull, so their
    pairs are tried too (no pair left to coal alone), and near contact in its default scene, under both
    target rules, no pair coal calls colliding is dropped, finger pairs among the dropped."""
    data = load_default_scene().to_dict()
    data["arm"] = {"name": "panda"}
    from ease_of_reach.scene import Scene

    ev = _evaluator(Scene.model_validate(data))
    pp, ch = ev.pair_proofs, ev.checker
    assert (pp.kind >= 0).all()
    names = [ch.geom_model.geometryObjects[i].name for i in range(ch.geom_model.ngeoms)]
    finger = {k for k, (i, j) in enumerate(ch.pairs) if "finger" in names[i] or "finger" in names[j]}
    assert finger
    before = pp.stats.copy()
    rng = np.random.default_rng(7)
    tally: dict = {}
    dropped_fingers = 0
    for _, Q in _near_contact(ev, rng, bases=2, per_base=8):
        for approach in (False, True):
            _check(ev, Q, approach, tally)
            _, count, ids = ev.config_spheres.maybe_hit_pairs(Q, approach=approach)
            _, c2, i2 = ev.config_spheres.maybe_hit_pairs(Q, approach=approach, proofs=pp)
            for row, c, row2, k in zip(ids, count, i2, c2):
                dropped_fingers += len((set(row[:c].tolist()) - set(row2[:k].tolist())) & finger)
    assert tally["collides"] > 20 and dropped_fingers > 0 and pp.stats[1] > before[1], tally
