"""The hulls' bounds (arm/spheres.py, HullBounds): a verdict they give is coal's, in C as in NumPy."""

from __future__ import annotations

import dataclasses
import functools

import coal
import numpy as np
import pinocchio as pin
import pytest
from scipy.spatial import ConvexHull

from ease_of_reach.arm import kernels
from ease_of_reach.arm.collision import CollisionChecker, EnvObject
from ease_of_reach.arm.model import shared_arm
from ease_of_reach.arm.spheres import HullBounds, SphereCover, hull_vertices

ARMS = ["jaco", "panda"]


@functools.lru_cache(maxsize=None)
def _setup(name):
    arm = shared_arm(name)
    return arm, SphereCover.from_arm(arm), HullBounds.from_arm(arm)


def _se3(x, y, z, yaw=0.0):
    c, s = np.cos(yaw), np.sin(yaw)
    return pin.SE3(np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]), np.array([x, y, z]))


@pytest.mark.parametrize("name", ARMS)
def test_polytopes_contain_and_spheres_lie_inside_each_hull(name):
    arm, _, b = _setup(name)
    n_inner = 0
    for l, go in enumerate(arm.collision_model.geometryObjects):
        V = hull_vertices(go.geometry)
        W = b.vertices[b.vertex_offset[l]:b.vertex_offset[l + 1]]
        eq = ConvexHull(W).equations
        assert (V @ eq[:, :3].T + eq[:, 3] <= 1e-9).all(), go.name  # the hull inside its polytope
        assert np.linalg.norm(W - b.bounding[l, :3], axis=1).max() <= b.bounding[l, 3] + 1e-12
        S = b.inner[b.inner_offset[l]:b.inner_offset[l + 1]]
        n_inner += len(S)
        hull = ConvexHull(V).equations  # n.x + d <= 0 inside, |n| = 1: every face at least r from the centre
        if len(S):
            depth = (-(S[:, :3] @ hull[:, :3].T + hull[:, 3])).min(axis=1)
            assert (depth >= S[:, 3] + 0.9 * HullBounds.INNER_MARGIN).all(), go.name
    assert n_inner >= len(arm.collision_model.geometryObjects)


def _obstacle(kind, rng, near):
    """A box or an upright cylinder about 5 cm from point ``near`` (m): the arm near contact."""
    p = near + rng.normal(0.0, 0.05, 3)
    if kind == "box":
        h = rng.uniform(0.02, 0.15, 3)
        return EnvObject("obstacle_0", "obstacle", coal.Box(*(2 * h)), _se3(*p, rng.uniform(-np.pi, np.pi)))
    return EnvObject("obstacle_0", "obstacle", coal.Cylinder(rng.uniform(0.02, 0.12), rng.uniform(0.05, 0.4)), _se3(*p))


@pytest.mark.parametrize("name", ARMS)
@pytest.mark.parametrize("kind", ["box", "cylinder"])
def test_verdicts_are_coals(name, kind):
    """Random configurations near random obstacles: a sure collision is one coal finds, proven apart is
    free for coal; both verdicts occur often, and the C kernel and its NumPy twin give the same codes."""
    arm, cover, b = _setup(name)
    rng = np.random.default_rng(1 if kind == "box" else 2)
    counts = np.zeros(3, dtype=int)
    for _ in range(6):
        q = rng.uniform(arm.lower, arm.upper, (150, arm.model.nq))
        C = cover.centres(q[:1])[0]
        obj = _obstacle(kind, rng, C[rng.integers(len(C))])
        checker = CollisionChecker(arm, [obj], self_collision=False)
        q = q[:1] + rng.normal(0.0, 1.0, q.shape) * rng.uniform(0.0, 0.3, (len(q), 1))  # around the first
        off = np.zeros((len(q), 3))
        off[:, :2] = rng.uniform(-0.05, 0.05, (len(q), 2))
        codes = b.verdicts(cover, q, off, obj, obj.world_T_obj)
        twin = kernels.hull_verdicts_np(q, cover.axes, cover.points, cover.oMi0, off, *b.consts.arrays,
                                        0 if kind == "box" else 1, obj.world_T_obj.rotation,
                                        obj.world_T_obj.translation,
                                        np.resize(np.asarray(obj.geometry.halfSide if kind == "box" else
                                                             [obj.geometry.radius, obj.geometry.halfLength]), 3), 1e-6)
        assert np.array_equal(codes, twin)
        for qi, o, c in zip(q, off, codes):
            checker.set_base(o)
            hit = checker.in_collision(qi)
            if c == kernels.COLLIDES:
                assert hit
            elif c == kernels.APART:
                assert not hit
        counts += np.bincount(codes, minlength=3)
    assert counts[kernels.APART] >= 50 and counts[kernels.COLLIDES] >= 50 and counts[kernels.UNDECIDED] >= 10, counts


def test_a_grasp_stops_at_its_first_sure_collision():
    """With groups (one grasp's configurations consecutive), the configurations after a sure collision
    in their run are not tested, in C as in NumPy; the others keep their codes."""
    arm, cover, b = _setup("jaco")
    rng = np.random.default_rng(3)
    q0 = rng.uniform(arm.lower, arm.upper, (1, arm.model.nq))
    C = cover.centres(q0)[0]
    obj = _obstacle("box", rng, C[len(C) // 2])
    q = q0 + rng.normal(0.0, 1.0, (300, arm.model.nq)) * rng.uniform(0.0, 0.3, (300, 1))
    group = np.repeat(np.arange(30), 10)
    group[150:] = np.repeat(np.arange(30, 45), 10)[::-1]  # runs, not sorted
    group[10:20] = group[0]  # a group in two runs: only a run's own collision skips the rest of it
    group[20:30] = -1
    off = np.zeros((len(q), 3))
    plain = b.verdicts(cover, q, off, obj, obj.world_T_obj)
    codes = b.verdicts(cover, q, off, obj, obj.world_T_obj, group=group)
    expect = kernels._skip_after_hits(plain, group)
    assert np.array_equal(codes, expect)
    skipped = codes == kernels.SKIPPED
    assert skipped.sum() >= 20 and np.array_equal(codes[~skipped], plain[~skipped])
    for g in np.unique(group):  # a group's verdict (some collision) is the same either way
        assert (plain[group == g] == kernels.COLLIDES).any() == (codes[group == g] == kernels.COLLIDES).any()


def test_other_objects_get_no_verdict():
    arm, cover, b = _setup("jaco")
    obj = EnvObject("obstacle_0", "obstacle", coal.Sphere(0.1), _se3(0.3, 0.0, 0.2))
    assert b.verdicts(cover, np.zeros((2, arm.model.nq)), np.zeros((2, 3)), obj, obj.world_T_obj) is None


def test_bounds_are_kept_and_a_bad_file_is_built_again(tmp_path, monkeypatch):
    import dataclasses

    from ease_of_reach.arm import spheres

    monkeypatch.setenv("ERS_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(spheres, "packaged_bounds_dir", lambda: tmp_path / "none shipped")
    arm, _, built = _setup("jaco")
    got = HullBounds.for_arm(arm)
    (path,) = (tmp_path / "hulls").glob("bounds-*.npz")
    for f in dataclasses.fields(HullBounds):
        assert np.array_equal(getattr(got, f.name), getattr(built, f.name)), f.name
    whole = path.read_bytes()
    for bad in (b"not an npz", whole[:len(whole) // 2], whole[:-10]):
        path.write_bytes(bad)
        again = HullBounds.for_arm(arm)
        assert np.array_equal(again.support, built.support)
        with np.load(path, allow_pickle=False) as z:  # written again, whole
            assert np.array_equal(z["inner"], built.inner)
    # a readable file whose offsets do not fit its arrays is not used
    arrays = {f.name: getattr(built, f.name) for f in dataclasses.fields(HullBounds)}
    np.savez(path, **{**arrays, "inner_offset": arrays["inner_offset"] + 1})
    assert np.array_equal(HullBounds.for_arm(arm).inner_offset, built.inner_offset)


@pytest.mark.parametrize("name", ["jaco", "panda", "ur5", "xarm7"])
def test_the_shipped_arms_bounds_are_read_from_the_package(tmp_path, monkeypatch, name):
    """Every shipped arm's bounds are in the package (``benchmarks/ship_hull_bounds.py``), equal to what
    the arm's hulls give, so a new user's first command builds none: nothing is written to the cache."""
    import dataclasses

    from ease_of_reach.arm.catalog import shipped_arm_names
    from ease_of_reach.arm.model import shared_arm

    assert name in shipped_arm_names()
    monkeypatch.setenv("ERS_CACHE_DIR", str(tmp_path))
    arm = shared_arm(name)
    got, built = HullBounds.for_arm(arm), HullBounds.from_arm(arm)
    assert not list(tmp_path.glob("hulls/bounds-*.npz"))
    for f in dataclasses.fields(HullBounds):
        assert np.array_equal(getattr(got, f.name), getattr(built, f.name)), (name, f.name)


@pytest.mark.parametrize("name", ARMS)
def test_gjk_on_the_solid_hulls_is_coal_where_it_decides(name):
    """GJK on a solid hull's own vertices (the body check's last test before coal) never contradicts
    coal, against boxes and cylinders placed anywhere around the hull, and decides nearly every pair."""
    if not kernels.COMPILED:
        pytest.skip("no compiled kernels")
    arm, _, hb = _setup(name)
    rng = np.random.default_rng(5)
    req = coal.CollisionRequest()
    decided = contradicted = n = 0
    solids = [l for l in range(len(hb.joint)) if hb.solid_offset[l + 1] > hb.solid_offset[l]]
    assert solids
    for trial in range(600):
        l = solids[trial % len(solids)]
        go = arm.collision_model.geometryObjects[l]
        a, b = hb.solid_offset[l], hb.solid_offset[l + 1]
        V = hb.solid_points[a:b]
        no = hb.neighbour_offset[a:b + 1] - hb.neighbour_offset[a]
        nb = hb.neighbours[hb.neighbour_offset[a]:hb.neighbour_offset[b]]
        c0, r = V.mean(axis=0), np.linalg.norm(V - V.mean(axis=0), axis=1).max()
        R = pin.exp3(rng.normal(size=3))
        pc = c0 + rng.normal(size=3) * (r + 0.05) * 0.6
        kind = trial % 2
        if kind == 0:
            half = rng.uniform(0.01, 0.1, 3)
            shape = coal.Box(*(2 * half))
        else:
            half = np.array([rng.uniform(0.01, 0.06), rng.uniform(0.02, 0.1), 0.0])
            shape = coal.Cylinder(half[0], 2 * half[1])
        code = kernels.gjk_code(V, no, nb, pc, R, half, kind)
        hit = coal.collide(go.geometry, coal.Transform3s(), shape, coal.Transform3s(R, pc), req,
                           coal.CollisionResult()) > 0
        n += 1
        decided += code != kernels.UNDECIDED
        contradicted += (code == kernels.COLLIDES and not hit) or (code == kernels.APART and hit)
    assert contradicted == 0
    assert decided >= 0.98 * n


def test_the_vertex_graph_is_checked_when_read_back(tmp_path, monkeypatch):
    """A bounds file whose vertex graph points outside its hull is built again (the kernel follows it)."""
    monkeypatch.setenv("ERS_CACHE_DIR", str(tmp_path))
    arm, _, built = _setup("jaco")
    bad = dataclasses.replace(built, neighbours=built.neighbours + 10_000)
    assert not bad._consistent(arm.collision_model.ngeoms, len(built.directions))
    assert built._consistent(arm.collision_model.ngeoms, len(built.directions))
