"""The sphere cover and its tests (arm/spheres.py, arm/kernels.py) are conservative: they never call a
colliding configuration or motion clear (the re-check itself: tests/test_recheck.py)."""

from __future__ import annotations

import numpy as np
import pytest
import pinocchio as pin

from ease_of_reach.arm.collision import CollisionChecker, env_objects
from ease_of_reach.arm.model import load_arm
from ease_of_reach.arm.spheres import (
    SphereCover,
    SphereScene,
    SweptSpheres,
    hull_vertices,
    swept_aabb,
    swept_aabbs,
    sweep_bounds,
)
from ease_of_reach.scene import load_default_scene

ARM = load_arm()
COVER = SphereCover.from_arm(ARM)
L = sweep_bounds(COVER, ARM.model)


def test_spheres_contain_every_hull():
    """Every hull vertex, and random points inside each hull, lie in one of its geometry's spheres."""
    rng = np.random.default_rng(0)
    for g, go in enumerate(ARM.collision_model.geometryObjects):
        V = hull_vertices(go.geometry) @ go.placement.rotation.T + go.placement.translation
        idx = np.nonzero(COVER.geom == g)[0]
        assert len(idx) >= 1
        w = rng.dirichlet(np.ones(len(V)) * 0.05, size=400)  # points inside the hull, many near faces
        P = np.vstack([V, w @ V])
        d = np.linalg.norm(P[:, None, :] - COVER.centre[idx][None], axis=-1)
        assert (d <= COVER.radius[idx][None] + 1e-9).any(axis=1).all(), go.name


def test_centres_match_pinocchio():
    q = np.random.default_rng(1).uniform(ARM.lower, ARM.upper, (20, 6))
    C = COVER.centres(q)
    data = ARM.model.createData()
    for n in range(len(q)):
        pin.forwardKinematics(ARM.model, data, q[n])
        for s in range(0, len(COVER.radius), 5):
            expect = data.oMi[int(COVER.joint[s])].act(COVER.centre[s])
            assert np.allclose(C[n, s], expect, atol=1e-12)


def test_sweep_bound_holds_along_segments():
    """Along a segment, each centre stays within h @ L of its position at the midpoint."""
    rng = np.random.default_rng(2)
    a = rng.uniform(ARM.lower, ARM.upper, (200, 6))
    b = a + rng.normal(0, 0.3, (200, 6))
    mid = 0.5 * (a + b)
    bound = (0.5 * np.abs(b - a)) @ L
    Cm = COVER.centres(mid)
    for t in (0.0, 0.17, 0.5, 0.83, 1.0):
        Ct = COVER.centres(a + t * (b - a))
        assert (np.linalg.norm(Ct - Cm, axis=-1) <= bound + 1e-9).all()


def test_swept_aabb_contains_the_spheres_along_the_motion():
    rng = np.random.default_rng(3)
    a = rng.uniform(ARM.lower, ARM.upper, (5, 6))
    b = a + rng.normal(0, 0.5, (5, 6))
    box = swept_aabb(COVER, L, a, b)
    for t in np.linspace(0, 1, 21):
        C = COVER.centres(a + t * (b - a))
        assert (C - COVER.radius[:, None] >= box[0] - 1e-9).all()
        assert (C + COVER.radius[:, None] <= box[1] + 1e-9).all()


def test_swept_aabbs_is_swept_aabb_of_each_set():
    """The batched boxes are each set's own box, bit for bit (sets of 1 to 40 segments)."""
    rng = np.random.default_rng(4)
    A = [rng.uniform(ARM.lower, ARM.upper, (n, 6)) for n in (1, 7, 40, 3)]
    B = [a + rng.normal(0, 0.4, a.shape) for a in A]
    boxes = swept_aabbs(COVER, L, A, B)
    assert boxes.shape == (4, 2, 3)
    for a, b, box in zip(A, B, boxes):
        assert np.array_equal(box, swept_aabb(COVER, L, a, b))


def test_compiled_kernels_match_their_numpy_twins():
    """The compiled kernels compute what the NumPy twins compute: centres to 1e-12 m, and the same hit
    verdicts for 2,000 configurations against the default scene's boxes, its cylinder and the table."""
    from ease_of_reach.arm import kernels

    if not kernels.COMPILED:
        pytest.skip("the compiled kernels are not built: the NumPy twins are the only implementation")
    rng = np.random.default_rng(6)
    q = rng.uniform(np.maximum(ARM.lower, -np.pi), np.minimum(ARM.upper, np.pi), (2000, 6))
    args = (COVER.axes, COVER.points, COVER.oMi0, COVER.joint, COVER.centre)
    C = kernels.sphere_centres(q, *args)
    assert np.allclose(C, kernels.sphere_centres_np(q, *args), rtol=0, atol=1e-12)
    scene = load_default_scene()
    ch = CollisionChecker(ARM, env_objects(scene))
    ch.set_base(np.array([scene.target.position[0] - 0.45, scene.target.position[1], scene.base_height]))
    sc = SphereScene.from_objects(ch.objects, ch.world_T_base, COVER.joint)
    assert len(sc.boxes_p) >= 2 and len(sc.cyl_p) >= 1
    r = COVER.radius[None, :] + rng.uniform(0, 0.05, (2000, len(COVER.radius)))
    prim = (sc.boxes_R, sc.boxes_p, sc.boxes_half, sc.box_mask, sc.cyl_p, sc.cyl_radius, sc.cyl_half, sc.cyl_mask)
    hit = kernels.spheres_hit_primitives(C, r, *prim)
    assert np.array_equal(hit, kernels.spheres_hit_primitives_np(C, r, *prim))
    assert np.array_equal(hit, kernels.spheres_hit_primitives(C, r, *prim, *COVER.groups))  # bounding spheres first
    assert 0 < hit.sum() < len(hit)


def test_config_spheres_never_clear_a_colliding_configuration():
    """ConfigSpheres proves a configuration free only when coal finds it free (2,000 random
    configurations at bases around the cup, table, cup and obstacles, self-collisions included), and
    proves most of the free ones; the self-pair test's compiled and NumPy twins agree."""
    from ease_of_reach.arm import kernels
    from ease_of_reach.arm.spheres import ConfigSpheres

    scene = load_default_scene()
    ch = CollisionChecker(ARM, env_objects(scene))
    cs = ConfigSpheres(COVER, ch)
    assert len(cs.self_pairs) == sum(1 for i, j in ch.pairs if j < ARM.collision_model.ngeoms)
    rng = np.random.default_rng(7)
    cx, cy = scene.target.position
    free = proven = 0
    for k in range(20):
        a = rng.uniform(-np.pi, np.pi)
        ch.set_base(np.array([cx + 0.45 * np.cos(a), cy + 0.45 * np.sin(a), scene.base_height]))
        cs.set_base()
        Q = ARM.arm.home_q + rng.normal(0, 0.8, (100, 6))
        maybe = cs.maybe_hit(Q)
        coll = np.array([ch.in_collision(q) for q in Q])
        assert not np.any(coll & ~maybe)  # never a colliding configuration proven free
        free += (~coll).sum()
        proven += (~maybe).sum()
        C = COVER.centres(Q)
        g, d = COVER.groups
        assert np.array_equal(kernels.self_spheres_hit(C, COVER.radius, g, d, cs.self_pairs),
                              kernels.self_spheres_hit_np(C, COVER.radius, g, cs.self_pairs))
        # the one-pass test (centres computed only where needed) says what the two passes say
        two = cs.scene.maybe_hit(C, COVER.radius, COVER) | kernels.pairs_hit(COVER.consts, cs._pairs, C)
        if kernels.COMPILED:
            assert np.array_equal(kernels.config_spheres_hit(COVER.consts, cs.scene.consts, cs._pairs, Q), two)
        assert np.array_equal(maybe, two)
    assert 0 < proven and proven > 0.3 * free


def test_the_numpy_twins_give_the_same_exact_checks():
    """Without the compiled kernels (ERS_NO_KERNELS=1, a fresh process) the exact engine gives the same
    statuses at a few bases of the default scene as with them."""
    import json
    import os
    import subprocess
    import sys

    from ease_of_reach.exact import verify_bases

    scene = load_default_scene()
    cx, cy = scene.target.position
    bases = [(cx - 0.45, cy + 0.1), (cx + 0.05, cy - 0.5), (cx - 0.3, cy - 0.35)]
    here = [v["statuses"] for v in verify_bases(scene, bases)]
    script = (
        "import json, sys\n"
        "from ease_of_reach.arm import kernels\n"
        "from ease_of_reach.exact import verify_bases\n"
        "from ease_of_reach.scene import load_default_scene\n"
        "assert not kernels.COMPILED\n"
        f"print(json.dumps([v['statuses'] for v in verify_bases(load_default_scene(), {bases!r})]))\n"
    )
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300,
                         env={**os.environ, "ERS_NO_KERNELS": "1"})
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout) == here
    assert any("ok" in s for s in here)


def test_swept_test_in_one_pass_is_the_two_pass_test():
    """SweptSpheres' one compiled pass (centres computed where needed, radii per segment) says what
    the centres-then-test kernels say, on segments all around the obstacles."""
    from ease_of_reach.arm import kernels
    from ease_of_reach.exact.evaluator import CellEvaluator

    if not kernels.COMPILED:
        pytest.skip("the compiled kernels are not built")
    ev = CellEvaluator(load_default_scene())
    try:
        rng = np.random.default_rng(2)
        cx, cy = load_default_scene().target.position
        for a in rng.uniform(-np.pi, np.pi, 4):
            ev.set_base(np.array([cx + 0.5 * np.cos(a), cy + 0.5 * np.sin(a), ev.checker.world_T_base.translation[2]]))
            sw = SweptSpheres(ev.cover, ev.sweep_L,
                              SphereScene.from_objects(ev.obstacle_objects, ev.checker.world_T_base, ev.cover.joint))
            Q = ARM.arm.home_q + rng.normal(0, 0.8, (2000, ARM.model.nq))
            H = np.abs(rng.normal(0, 0.03, Q.shape))
            r = sw.cover.radius[None, :] + H @ sw.L
            one = kernels.config_spheres_hit(sw.cover.consts, sw.scene.consts, None, Q, r)
            two = sw.scene.maybe_hit(sw.cover.centres(Q), r, sw.cover)
            assert np.array_equal(one, two) and np.array_equal(sw.maybe_hit(Q, H), two)
            assert 0.05 < two.mean() < 0.95  # both verdicts occur
    finally:
        ev.close()


def test_prepared_constants_survive_a_copy():
    """A copy of a kernel's prepared constants (pickle, deepcopy: e.g. a model sent to a Dask worker)
    holds its own arrays at its own addresses, not the original's."""
    import copy
    import pickle

    from ease_of_reach.arm.kernels import Consts

    c = Consts((np.arange(6.0).reshape(2, 3), np.float64), (np.array([1, 2]), np.int64))
    for d in (pickle.loads(pickle.dumps(c)), copy.deepcopy(c)):
        assert all(np.array_equal(a, b) and a.dtype == b.dtype for a, b in zip(c.arrays, d.arrays))
        assert d.ptrs == tuple(a.ctypes.data for a in d.arrays) and set(d.ptrs).isdisjoint(c.ptrs)


def test_compiled_kernels_say_may_touch_beyond_their_buffers():
    """Called past their stack buffers (more groups than they hold), the compiled tests report every
    configuration as "may touch" (the exact test then decides), never a silent "free". The Python
    wrappers never call them so (they take the NumPy path first); this calls the library directly."""
    from ease_of_reach.arm import kernels

    if not kernels.COMPILED:
        pytest.skip("the compiled kernels are not built")
    lib, N, S, G = kernels._LIB, 5, 4, 300
    C = np.zeros((N, S, 3))
    r = np.full(S, 0.01)
    groups = np.zeros((G, 3), dtype=np.int64)
    dref = np.zeros(S)
    hit = np.zeros(N, dtype=np.uint8)
    p = kernels._ptr
    lib.ers_spheres_hit_primitives(p(C), p(r), 0, N, S, p(groups), G, p(dref), None, None, None, None, 0,
                                   None, None, None, None, 0, p(hit))
    assert hit.all()
    hit[:] = 0
    lib.ers_self_spheres_hit(p(C), p(r), N, S, p(groups), G, p(dref), None, 0, p(hit))
    assert hit.all()
    hit[:] = 0
    q = np.zeros((N, 6))
    lib.ers_config_spheres_hit(p(q), N, 6, None, None, None, None, None, S, p(r), 0, p(groups), G, p(dref),
                               None, None, None, None, 0, None, None, None, None, 0, None, 0, p(hit))
    assert hit.all()
    hit[:] = 0
    count = np.zeros(N, dtype=np.int64)
    ids = np.zeros((N, 1), dtype=np.int64)
    lib.ers_config_spheres_pairs(p(q), N, 6, None, None, None, None, None, S, p(r), p(groups), G, p(dref),
                                 None, None, None, None, 0, None, None, None, None, 0, None, 0, None, 1, p(hit),
                                 p(count), p(ids))
    assert hit.all() and (count == -1).all()  # every pair to be checked


def test_coal_on_the_flagged_pairs_alone_gives_the_whole_tests_verdict():
    """The prefilter's list of pairs the spheres cannot prove apart (``maybe_hit_pairs``), checked by
    coal alone, gives what coal's whole test says, under both target rules (the default and the
    approach's, where the fingers meet the unpadded target), at bases around the cup of the default
    scene with its table, cup and obstacles; and the lists are short (under 10 of the ~60 pairs)."""
    from ease_of_reach.arm import kernels
    from ease_of_reach.exact import ExactOptions
    from ease_of_reach.exact.engine import evaluator_for

    if not kernels.COMPILED:
        pytest.skip("the compiled kernels are not built")
    scene = load_default_scene()
    ev = evaluator_for(scene.to_dict(), ExactOptions().to_dict())
    ch, cs = ev.checker, ev.config_spheres
    rng = np.random.default_rng(11)
    cx, cy = scene.target.position
    collided = listed = flagged = 0
    for k in range(12):
        a = rng.uniform(-np.pi, np.pi)
        ev.set_base(ev.base_world(cx + 0.45 * np.cos(a), cy + 0.45 * np.sin(a)))
        Q = ARM.arm.home_q + rng.normal(0, 0.8, (60, 6))
        for approach in (False, True):
            hit, count, ids = cs.maybe_hit_pairs(Q, approach=approach)
            assert np.array_equal(hit, cs.maybe_hit(Q))
            assert (count[~hit] == 0).all() and (count >= 0).all()
            for q, h, c, row in zip(Q, hit, count, ids):
                whole = ch.in_collision(q, approach=approach)
                assert (h and ch.pairs_collide(q, row[:c].tolist(), approach=approach)) == whole
                collided += whole
                listed += c
                flagged += h
    assert collided > 50 and flagged > collided
    assert listed < 10 * flagged < len(ch.pairs) * flagged / 5


def test_the_approach_rule_lists_the_fingers_with_the_unpadded_target():
    """Under the approach's rule a finger's slot against the (padded) target names the pair with the
    unpadded contact shape, under the default rule the padded one; no slot names an inactive pair."""
    from ease_of_reach.exact import ExactOptions
    from ease_of_reach.exact.engine import evaluator_for

    ev = evaluator_for(load_default_scene().to_dict(), ExactOptions().to_dict())
    ch, cs = ev.checker, ev.config_spheres
    default = set(cs._slot_pairs[(False, False)].arrays[0].tolist()) - {-1}
    approach = set(cs._slot_pairs[(False, True)].arrays[0].tolist()) - {-1}
    contact = set(ch._contact_pairs)
    assert contact and contact <= approach and not contact & default
    assert set(ch._finger_target_pairs) <= default and not set(ch._finger_target_pairs) & approach
    for (ig, ap), sp in cs._slot_pairs.items():
        gd = ch._data_for(ig, ap)[0]
        assert all(gd.activeCollisionPairs[p] for p in sp.arrays[0].tolist() if p >= 0)
    no_target = set(cs._slot_pairs[(True, False)].arrays[0].tolist())
    assert not no_target & (set(ch._target_pairs) | contact)


def test_the_approach_points_in_one_pass_are_the_step_by_step_points():
    """``_approach_points`` (all steps at once) gives, bit for bit and in the same order, what the step
    by step construction gives: each step's end, then ``_segment_points`` of the step; on 500 random
    approaches of 2-13 configurations, some steps an exact multiple of ``max_joint_step``."""
    from ease_of_reach.exact import ExactOptions
    from ease_of_reach.exact.engine import evaluator_for

    ev = evaluator_for(load_default_scene().to_dict(), ExactOptions().to_dict())
    rng = np.random.default_rng(1)
    for t in range(500):
        m = int(rng.integers(2, 14))
        C = np.cumsum(rng.normal(0, rng.choice([0.001, 0.01, 0.05, 0.2]), (m, 6)), axis=0) + rng.normal(0, 1, 6)
        if t % 7 == 0:
            C[1] = C[0] + 3 * ev.options.max_joint_step * np.eye(6)[t % 6]
        pts = []
        for a, b in zip(C[:-1], C[1:]):
            pts += [b[None, :], ev._segment_points(a, b)]
        assert np.array_equal(np.vstack(pts), ev._approach_points(C))
