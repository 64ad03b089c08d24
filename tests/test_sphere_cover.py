"""The sphere cover (arm/spheres.py, :meth:`SphereCover.from_arm`) contains every hull of every shipped
arm, is read from the package and the cache, and a bad file is built again."""

from __future__ import annotations

import numpy as np
import pytest

from ease_of_reach.arm import spheres
from ease_of_reach.arm.catalog import shipped_arm_names
from ease_of_reach.arm.model import shared_arm
from ease_of_reach.arm.spheres import SphereCover, hull_vertices

ARMS = ["jaco", "panda", "ur5", "xarm7"]


def _hull_points(V: np.ndarray, rng) -> np.ndarray:
    """Points of the convex hull of ``V`` (n, 3): its vertices, points on its edges, convex combinations
    (many near the faces)."""
    from scipy.spatial import ConvexHull

    h = ConvexHull(V)
    edges = np.unique(np.sort(np.vstack([h.simplices[:, [0, 1]], h.simplices[:, [1, 2]], h.simplices[:, [0, 2]]]),
                              axis=1), axis=0)
    t = rng.uniform(0, 1, (len(edges), 3))
    on_edges = np.vstack([V[edges[:, 0]] + t[:, k:k + 1] * (V[edges[:, 1]] - V[edges[:, 0]]) for k in range(3)])
    inside = rng.dirichlet(np.ones(len(V)) * 0.05, size=500) @ V
    few = V[h.vertices]
    three = rng.dirichlet(np.ones(3), size=500)  # on the faces: three vertices of one facet
    face = h.simplices[rng.integers(0, len(h.simplices), 500)]
    on_faces = np.einsum("nk,nkd->nd", three, V[face])
    return np.vstack([few, on_edges, inside, on_faces])


@pytest.mark.parametrize("name", ARMS)
def test_every_hull_point_lies_in_a_sphere_of_its_geometry(name):
    """For each shipped arm, every vertex of each hull, points on its edges and faces and random convex
    combinations lie inside some sphere of that geometry (the spheres prove clearance only so)."""
    assert name in shipped_arm_names()
    arm = shared_arm(name)
    cover = SphereCover.from_arm(arm)
    rng = np.random.default_rng(0)
    for g, go in enumerate(arm.collision_model.geometryObjects):
        V = hull_vertices(go.geometry) @ go.placement.rotation.T + go.placement.translation
        idx = np.flatnonzero(cover.geom == g)
        assert len(idx) >= 1 and (cover.joint[idx] == go.parentJoint).all()
        P = _hull_points(V, rng)
        d = np.linalg.norm(P[:, None, :] - cover.centre[idx][None], axis=-1)
        assert (d <= cover.radius[idx][None]).any(axis=1).all(), (name, go.name)


def test_the_cover_is_tighter_than_the_cylinder_slices():
    """The Panda's base link and the JACO's last link: their spheres reach beyond the hull (on average
    over directions, :func:`~ease_of_reach.arm.spheres._excess`) less than half as far as the axial
    cover's slices (3 of 0.128 m and 3 of 0.059 m), with no more spheres."""
    D = spheres._directions(100)
    for name, geom, old in (("panda", 0, 0.128), ("jaco", 6, 0.059)):
        arm = shared_arm(name)
        cover = SphereCover.from_arm(arm)
        go = arm.collision_model.geometryObjects[geom]
        V = hull_vertices(go.geometry) @ go.placement.rotation.T + go.placement.translation
        axial = spheres._axial_cover(V, 8)
        assert axial[:, 3].max() == pytest.approx(old, abs=1e-3)
        i = cover.geom == geom
        mine = np.column_stack([cover.centre[i], cover.radius[i]])
        assert len(mine) <= len(axial) and mine[:, 3].max() < old
        assert spheres._excess(mine, V, D) < 0.5 * spheres._excess(axial, V, D)


def test_a_box_and_a_flat_hull_are_covered():
    """A box (8 vertices) is covered piece by piece; a flat square (no volume) by the axial slices."""
    rng = np.random.default_rng(1)
    box = np.array([[x, y, z] for x in (-0.1, 0.1) for y in (-0.02, 0.02) for z in (-0.01, 0.01)])
    S = spheres._cover_hull(box, 8)
    P = _hull_points(box, rng)
    assert (np.linalg.norm(P[:, None] - S[None, :, :3], axis=-1) <= S[None, :, 3]).any(axis=1).all()
    assert 1 < len(S) <= 8 and S[:, 3].max() < np.linalg.norm([0.1, 0.02, 0.01])
    flat = np.array([[x, y, 0.0] for x in (-0.05, 0.05) for y in (-0.05, 0.05)])
    F = spheres._cover_hull(flat, 8)
    w = rng.dirichlet(np.ones(4), size=300) @ flat
    assert (np.linalg.norm(np.vstack([flat, w])[:, None] - F[None, :, :3], axis=-1) <= F[None, :, 3]).any(axis=1).all()


@pytest.mark.parametrize("name", ARMS)
def test_the_shipped_arms_covers_are_read_from_the_package(tmp_path, monkeypatch, name):
    """Every shipped arm's cover is in the package (``benchmarks/ship_hull_bounds.py``), equal to what its
    hulls give: nothing is built or written to the cache."""
    monkeypatch.setenv("ERS_CACHE_DIR", str(tmp_path))
    spheres._COVERS.clear()
    arm = shared_arm(name)
    got, built = SphereCover.from_arm(arm), SphereCover.build(arm)
    assert not list(tmp_path.glob("hulls/cover-*.npz"))
    for field in ("joint", "centre", "radius", "geom", "axes", "points", "oMi0"):
        assert np.array_equal(getattr(got, field), getattr(built, field)), (name, field)


def test_the_cover_is_kept_and_a_bad_file_is_built_again(tmp_path, monkeypatch):
    monkeypatch.setenv("ERS_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(spheres, "packaged_bounds_dir", lambda: tmp_path / "none shipped")
    spheres._COVERS.clear()
    arm = shared_arm("panda")
    built = SphereCover.build(arm)
    got = SphereCover.from_arm(arm)
    (path,) = (tmp_path / "hulls").glob("cover-*.npz")
    assert np.array_equal(got.radius, built.radius) and np.array_equal(got.centre, built.centre)
    whole = path.read_bytes()
    for bad in (b"not an npz", whole[:len(whole) // 2]):
        path.write_bytes(bad)
        spheres._COVERS.clear()
        again = SphereCover.from_arm(arm)
        assert np.array_equal(again.radius, built.radius)
        with np.load(path, allow_pickle=False) as z:  # written again, whole
            assert np.array_equal(z["centre"], built.centre)
    # a readable file whose spheres do not fit the arm's geometries is not used
    np.savez(path, joint=built.joint[:-1], centre=built.centre[:-1], radius=built.radius[:-1], geom=built.geom[:-1])
    spheres._COVERS.clear()
    assert np.array_equal(SphereCover.from_arm(arm).radius, built.radius)
    # the process keeps it: a file removed now is not needed again
    path.unlink()
    assert np.array_equal(SphereCover.from_arm(arm).centre, built.centre)
    assert not path.exists()
