"""The estimate's geometric rule: a base whose arm base link stands in an obstacle is 0, as in the exact map."""

from __future__ import annotations

import numpy as np
import pytest

from ease_of_reach.blocking.footprint import base_regions, base_ring_of, blocked
from ease_of_reach.estimate import load_model

from conftest import make_scene


@pytest.fixture(scope="module")
def ring():
    return load_model().provenance_["arm"]["base_ring"]


def test_shipped_ring_is_the_arms(ring):
    from ease_of_reach.exact.evaluator import shared_arm

    assert base_ring_of(shared_arm(None)) == ring
    xy = np.asarray(ring["xy"])
    assert 0.03 < np.hypot(*xy.T).max() < 0.06  # the JACO's base is about 8 cm across


def test_blocked_bases_always_collide_in_the_exact_engine(ring):
    """Wherever the rule says 0, every configuration collides (the rule is sure, never a guess)."""
    from ease_of_reach.arm.collision import CollisionChecker, env_objects
    from ease_of_reach.exact.evaluator import shared_arm

    obstacles = [{"shape": "box", "position": [0.3, 0.2], "size": [0.12, 0.2, 0.1], "yaw": 0.5},
                 {"shape": "cylinder", "position": [-0.3, 0.25], "radius": 0.06, "height": 0.15}]
    sc = make_scene(obstacles)
    regions = base_regions(sc, ring, 0.01)
    assert regions is not None and regions[0].shape[0] == 2 and regions[3].shape == (2, 2, 2)
    rng = np.random.default_rng(0)
    p = rng.uniform([-0.5, 0.0], [0.5, 0.5], size=(4000, 2))
    inside = blocked(regions, p)
    assert 20 < inside.sum() < len(p) - 20
    arm = shared_arm(None)
    chk = CollisionChecker(arm, [o for o in env_objects(sc, 0.01) if o.kind == "obstacle"], self_collision=False)
    q = rng.uniform(arm.lower, arm.upper, size=(5, len(arm.lower)))
    for pi in p[inside][:60]:
        chk.set_base(np.array([pi[0], pi[1], sc.base_height]))
        assert all(chk.in_collision(qi) for qi in q)
    # and the rule keeps off bases clear of the obstacles
    far = np.array([[0.0, 0.45], [0.0, 0.0]])
    assert not blocked(regions, far).any()


def test_estimators_are_zero_there_and_unchanged_elsewhere(ring):
    sc = make_scene([{"shape": "box", "position": [-0.4, -0.15], "size": [0.2, 0.2, 0.2]}],
                    {"cells": 20, "spacing": 0.1})
    x, y = sc.grid_xy()
    p = np.column_stack([a.ravel() for a in np.meshgrid(x, y)])
    from ease_of_reach.estimate import shipped_model_path

    for kind in ("recheck", "eq4"):
        model = load_model(shipped_model_path(None, kind))
        with_rule = model.ers_at(sc, p)
        s = model.prepare(sc)
        object.__setattr__(s, "base_regions", None)
        if getattr(s, "kernel", None) is not None:  # the compiled count holds its own copy of the regions
            object.__setattr__(s, "kernel", None)
        without = model.ers_at(s, p)
        inside = blocked(base_regions(sc, ring, 0.01), p)
        assert inside.sum() >= 4  # the 0.2 m box holds several 0.1 m cells
        assert (with_rule[inside] == 0).all()
        # without the rule Eq. 4 is above 0 there; the per-direction estimate is 0 there anyway since it checks
        # the arm's home (2026-12-21: the box on the base meets every home branch, as in the exact map)
        assert (without[inside] > 0).any() if kind == "eq4" else (without[inside] == 0).all()
        assert np.array_equal(with_rule[~inside], without[~inside])


def test_meshes_and_clouds_do_not_apply_the_rule(ring, tmp_path):
    import trimesh

    trimesh.creation.box((0.2, 0.2, 0.2)).export(tmp_path / "b.stl")
    sc = make_scene([{"shape": "mesh", "file": str(tmp_path / "b.stl"), "position": [-0.4, -0.15]}])
    assert base_regions(sc, ring, 0.01) is None
    assert base_regions(make_scene([]), ring, 0.01) is None
    assert base_regions(sc, None, 0.01) is None


def test_rule_needs_the_obstacle_to_cover_the_ring_height(ring):
    """A mat 5 mm high, or a box under an arm mounted 3 cm above the table: the ring's widest outline
    may be above the obstacle, so the rule keeps off (review finding)."""
    mat = {"shape": "box", "position": [0.3, 0.2], "size": [0.2, 0.2, 0.005], "yaw": 0.0}
    assert base_regions(make_scene([mat]), ring, 0.01) is None
    d = make_scene([{**mat, "size": [0.2, 0.2, 0.025]}]).to_dict()
    d["arm"]["base_height"] = d["table"]["height"] + 0.03
    from ease_of_reach.scene import scene_from_dict

    assert base_regions(scene_from_dict(d), ring, 0.01) is None
    assert base_regions(make_scene([{**mat, "size": [0.2, 0.2, 0.1]}]), ring, 0.01) is not None
