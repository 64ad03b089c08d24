"""The one re-check of cached motions (arm/recheck.py): conservative, coal's verdict, the same for both users."""

from __future__ import annotations

import numpy as np
import pytest

from ease_of_reach.arm.collision import CollisionChecker, env_objects
from ease_of_reach.arm.model import shared_arm
from ease_of_reach.arm.recheck import CONFIGURATIONS, Motions, Recheck, RecheckOptions
from ease_of_reach.scene import load_default_scene

SCENE = load_default_scene()
ARM = shared_arm(SCENE.arm.name)
RECHECK = Recheck(ARM)
BASE = np.array([-0.3, 0.1, SCENE.base_height])


def _objects(padding: float):
    return [o for o in env_objects(SCENE, padding=padding) if o.kind == "obstacle"]


def _segments(n: int, seed: int):
    rng = np.random.default_rng(seed)
    a = rng.uniform(ARM.lower, ARM.upper, (n, ARM.model.nq))
    b = np.clip(a + rng.normal(0, 0.4, a.shape), ARM.lower, ARM.upper)
    return a, b


def _motions(chains, base=BASE) -> Motions:
    """One motion of each chain of configurations (k, dof), the base at ``base`` (world)."""
    q = np.vstack(chains)
    owner = np.concatenate([[m] * len(c) for m, c in enumerate(chains)]).astype(np.int64)
    steps = np.concatenate([[True] * (len(c) - 1) + [False] for c in chains])
    return Motions(q, owner, np.tile(base[:2], (len(chains), 1)), float(base[2]), steps)


def test_segments_never_miss_a_collision():
    """Random segments near the obstacles: whenever a dense coal check of the *unpadded* obstacles finds
    a collision on one, the re-check of the padded obstacles every 0.01 rad reports it blocked (the 1 cm
    padding covers what moves between two checked configurations, docs/MODEL.md)."""
    probes = [RECHECK.probe([o]) for o in _objects(0.01)]
    a, b = _segments(60, 4)
    step = 0.01
    blocked = RECHECK.blocked(probes, _motions([np.stack([x, y]) for x, y in zip(a, b)]),
                              RecheckOptions(max_joint_step=step))
    bare = CollisionChecker(ARM, _objects(0.0), self_collision=False)
    bare.set_base(BASE)
    dense = np.array([any(bare.in_collision(x + t * (y - x))
                          for t in np.linspace(0, 1, int(np.ceil(np.linalg.norm(y - x) / (step / 4))) + 1))
                      for x, y in zip(a, b)])
    assert not (dense & ~blocked).any()
    assert blocked.any() and (~blocked).any()  # the sample holds both kinds


def test_a_motion_falls_with_its_first_blocked_segment():
    """A motion of several segments is blocked exactly when one of its segments is, checked alone; one
    probe of all the obstacles says what one probe each says."""
    objects = _objects(0.01)
    each = [RECHECK.probe([o]) for o in objects]
    together = [RECHECK.probe(objects)]
    a, b = _segments(48, 5)
    opts = RecheckOptions(max_joint_step=0.02)
    alone = RECHECK.blocked(each, _motions([np.stack([x, y]) for x, y in zip(a, b)]), opts)
    chains = [np.vstack([a[k], b[k], a[k + 1], b[k + 1], a[k + 2], b[k + 2]]) for k in range(0, 48, 3)]
    # the chains' joining segments b[k] -> a[k + 1] are motions too: check them alone as well
    joins = RECHECK.blocked(each, _motions([np.stack([c[i], c[i + 1]]) for c in chains for i in (1, 3)]), opts)
    grouped = RECHECK.blocked(each, _motions(chains), opts)
    want = alone.reshape(-1, 3).any(axis=1) | joins.reshape(-1, 2).any(axis=1)
    np.testing.assert_array_equal(grouped, want)
    np.testing.assert_array_equal(RECHECK.blocked(together, _motions(chains), opts), want)
    assert grouped.any() and (~grouped).any()


def test_the_configurations_alone_are_coals_verdict(monkeypatch):
    """With the configurations alone (the estimate's option), a motion is blocked exactly when coal finds
    one of its configurations colliding; the compiled pass and the three tests one after the other agree;
    ``need`` leaves the other motions unchecked (False)."""
    from ease_of_reach.arm import kernels

    objects = _objects(0.01)
    probes = [RECHECK.probe([o]) for o in objects]
    rng = np.random.default_rng(6)
    chains = [ARM.arm.home_q + rng.normal(0, 0.9, (5, ARM.model.nq)) for _ in range(120)]
    motions = _motions(chains)
    coal = CollisionChecker(ARM, objects, self_collision=False)
    coal.set_base(BASE)
    want = np.array([any(coal.in_collision(q) for q in c) for c in chains])
    got = RECHECK.blocked(probes, motions, CONFIGURATIONS)
    np.testing.assert_array_equal(got, want)
    assert want.any() and (~want).any()
    need = np.arange(len(chains)) % 2 == 0
    np.testing.assert_array_equal(RECHECK.blocked(probes, motions, CONFIGURATIONS, need), want & need)
    monkeypatch.setattr(kernels, "body_codes", lambda *a, **k: None)
    np.testing.assert_array_equal(RECHECK.blocked(probes, motions, CONFIGURATIONS), want)


def test_the_probes_frame_moves_nothing():
    """The same obstacles and motions in another frame (the estimate's: the probes' origin moved, each
    motion's base with it) give the same verdicts."""
    objects = _objects(0.01)
    rng = np.random.default_rng(7)
    chains = [ARM.arm.home_q + rng.normal(0, 0.9, (4, ARM.model.nq)) for _ in range(80)]
    origin = np.array([0.4, -0.2, 0.75])
    world = RECHECK.blocked([RECHECK.probe([o]) for o in objects], _motions(chains), CONFIGURATIONS)
    moved = RECHECK.blocked([RECHECK.probe([o], origin) for o in objects], _motions(chains, BASE - origin),
                            CONFIGURATIONS)
    np.testing.assert_array_equal(world, moved)
    assert world.any() and (~world).any()


def test_options_say_what_is_wrong():
    with pytest.raises(ValueError, match="max_joint_step"):
        RecheckOptions(max_joint_step=0.0)
    with pytest.raises(ValueError, match="initial_step"):
        RecheckOptions(initial_step=-1.0)


def test_swept_boxes_are_those_of_each_motions_segments():
    """A motion's swept box is swept_aabbs' box of its configurations and steps (the same numbers), moved
    to its base, and holds the spheres of every configuration."""
    from types import SimpleNamespace

    from ease_of_reach.arm.spheres import swept_aabbs

    rng = np.random.default_rng(8)
    recs = [SimpleNamespace(approach=ARM.arm.home_q + rng.normal(0, 0.5, (8, ARM.model.nq)),
                            path=ARM.arm.home_q + rng.normal(0, 0.5, (int(rng.integers(2, 6)), ARM.model.nq)))
            for _ in range(9)]
    motions = Motions.of_records(recs, RecheckOptions(path=True), BASE[:2], BASE[2])
    got = RECHECK.swept_boxes(motions)
    segs = [(np.vstack([r.approach, r.path, r.approach[:-1], r.path[:-1]]),
             np.vstack([r.approach, r.path, r.approach[1:], r.path[1:]])) for r in recs]
    want = swept_aabbs(RECHECK.cover, RECHECK.sweep_L, [a for a, _ in segs], [b for _, b in segs])
    np.testing.assert_array_equal(got, want + BASE)
    for r, box in zip(recs, got):  # every configuration's spheres inside its motion's box
        C = RECHECK.cover.centres(np.vstack([r.approach, r.path])) + BASE
        rad = RECHECK.cover.radius[None, :, None]
        assert ((C - rad).min(axis=(0, 1)) >= box[0]).all() and ((C + rad).max(axis=(0, 1)) <= box[1]).all()


def test_a_meshs_hull_in_the_compiled_pass_is_coals_verdict():
    """A mesh's inflated hull checked by the compiled pass (a kind-2 probe: the spheres against towers
    that hold it, GJK on the arm's hulls against the polytope itself) blocks exactly the motions coal
    blocks, for four benchmark meshes (a cone, a capsule, an L-shaped block, a wedge) in reach of the
    arm; the probe without the option (the spheres on the face planes, coal on all they flag) agrees."""
    from pathlib import Path

    from ease_of_reach.arm import kernels
    from ease_of_reach.scene import scene_from_dict

    meshes = Path(__file__).resolve().parents[1] / "benchmarks" / "scenes" / "heldout" / "meshes"
    d = SCENE.model_dump(mode="json")
    rng = np.random.default_rng(8)
    chains = [ARM.arm.home_q + rng.normal(0, 0.9, (5, ARM.model.nq)) for _ in range(150)]
    motions = _motions(chains)
    seen = 0
    for k, name in enumerate(("cone.stl", "capsule.stl", "lblock.stl", "wedge.stl")):
        d["obstacles"] = [{"shape": "mesh", "file": str(meshes / name), "position": [-0.18, 0.3 - 0.2 * k],
                           "yaw": 0.3 * k}]
        objects = [o for o in env_objects(scene_from_dict(d), padding=0.01) if o.kind == "obstacle"]
        (probe,) = fast = [RECHECK.probe(objects, polytope=True)]
        assert probe.prim is not None and probe.prim[0] == kernels.POLYTOPE
        coal = CollisionChecker(ARM, objects, self_collision=False)
        coal.set_base(BASE)
        want = np.array([any(coal.in_collision(q) for q in c) for c in chains])
        np.testing.assert_array_equal(RECHECK.blocked(fast, motions, CONFIGURATIONS), want)
        np.testing.assert_array_equal(RECHECK.blocked([RECHECK.probe(objects)], motions, CONFIGURATIONS), want)
        seen += int(want.any() and (~want).any())
    assert seen >= 3  # the samples hold both kinds
