"""The swept test of chains of configurations (``ConfigSpheres.unresolved``, ``kernels.swept_unresolved``):
it proves a configuration free only where its own spheres would, so the exact engine's motion checks
(``CellEvaluator._all_free``) give the same verdicts with it as without it."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from ease_of_reach.arm import kernels
from ease_of_reach.arm.model import load_arm
from ease_of_reach.arm.spheres import SphereCover
from ease_of_reach.scene import load_default_scene

ARM = load_arm()
COVER = SphereCover.from_arm(ARM)

needs_kernels = pytest.mark.skipif(not kernels.COMPILED, reason="the compiled kernels are not built")


def _evaluator():
    from ease_of_reach.exact import ExactOptions
    from ease_of_reach.exact.engine import evaluator_for

    return evaluator_for(load_default_scene().to_dict(), ExactOptions().to_dict())


def test_local_axes_turn_into_pinocchios_axes():
    """Each joint's axis in its own frame (``joint_axes_local``), turned by the joint's placement at a
    configuration, is pinocchio's axis there (the angular part of its Jacobian column)."""
    al = kernels.joint_axes_local(COVER.axes, COVER.oMi0)
    model = ARM.model
    data = model.createData()
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = rng.uniform(-2.0, 2.0, model.nq)
        M = COVER.joint_placements(q[None])[0]
        pin.computeJointJacobians(model, data, q)
        for j in range(model.nq):
            assert np.allclose(M[j + 1][:3, :3] @ al[j], data.J[3:, model.idx_vs[j + 1]], atol=1e-12)
            assert np.allclose(M[j + 1][:3, 3], data.oMi[j + 1].translation, atol=1e-12)


@pytest.mark.parametrize("arm_name", [None, "panda"])
def test_the_growth_bound_holds_in_a_joint_space_box(arm_name):
    """The bound the swept test grows a sphere by: over a box of half-extents h about m, a centre moves
    at most sum_j h_j l_j(m), l_j its distance from joint j's axis at m; of two bodies, the later one
    relative to the earlier by the joints after the earlier's. Checked at 2,000 random configurations
    of 20 random boxes (the corners included), for the JACO and the Panda (7 joints)."""
    arm = ARM if arm_name is None else load_arm(arm_name)
    cover = COVER if arm_name is None else SphereCover.from_arm(arm)
    rng = np.random.default_rng(5)
    al = kernels.joint_axes_local(cover.axes, cover.oMi0)
    dof = arm.model.nq
    sj = cover.joint
    for _ in range(20):
        m = rng.uniform(-2.5, 2.5, dof)
        h = rng.uniform(0.0, 0.3, dof) * (rng.random(dof) < 0.8)
        M = cover.joint_placements(m[None])[0]
        c = cover.centres(m[None])[0]  # (S, 3)
        lever = np.zeros((dof, len(sj)))
        for j in range(dof):
            w, o = M[j + 1][:3, :3] @ al[j], M[j + 1][:3, 3]
            d = c - o
            lever[j] = np.sqrt(np.maximum((d * d).sum(1) - (d @ w) ** 2, 0.0)) * (j < sj)
        grow = h @ lever
        corners = m + h * rng.choice([-1.0, 1.0], (50, dof))
        Q = np.vstack([m + h * rng.uniform(-1, 1, (50, dof)), corners])
        C = cover.centres(Q)
        assert (np.linalg.norm(C - c, axis=2) <= grow + 1e-12).all()
        # relative: the bodies on joints a < b; in joint a's frame the later one moves by joints after a
        for a, b in ((1, 4), (2, 6), (3, 5)):
            ka, kb = np.flatnonzero(sj == a), np.flatnonzero(sj == b)
            if not len(ka) or not len(kb):
                continue
            rel = (h[a:, None] * lever[a:][:, kb]).sum(0)
            d0 = np.linalg.norm(c[ka][:, None] - c[kb][None], axis=2)
            d = np.linalg.norm(C[:, ka][:, :, None] - C[:, kb][:, None], axis=3)
            assert (np.abs(d - d0) <= rel[None, None, :] + 1e-12).all()


@needs_kernels
def test_swept_runs_never_clear_what_the_spheres_flag():
    """Of chains of configurations near the default scene's table, cup and obstacles (straight segments
    from the home at the engine's resolution, and random walks), every configuration the swept test
    proves free is proven free by its own spheres, and so by coal; it proves most of the free ones, with
    fewer runs than configurations."""
    ev = _evaluator()
    cs, ch = ev.config_spheres, ev.checker
    rng = np.random.default_rng(9)
    cx, cy = load_default_scene().target.position
    stats = np.zeros(2, dtype=np.int64)
    total = proven = own_free = 0
    for k in range(12):
        a = rng.uniform(-np.pi, np.pi)
        p = ev.base_world(cx + 0.45 * np.cos(a), cy + 0.45 * np.sin(a))
        ev.set_base(p)
        home = ev.home(p)
        if home is None:
            continue
        for t in range(6):
            if t % 2:
                Q = home + np.cumsum(rng.normal(0, 0.01, (200, 6)), axis=0)  # a bent chain
            else:
                Q = ev._segment_points(home, home + rng.normal(0, 0.8, 6))
            u = cs.unresolved(Q, stats)
            maybe = cs.maybe_hit(Q)
            assert not (maybe & ~u).any()
            for q in Q[~u][::17]:
                assert not ch.in_collision(q)
            total += len(Q)
            proven += int((~u).sum())
            own_free += int((~maybe).sum())
    assert total > 2000 and proven > 0.5 * own_free
    assert stats[0] < total and stats[1] == total - proven


@needs_kernels
def test_the_motion_checks_give_the_same_verdicts_with_and_without_it():
    """``_all_free`` of segments from the home (free and blocked, at bases of the default scene with its
    obstacles) and of the approaches' points says what it says with the swept test left out."""
    ev = _evaluator()
    rng = np.random.default_rng(2)
    cx, cy = load_default_scene().target.position
    verdicts = []
    for k in range(10):
        a = rng.uniform(-np.pi, np.pi)
        p = ev.base_world(cx + rng.uniform(0.3, 0.6) * np.cos(a), cy + rng.uniform(0.3, 0.6) * np.sin(a))
        ev.set_base(p)
        home = ev.home(p)
        if home is None:
            continue
        for t in range(8):
            b = home + rng.normal(0, 0.9, 6)
            Q = ev._segment_points(home, b)
            with_it = ev._all_free(Q)
            ev.SWEPT_MIN = 10 ** 9
            try:
                without = ev._all_free(Q)
            finally:
                del ev.SWEPT_MIN
            assert with_it == without
            verdicts.append(with_it)
    assert any(verdicts) and not all(verdicts)


@needs_kernels
def test_the_swept_test_refuses_chains_of_another_arm():
    """Configurations with another number of joints than the cover's are refused with a clear error;
    a chain of one repeated configuration gets one verdict per configuration."""
    ev = _evaluator()
    cs = ev.config_spheres
    got = cs.unresolved(np.tile(ARM.arm.home_q, (5, 1)))
    assert got is not None and got.shape == (5,) and len(set(got.tolist())) == 1
    with pytest.raises(ValueError, match="local axes"):
        kernels.swept_unresolved(COVER.consts, cs.scene.consts, cs._pairs, cs._axes_local, np.zeros((3, 7)))


def test_the_motion_checks_stop_asking_a_swept_test_that_proves_nothing(monkeypatch):
    """Once the swept test has seen ``SWEPT_TRIAL`` configurations and proven under ``SWEPT_FLOOR`` of them
    free, ``_all_free`` tests its chains one by one (the same verdicts); before that, and where it
    proves enough, it asks it."""
    ev = _evaluator()
    p = ev.base_world(*(np.array(load_default_scene().target.position) + [-0.45, 0.0]))
    ev.set_base(p)
    home = ev.home(p)
    Q = ev._segment_points(home, home + 0.3)
    asked = []
    real = type(ev.config_spheres).unresolved
    monkeypatch.setattr(type(ev.config_spheres), "unresolved",
                        lambda self, Q, stats=None: asked.append(len(Q)) or real(self, Q, stats))
    saved = list(ev._swept_tally)
    try:
        ev._swept_tally[:] = [ev.SWEPT_TRIAL, 0]
        verdict = ev._all_free(Q)
        assert not asked
        ev._swept_tally[:] = [ev.SWEPT_TRIAL, ev.SWEPT_TRIAL]
        assert ev._all_free(Q) == verdict and asked == [len(Q)]
    finally:
        ev._swept_tally[:] = saved
