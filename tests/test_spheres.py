"""The swept-sphere re-check (arm/spheres.py) is conservative: it never calls a colliding motion clear."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ease_of_reach.arm.collision import CollisionChecker, env_objects
from ease_of_reach.arm.model import load_arm
from ease_of_reach.arm.spheres import (
    SphereCover,
    SphereScene,
    SweptSpheres,
    hull_vertices,
    segments_clear,
    swept_aabb,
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


def test_segments_clear_never_misses_a_collision():
    """Random motions near the obstacles: whenever a dense coal check of the *unpadded* obstacles finds
    a collision on a segment, the re-check (padded obstacles, 0.01 rad pieces) reports it blocked: the
    1 cm padding covers what moves between two checked configurations (docs/MODEL.md)."""
    scene = load_default_scene()
    objects = [o for o in env_objects(scene, padding=0.01) if o.kind == "obstacle"]
    checker = CollisionChecker(ARM, objects, self_collision=False)
    base = np.array([-0.3, 0.1, scene.base_height])
    checker.set_base(base)
    swept = SweptSpheres(COVER, L, SphereScene.from_objects(objects, checker.world_T_base, COVER.joint))
    rng = np.random.default_rng(4)
    a = rng.uniform(ARM.lower, ARM.upper, (60, 6))
    b = a + rng.normal(0, 0.4, (60, 6))
    b = np.clip(b, ARM.lower, ARM.upper)
    step = 0.01
    clear = segments_clear(a, b, swept.maybe_hit, step, checker.in_collision)
    bare = CollisionChecker(ARM, [o for o in env_objects(scene, padding=0.0) if o.kind == "obstacle"],
                            self_collision=False)
    bare.set_base(base)
    dense_hit = []
    for k in range(len(a)):
        n = int(np.ceil(np.linalg.norm(b[k] - a[k]) / (step / 4))) + 1
        dense_hit.append(any(bare.in_collision(a[k] + t * (b[k] - a[k])) for t in np.linspace(0, 1, n)))
    dense_hit = np.array(dense_hit)
    assert not (clear & dense_hit).any()
    assert clear.any() and (~clear).any()  # the sample holds both kinds
