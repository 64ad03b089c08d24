"""Collision checking (ease_of_reach.arm.collision): hulls vs meshes, broad phase vs pairwise, padding."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from ease_of_reach.arm.collision import CollisionChecker, env_objects
from ease_of_reach.arm.model import get_arm, load_arm

HOME_Q = get_arm().home_q  # the default arm's home reference (rad)
from ease_of_reach.grasps import approach_directions, grasp_poses
from ease_of_reach.scene import load_default_scene


@pytest.fixture(scope="module")
def hull_arm():
    return load_arm(convex=True)


@pytest.fixture(scope="module")
def mesh_arm():
    return load_arm(convex=False)


@pytest.fixture(scope="module")
def scene():
    return load_default_scene()


def random_bases(rng, scene, n, rmin=0.15, rmax=0.7):
    """n base positions (world, m) at random distances/bearings from the cup, at the scene's base height."""
    cx, cy = scene.target.position
    r = rng.uniform(rmin, rmax, n)
    a = rng.uniform(-np.pi, np.pi, n)
    return np.column_stack([cx + r * np.cos(a), cy + r * np.sin(a), np.full(n, scene.base_height)])


def min_signed_distance(checker: CollisionChecker, q, pair_filter=None) -> float:
    """Smallest signed distance (m, < 0 is penetration) over the checker's registered pairs."""
    gm, gd = checker.geom_model, pin.GeometryData(checker.geom_model)
    pin.computeDistances(checker.model, checker.data, gm, gd, np.asarray(q, dtype=float))
    ds = [gd.distanceResults[k].min_distance for k, (i, j) in enumerate(checker.pairs)
          if pair_filter is None or pair_filter(gm.geometryObjects[i].name, gm.geometryObjects[j].name)]
    return float(min(ds))


# --------------------------------------------------------------------------------------------------
# 1. Hulls are never less conservative than meshes.
# --------------------------------------------------------------------------------------------------

def test_hull_model_at_least_as_conservative_as_meshes(hull_arm, mesh_arm, scene):
    rng = np.random.default_rng(11)
    hull = CollisionChecker(hull_arm, env_objects(scene, padding=0.0))
    mesh = CollisionChecker(mesh_arm, env_objects(scene, padding=0.0))
    bases = random_bases(rng, scene, 30)
    n = mesh_only = hull_only = both = 0
    missed = []
    for base in bases:
        hull.set_base(base)
        mesh.set_base(base)
        for q in rng.uniform(hull_arm.lower, hull_arm.upper, size=(20, 6)):
            n += 1
            m = mesh.in_collision_pairwise(q)
            hp = hull.in_collision_pairwise(q)
            hb = hull.in_collision(q)
            both += m and hp
            hull_only += hp and not m
            if m and not (hp and hb):
                mesh_only += 1
                missed.append((base.tolist(), q.tolist(), hp, hb, mesh.colliding_pairs(q)))
    print(f"{n} configs: both collide {both}, hull only {hull_only}, mesh only {mesh_only}")
    assert not missed, missed[:3]
    assert both > 0 and n - both - hull_only > 0  # the sample has both outcomes


# --------------------------------------------------------------------------------------------------
# 2. Broad phase agrees with the pairwise reference.
# --------------------------------------------------------------------------------------------------

def test_broadphase_agrees_with_pairwise(hull_arm, scene):
    rng = np.random.default_rng(5)
    checker = CollisionChecker(hull_arm, env_objects(scene, padding=0.01))
    n = agree = 0
    disagreements = []
    for base in random_bases(rng, scene, 40):
        checker.set_base(base)
        for q in rng.uniform(hull_arm.lower, hull_arm.upper, size=(25, 6)):
            n += 1
            a, b = checker.in_collision_pairwise(q), checker.in_collision(q)
            assert checker.in_collision(q, ignore_target=True) <= b  # ignoring the cup can only remove collisions
            assert bool(checker.colliding_pairs(q)) == checker.in_collision_pairwise(q)
            if a == b:
                agree += 1
            else:
                disagreements.append((base, q, a, b))
    print(f"broad phase vs pairwise: {agree}/{n} agree")
    assert agree >= 0.995 * n
    # Any disagreement is a grazing contact (numerical tolerance of GJK), never a real penetration.
    for base, q, a, b in disagreements:
        checker.set_base(base)
        d = min_signed_distance(checker, q)
        assert abs(d) < 1e-3, (base.tolist(), q.tolist(), a, b, d)


def test_same_query_same_answer_whatever_the_history(hull_arm, scene):
    """A checker's answer for q does not depend on what it checked before: the same 300
    configurations checked forwards, backwards and by a fresh checker each, broad phase and pairwise,
    get the same answers (before GJK's cached guesses were switched off, some did not)."""
    rng = np.random.default_rng(0)
    base = np.array([-0.4, 0.0, scene.base_height])
    objs = env_objects(scene, padding=0.0)
    Q = rng.uniform(hull_arm.lower, hull_arm.upper, size=(300, 6))
    a = CollisionChecker(hull_arm, objs)
    a.set_base(base)
    first = [a.in_collision_pairwise(q) for q in Q] + [a.in_collision(q) for q in Q]
    again = [a.in_collision_pairwise(q) for q in Q[::-1]][::-1] + [a.in_collision(q) for q in Q[::-1]][::-1]
    assert first == again
    fresh = []
    for q in Q[:40]:
        b = CollisionChecker(hull_arm, objs)
        b.set_base(base)
        fresh.append(b.in_collision(q))
    assert fresh == first[300:340]
    assert 0 < sum(first[300:]) < 300


def test_a_wrist_deep_in_a_box_collides():
    """The case that showed GJK's tolerance too loose: in the benchmark scene ``scene6`` the JACO's
    link 5 at this pre-grasp is 4.7 mm deep in a box (211 of its hull's vertices inside it), and coal
    at its default 1e-6 called the pair apart; at :data:`GJK_TOLERANCE` it collides."""
    from ease_of_reach.arm.collision import GJK_TOLERANCE
    from ease_of_reach.arm.spheres import hull_vertices
    from ease_of_reach.exact import ExactOptions
    from ease_of_reach.scene import load_scene
    from pathlib import Path

    sc = load_scene(Path(__file__).parents[1] / "benchmarks" / "scenes" / "scene6.yaml")
    arm = load_arm()
    ch = CollisionChecker(arm, env_objects(sc, ExactOptions().padding))
    ch.set_base(np.array([-0.15, -0.25, sc.base_height]))
    q = np.array([1.1090599314190182, 1.6756901577708865, 4.2270722259479285, 5.743545730011808,
                  1.049210527279019, -0.29001137025146817])
    gm, gd = ch.geom_model, ch.geom_data
    names = [g.name for g in gm.geometryObjects]
    i, k = names.index("j2s6s200_link_5_0"), names.index("obstacle_0")
    pin.updateGeometryPlacements(ch.model, ch.data, gm, gd, q)
    V = hull_vertices(gm.geometryObjects[i].geometry) @ gd.oMg[i].rotation.T + gd.oMg[i].translation
    local = (V - gd.oMg[k].translation) @ gd.oMg[k].rotation
    assert (np.abs(local) < np.asarray(gm.geometryObjects[k].geometry.halfSide)).all(axis=1).sum() > 100
    assert gd.collisionRequests[0].gjk_tolerance == GJK_TOLERANCE
    assert ch.in_collision(q) and ch.in_collision_pairwise(q)
    assert ("j2s6s200_link_5_0", "obstacle_0") in ch.colliding_pairs(q)


# --------------------------------------------------------------------------------------------------
# 3. Home, q = 0, padding.
# --------------------------------------------------------------------------------------------------

def test_home_is_free_and_zero_collides(hull_arm, scene):
    checker = CollisionChecker(hull_arm, env_objects(scene.empty()))
    for base in ([-0.5, 0.0], [0.0, -0.5], [-0.35, 0.35]):
        checker.set_base(np.array([*base, scene.base_height]))
        assert not checker.in_collision(HOME_Q), checker.colliding_pairs(HOME_Q)
        assert not checker.in_collision_pairwise(HOME_Q)
        assert checker.in_collision(np.zeros(6))
        assert checker.in_collision_pairwise(np.zeros(6))
    # q = 0 is a self-collision: it collides with no environment at all, the base link among the pairs.
    alone = CollisionChecker(hull_arm, [])
    assert alone.in_collision(np.zeros(6)) and alone.in_collision_pairwise(np.zeros(6))
    assert any("base" in a or "base" in b for a, b in alone.colliding_pairs(np.zeros(6)))
    assert not alone.in_collision(HOME_Q)


def _box_scene(scene, x, y, size, height):
    return scene.with_obstacles([{"shape": "box", "position": [x, y], "size": [size, size, height], "yaw": 0.0}])


def _distance_to_box(hull_arm, scene, base, q, x, y, size, height) -> float:
    checker = CollisionChecker(hull_arm, env_objects(_box_scene(scene, x, y, size, height), padding=0.0))
    checker.set_base(base)
    return min_signed_distance(checker, q, lambda a, b: b == "obstacle_0")


@pytest.mark.parametrize("padding", [0.01, 0.03])
def test_padding_inflates_obstacles(hull_arm, scene, padding):
    base = np.array([-0.5, 0.0, scene.base_height])
    q = HOME_Q
    p_ee = base + hull_arm.base_T_ee(q).translation
    size, height = 0.1, p_ee[2] - scene.table.height + 0.2  # a tall box beside the hand
    y = p_ee[1]

    def place(gap):
        """x of the box centre at which the arm's hulls are ``gap`` m from the (unpadded) box."""
        x = p_ee[0] + size / 2 + gap + 0.05
        for _ in range(20):
            d = _distance_to_box(hull_arm, scene, base, q, x, y, size, height)
            if abs(d - gap) < 1e-6:
                return x
            x -= d - gap
        raise AssertionError(f"could not place the box {gap} m from the arm (last distance {d})")

    def collides(x, pad):
        checker = CollisionChecker(hull_arm, env_objects(_box_scene(scene, x, y, size, height), padding=pad))
        checker.set_base(base)
        a, b = checker.in_collision(q), checker.in_collision_pairwise(q)
        assert a == b
        return a

    x_near = place(padding / 2)
    assert collides(x_near, padding)
    assert not collides(x_near, 0.0)
    x_far = place(1.5 * padding)
    assert not collides(x_far, padding)
    # Moving the box into the hand collides even without padding.
    assert collides(place(padding / 2) - padding, 0.0)


# --------------------------------------------------------------------------------------------------
# 4. ignore_target ignores the cup only.
# --------------------------------------------------------------------------------------------------

def _ik_world(hull_arm, base, T_world):
    ik = hull_arm.arm.ik()
    T = T_world.copy()
    T[:3, 3] -= base
    sol = ik.solve(T, q_ref=HOME_Q)
    return sol.q[0][sol.ok[0]]


def test_ignore_target_ignores_cup_not_obstacles(hull_arm, scene):
    box_xy = (0.0, -0.3)
    sc = scene.with_obstacles([{"shape": "box", "position": list(box_xy), "size": [0.1, 0.1, 0.15], "yaw": 0.0}])
    checker = CollisionChecker(hull_arm, env_objects(sc))
    base = np.array([-0.45, 0.0, sc.base_height])
    checker.set_base(base)
    p_cup = np.array([*sc.target.position, sc.table.height + sc.target.height / 2])
    k_from_base = int(np.argmin(np.linalg.norm(approach_directions() - [1.0, 0.0, 0.0], axis=1)))  # moving +x
    bearing = np.pi  # the base is on the -x side of the cup

    # The hand at the grasp, 2 cm past it: touches the cup (and nothing else).
    T = grasp_poses(p_cup, bearing, 0.1, offsets=[0.0, -0.02])[k_from_base]
    cup_hits = 0
    for T_k in T:
        for q in _ik_world(hull_arm, base, T_k):
            if checker.in_collision(q, ignore_target=True):
                continue
            assert not checker.in_collision_pairwise(q, ignore_target=True)
            if checker.in_collision(q):
                cup_hits += 1
                assert checker.in_collision_pairwise(q)
                assert {b for _, b in checker.colliding_pairs(q)} == {"target"}
    assert cup_hits > 0

    # The same grasp shape at the box: a collision that ignore_target must keep.
    p_box = np.array([*box_xy, sc.table.height + 0.075])
    bearing_box = float(np.arctan2(base[1] - box_xy[1], base[0] - box_xy[0]))
    box_hits = 0
    for T_k in grasp_poses(p_box, bearing_box, 0.1, offsets=[0.0])[:, 0]:
        for q in _ik_world(hull_arm, base, T_k):
            names = {b for _, b in checker.colliding_pairs(q)}
            if "obstacle_0" in names:
                box_hits += 1
                assert checker.in_collision(q, ignore_target=True)
                assert checker.in_collision_pairwise(q, ignore_target=True)
    assert box_hits > 0

    # And the table is not ignored either: the hand pushed 5 cm into the table top.
    T_low = grasp_poses(np.array([*sc.target.position, sc.table.height - 0.05]) + [0.1, 0.2, 0.0], bearing, 0.1,
                        offsets=[0.0])[16, 0]  # straight down
    qs = _ik_world(hull_arm, base, T_low)
    assert len(qs) > 0
    for q in qs:
        assert checker.in_collision(q, ignore_target=True)
        assert "table" in {b for _, b in checker.colliding_pairs(q)}


def test_hull_cache_gives_the_same_geometry_and_answers(tmp_path, monkeypatch, scene):
    """The hulls read back from the cache are the freshly built ones: the same points and faces, and
    the same collision answer in 300 random configurations at random bases."""
    from ease_of_reach.arm import hullcache
    from ease_of_reach.arm.model import Arm

    monkeypatch.setenv("ERS_CACHE_DIR", str(tmp_path))
    arm = get_arm()
    fresh = Arm(arm.spec, arm.source).load()  # a new Arm: nothing cached in the object
    assert len(list((tmp_path / "hulls").glob("*.bin"))) == 1
    cached = Arm(arm.spec, arm.source).load()
    assert hullcache.load(hullcache.arm_key(arm)) is not None
    for a, b in zip(fresh.collision_model.geometryObjects, cached.collision_model.geometryObjects):
        assert a.name == b.name and a.parentJoint == b.parentJoint
        assert np.array_equal(a.placement.homogeneous, b.placement.homogeneous)
        if hasattr(a.geometry, "points"):
            assert np.array_equal(np.asarray(a.geometry.points()), np.asarray(b.geometry.points()))
            assert a.geometry.num_polygons == b.geometry.num_polygons
    objs = env_objects(scene)
    c1, c2 = CollisionChecker(fresh, objs), CollisionChecker(cached, objs)
    rng = np.random.default_rng(5)
    lo, hi = fresh.lower, fresh.upper
    hits = 0
    for p in random_bases(rng, scene, 30):
        c1.set_base(p)
        c2.set_base(p)
        for q in rng.uniform(np.maximum(lo, -np.pi), np.minimum(hi, np.pi), (10, len(lo))):
            assert c1.in_collision(q) == c2.in_collision(q)
            hits += c1.in_collision(q)
    assert 0 < hits < 300  # both verdicts were exercised


def test_hull_cache_is_rebuilt_when_a_mesh_changes(tmp_path, monkeypatch):
    """A cached geometry whose mesh file's size or time changed is not used; nor a corrupt one."""
    import json

    from ease_of_reach.arm import hullcache

    monkeypatch.setenv("ERS_CACHE_DIR", str(tmp_path))
    arm = get_arm()
    key = hullcache.arm_key(arm)
    hullcache.save(key, load_arm(convex=True).collision_model)
    assert hullcache.load(key) is not None
    meta_path = tmp_path / "hulls" / f"{key}.json"
    meta = json.loads(meta_path.read_text())
    path = next(iter(meta["meshes"]))
    meta["meshes"][path][1] += 1  # as if the mesh had been touched since
    meta_path.write_text(json.dumps(meta))
    assert hullcache.load(key) is None
    hullcache.save(key, load_arm(convex=True).collision_model)
    (tmp_path / "hulls" / f"{key}.bin").write_bytes(b"not a geometry")
    assert hullcache.load(key) is None
