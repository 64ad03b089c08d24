"""Compiled inner loops of the sphere tests (C, ``_kernels.c``, called through ctypes), each with its
NumPy twin.

The exact engine re-checks every cached empty-scene motion against a scene's obstacles with swept
spheres (:mod:`ease_of_reach.arm.spheres`): forward kinematics of thousands of configurations, then a
distance from each of the arm's ~44 spheres to each box and cylinder. In NumPy that is ~3 µs a
configuration, most of it temporaries and call overhead; compiled, a fraction of a microsecond.

* :func:`sphere_centres` — the spheres' centres (N, S, 3), base frame, m, for configurations (N, dof)
  rad: the product of exponentials of :meth:`~ease_of_reach.arm.spheres.SphereCover.joint_placements`.
* :func:`spheres_hit_primitives` — (N,) whether some sphere of a configuration touches some box or
  cylinder (the test of :meth:`~ease_of_reach.arm.spheres.SphereScene.maybe_hit`), stopping at the
  first hit.
* :func:`self_spheres_hit` — (N,) whether the spheres of some self-collision pair of geometries
  overlap (:class:`~ease_of_reach.arm.spheres.ConfigSpheres`).
* :func:`config_spheres_hit` — :func:`scene_hit` or :func:`pairs_hit` of configurations (N, dof)
  directly, computing a sphere's centre only when a test needs it (a group's bounding sphere first):
  the same verdicts, about twice as fast (the prefilter of :class:`~ease_of_reach.arm.spheres.ConfigSpheres`).
* :func:`scene_hit_rows` — :func:`scene_hit` of some rows of an array of centres, read in place (the
  body check's test of thousands of cached configurations near an obstacle), and :func:`sphere_boxes`,
  each configuration's box of spheres.
* :func:`hull_verdicts` — the body check's verdicts (:class:`~ease_of_reach.arm.spheres.HullBounds`) of
  configurations against one box or cylinder: a sure collision (a sphere inside a hull meets it), proven
  apart (a separating axis of a polytope that contains each hull), or undecided (coal decides). Like
  the sphere tests it only spares coal calls: the twins agree but for the last bits, and a verdict it
  gives is coal's (``tests/test_hull_bounds.py`` checks both).
* :func:`body_codes` — the body check of one obstacle in one pass: each configuration's box, its
  spheres (only the groups that may touch) and its hulls' bounds, a grasp left at its first sure
  collision; the configurations it leaves undecided go to coal. The verdicts of the three tests above
  one after the other, without the work whose result is known (``tests/test_body.py`` checks both).
* :func:`joint_placements` — the joint placements of configurations, as the body pass computes them,
  for the cached grasps (computed once, read by :func:`body_codes`).
* :func:`swept_unresolved` — the swept test of a chain of check points along a motion (the straight
  segments and the planner's edges, :meth:`~ease_of_reach.arm.spheres.ConfigSpheres.unresolved`): runs
  of consecutive points whose grown spheres (each by the joints' half-widths times its distance from
  their axes) prove them free, so only the others are tested one by one.
* :func:`pairs_apart` — the coal pairs that the sphere prefilter lists for configurations
  (:func:`config_spheres_pairs`, which calls it in the same pass when given its arguments), each tried
  against the hulls themselves before coal: a link's solid hull against a box or cylinder, or two
  links' hulls, proven apart by their bounding spheres or a support plane GJK finds on the hulls'
  vertices (:class:`~ease_of_reach.arm.spheres.PairProofs`); a pair is dropped only on that proof, so
  coal's verdict on the rest is the configuration's (``tests/test_pair_proofs.py``). No NumPy twin:
  without the compiled kernels nothing is dropped.
* :func:`directional_count` — the per-direction estimate's count of directions at many bases
  (:meth:`~ease_of_reach.blocking.directional.DirectionalModel.ers_at`; its NumPy code is the twin).
  Unlike the sphere tests it is an answer: the two agree to ~1e-15 (the order of a product and the
  last bit of ``exp`` may differ), which ``tests/test_directional.py`` checks.
* :func:`ik_rows` — a searched redundant joint's IK rows after EAIK (:meth:`~ease_of_reach.arm.ik.ArmIK._verified`,
  its NumPy twin): wrapped into the limits, their limit bits, verified by forward kinematics. An answer
  too, so the same arithmetic in the same order: bit for bit the twin's (``tests/test_redundancy.py``).
* :func:`follow_approaches` — an IK column's branches followed step by step to the nearest solution
  (:meth:`~ease_of_reach.exact.evaluator.CellEvaluator.approach_configs_of`, its twin): the same sums in
  the same order and the same choices, bit for bit (``tests/test_approach_follow.py``).

The sphere tests' twins compute the same formulas; their results may differ in the last bits (the order of the
floating-point operations differs). That changes no answer of the engine: these tests only decide
which configurations go to coal (and, :func:`config_spheres_pairs`, which of their pairs: the others
are proven apart, so this too relies on the cover containing every hull, as the sphere proof of a
free configuration always has; it has no NumPy twin, and without the compiled kernels every flagged
configuration gets coal's whole test), and a segment is blocked only when coal finds a collision at one of
the fixed dyadic check points, which every conservative test sends to coal (the argument is in
:meth:`~ease_of_reach.arm.recheck.Recheck._segments_hit`). ``tests/test_spheres.py`` checks the twins
against each other.

The C file is built by ``pip install`` (setuptools, the machine's C compiler: ``make`` does it). If the
built library is missing, or ``ERS_NO_KERNELS=1`` is set, the NumPy twins run: slower, the same maps.
Why C and not numba: numba and llvmlite are ~210 MB, and each process pays ~0.6 s to initialise
numba's compiler even with its cache (measured), which the exact check of one base cannot afford.
"""

from __future__ import annotations

import ctypes
import os

import numpy as np

from .rotation import rotations


#: The version of ``_kernels.c`` this module calls (``ers_kernels_version``); raised with any change of
#: a function's arguments, so that a library built from an older source is never called with new ones.
KERNELS_VERSION = 6


def _load():
    if os.environ.get("ERS_NO_KERNELS", "") not in ("", "0"):
        return None
    try:
        from . import _kernels
    except ImportError:
        return None
    lib = ctypes.CDLL(_kernels.__file__)
    try:
        lib.ers_kernels_version.restype = ctypes.c_int64
        built = int(lib.ers_kernels_version())
    except AttributeError:  # a library built from an older _kernels.c
        built = None
    if built != KERNELS_VERSION:  # its functions may take other arguments: never called, the twins run
        import warnings

        warnings.warn(f"{_kernels.__file__}: built from another _kernels.c (version {built}, this code "
                      f"needs {KERNELS_VERSION}); the NumPy twins run instead, slower. Rebuild it: "
                      "`pip install --no-deps -e .` in the checkout (make test does).", RuntimeWarning, stacklevel=2)
        return None
    try:
        return _declare(lib)
    except AttributeError:  # a symbol missing: the twins run
        return None


def _declare(lib):
    P, I = ctypes.c_void_p, ctypes.c_int64
    lib.ers_sphere_centres.argtypes = [P, I, I, P, P, P, P, P, I, P]
    lib.ers_sphere_centres.restype = None
    lib.ers_spheres_hit_primitives.argtypes = [P, P, I, I, I, P, I, P, P, P, P, P, I, P, P, P, P, I, P]
    lib.ers_spheres_hit_primitives.restype = None
    lib.ers_self_spheres_hit.argtypes = [P, P, I, I, P, I, P, P, I, P]
    lib.ers_self_spheres_hit.restype = None
    lib.ers_config_spheres_hit.argtypes = [P, I, I, P, P, P, P, P, I, P, I, P, I, P, P, P, P, P, I, P, P, P, P, I,
                                           P, I, P]
    lib.ers_config_spheres_hit.restype = None
    lib.ers_config_spheres_pairs.argtypes = [P, I, I, P, P, P, P, P, I, P, P, I, P, P, P, P, P, I, P, P, P, P, I, P, I,
                                             P, I, P, P, P]
    lib.ers_config_spheres_pairs.restype = None
    D = ctypes.c_double
    lib.ers_directional_count.argtypes = [P, I, P, P, I, P, P, I, P, P, P, P, I, I, P, P, I, I, D, D, D, D, P]
    lib.ers_directional_count.restype = None
    lib.ers_hull_verdicts.argtypes = [P, I, I, P, P, P, P, P, I, P, P, I, P, P, P, P, P, P, P, I, P, P, P, D, P]
    lib.ers_hull_verdicts.restype = None
    lib.ers_spheres_hit_rows.argtypes = [P, P, P, I, I, P, I, P, P, P, P, P, I, P, P, P, P, I, P]
    lib.ers_spheres_hit_rows.restype = None
    lib.ers_sphere_boxes.argtypes = [P, I, I, P, P, P]
    lib.ers_sphere_boxes.restype = None
    lib.ers_body_codes.argtypes = [P, I, P, P, I, P, D, P, P, P, P, P, P, P, P, P, P, I, P, P, I, P, P, P, P, P, I,
                                   P, P, P, P, I, I, P, P, I, P, P, P, P, P, P, P, I, P, P, P, D, P, P, P, P,
                                   P, P, P, P, D, P, P, I, I, P]
    lib.ers_body_codes.restype = None
    lib.ers_hand_columns.argtypes = [P, P, P, P, P, I, I, D, D, D, D, D, D, D, D, D, P]
    lib.ers_hand_columns.restype = None
    lib.ers_joint_placements.argtypes = [P, I, I, P, P, P, P]
    lib.ers_joint_placements.restype = None
    lib.ers_gjk_code.argtypes = [P, P, P, P, P, P, I, D, D]
    lib.ers_gjk_code.restype = ctypes.c_int64
    lib.ers_swept_unresolved.argtypes = [P, I, I, P, P, P, P, P, I, P, P, I, P, P, P, P, P, P, I, P, P, P, P, I, P,
                                         I, I, I, D, P, P]
    lib.ers_swept_unresolved.restype = None
    lib.ers_pairs_apart.argtypes = [P, I, I, P, P, I, P, P, P, I, P, P, P, P, P, P, P, I, P, P, P, P, P, P, P, P, D, P]
    lib.ers_pairs_apart.restype = None
    lib.ers_ik_rows.argtypes = [P, I, I, I, P, P, P, P, D, D, I, P, P, P, I, P, P, P, P, D, D, P, P, P]
    lib.ers_ik_rows.restype = None
    lib.ers_follow_approaches.argtypes = [P, P, I, I, I, P, I, D, P, P]
    lib.ers_follow_approaches.restype = ctypes.c_int64
    return lib


_LIB = _load()
#: Whether the compiled kernels are in use.
COMPILED = _LIB is not None


def joint_placements_np(q, axes, points, oMi0) -> np.ndarray:
    """``base_T_joint`` (N, dof + 1, 4, 4) for configurations ``q`` (N, dof) rad: product of exponentials."""
    q = np.atleast_2d(q)
    n = q.shape[0]
    dof = len(axes)
    out = np.empty((n, dof + 1, 4, 4))
    out[:, 0] = oMi0[0]
    G = np.broadcast_to(np.eye(4), (n, 4, 4)).copy()
    for j in range(dof):
        R = rotations(axes[j], q[:, j])
        r = points[j]
        Gj = np.zeros((n, 4, 4))
        Gj[:, :3, :3] = R
        Gj[:, :3, 3] = r - R @ r
        Gj[:, 3, 3] = 1.0
        G = G @ Gj
        out[:, j + 1] = G @ oMi0[j + 1]
    return out


def sphere_centres_np(q, axes, points, oMi0, sjoint, scentre) -> np.ndarray:
    """NumPy twin of :func:`sphere_centres`."""
    M = joint_placements_np(q, axes, points, oMi0)
    out = np.empty((M.shape[0], len(sjoint), 3))
    for j in np.unique(sjoint):
        idx = np.nonzero(sjoint == j)[0]
        out[:, idx] = scentre[idx] @ M[:, j, :3, :3].transpose(0, 2, 1) + M[:, j, None, :3, 3]
    return out


def self_spheres_hit_np(C, r, groups, pairs) -> np.ndarray:
    """NumPy twin of :func:`self_spheres_hit`."""
    hit = np.zeros(C.shape[0], dtype=bool)
    groups = np.asarray(groups, dtype=np.int64).reshape(-1, 3)
    for gi, gj in np.asarray(pairs, dtype=np.int64).reshape(-1, 2):
        a0, a1, _ = groups[gi]
        b0, b1, _ = groups[gj]
        d2 = ((C[:, a0:a1, None, :] - C[:, None, b0:b1, :]) ** 2).sum(axis=-1)
        rr = r[a0:a1, None] + r[None, b0:b1]
        hit |= (d2 < rr * rr).any(axis=(1, 2))
    return hit


def single_groups(S: int) -> tuple[np.ndarray, np.ndarray]:
    """Groups of one sphere each, for :func:`spheres_hit_primitives` (no hierarchy)."""
    i = np.arange(S, dtype=np.int64)
    return np.column_stack([i, i + 1, i]), np.zeros(S)


def spheres_hit_primitives_np(C, r, bR, bp, bh, bmask, cp, crad, chalf, cmask) -> np.ndarray:
    """NumPy twin of :func:`spheres_hit_primitives`."""
    hit = np.zeros(C.shape[0], dtype=bool)
    for R, p, h, m in zip(bR, bp, bh, bmask):
        L = (C - p) @ R  # box frame
        d = np.linalg.norm(np.maximum(np.abs(L) - h, 0.0), axis=-1)
        hit |= ((d < r) & m).any(axis=1)
    for p, rad, hh, m in zip(cp, crad, chalf, cmask):
        D = C - p
        dr = np.maximum(np.hypot(D[..., 0], D[..., 1]) - rad, 0.0)
        dz = np.maximum(np.abs(D[..., 2]) - hh, 0.0)
        hit |= ((np.hypot(dr, dz) < r) & m).any(axis=1)
    return hit


def _f(a) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float64)


def _fits(cover: "Consts") -> bool:
    """Whether the compiled kernels take sphere cover ``cover``: loaded, and within their fixed sizes (at
    most 63 joints, 256 sphere groups, 1024 spheres)."""
    axes, _, _, sjoint, _, _, groups, _ = cover.arrays
    return _LIB is not None and len(axes) + 1 <= 64 and len(groups) <= 256 and len(sjoint) <= 1024


def _ptr(a: np.ndarray) -> int:
    return a.ctypes.data


#: The addresses of arrays passed to the kernels again and again (the cached grasps' configurations,
#: centres, boxes, placements): ``{id(array): (weak reference, address)}``, an entry dropped when its
#: array is freed (reading an address costs 1-4 µs, a dozen of them as much as a small pass).
_ADDRESSES: dict = {}


def _kept_ptr(a: np.ndarray) -> int:
    """:func:`_ptr` of an array that outlives the call, its address kept while it lives."""
    import weakref

    k = id(a)
    got = _ADDRESSES.get(k)
    if got is not None and got[0]() is a:
        return got[1]
    p = a.ctypes.data
    _ADDRESSES[k] = (weakref.ref(a, lambda _, k=k: _ADDRESSES.pop(k, None)), p)
    return p


class Consts:
    """Contiguous copies of arrays that do not change (a sphere cover's, a scene's) and their
    addresses, made once: reading an array's address costs ~1.3 µs, as much as the kernel call."""

    __slots__ = ("arrays", "ptrs")

    def __init__(self, *pairs):
        """``pairs``: (array, dtype) each."""
        self.arrays = tuple(np.ascontiguousarray(a, dtype=t) for a, t in pairs)
        self.ptrs = tuple(_ptr(a) for a in self.arrays)

    def __reduce__(self):
        # a copy (pickle, deepcopy) takes the arrays, and its addresses are those of its own arrays
        return (Consts, tuple((a, a.dtype) for a in self.arrays))


class ObstacleConsts(Consts):
    """One padded box or upright cylinder as :func:`body_codes` takes it, made once per obstacle
    (:func:`obstacle_consts`): ``arrays`` its bound's lo (3,), hi (3,), ``Ro`` (3, 3), ``po`` (3,),
    ``half`` (3,), and ``kind``."""

    __slots__ = ("kind", "static")

    def __init__(self, kind: int, *pairs):
        super().__init__(*pairs)
        self.kind = int(kind)
        #: :func:`body_codes`' arguments that depend on this obstacle and the constants it is checked with
        #: alone, made at its first call with them: ``(constants, eps, before, after, kept)``
        self.static: tuple | None = None

    def __reduce__(self):
        return (ObstacleConsts, (self.kind, *((a, a.dtype) for a in self.arrays)))


def obstacle_consts(box: tuple[np.ndarray, np.ndarray], obstacle) -> ObstacleConsts:
    """:func:`body_codes`' ``box`` (lo (3,), hi (3,), m) and ``obstacle`` (``(kind, Ro, po, half)``) as
    constants, for an obstacle checked again and again (each tier of the body check, each scene it
    stays in): the conversions and addresses of every call made once. Kind 2's ``half`` is a polytope's
    packed array (:func:`polytope_half`)."""
    kind, Ro, po, half = obstacle
    f = np.float64
    half = np.asarray(half, dtype=f) if kind == POLYTOPE else np.resize(np.asarray(half, dtype=f), 3)
    return ObstacleConsts(kind, (np.reshape(box[0], 3), f), (np.reshape(box[1], 3), f), (np.reshape(Ro, (3, 3)), f),
                          (np.reshape(po, 3), f), (half, f))


#: :func:`body_codes`' obstacle kind of a convex polytope (0 a box, 1 an upright cylinder).
POLYTOPE = 2


def polytope_half(vertices: np.ndarray) -> np.ndarray:
    """A convex polytope (the convex hull of ``vertices`` (n, 3), in its own frame, m) packed as
    :func:`body_codes` reads a kind-2 obstacle's ``half``: its vertex count, its vertex graph's entry
    count, a sphere holding it (centre, radius), its hull's vertices, then its vertex graph (each
    vertex's neighbours along the hull's triangulated faces: a local maximum of a linear function on
    that graph is the maximum, so the compiled pass finds a support point by hill climbing), every
    number a float64."""
    from scipy.spatial import ConvexHull

    hull = ConvexHull(np.asarray(vertices, dtype=float))
    keep = hull.vertices
    index = np.full(len(hull.points), -1, dtype=np.int64)
    index[keep] = np.arange(len(keep))
    V = hull.points[keep]
    tri = index[hull.simplices]
    edges = np.unique(np.sort(np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [0, 2]]]), axis=1), axis=0)
    both = np.concatenate([edges, edges[:, ::-1]])
    both = both[np.lexsort((both[:, 1], both[:, 0]))]
    off = np.searchsorted(both[:, 0], np.arange(len(V) + 1))
    centre = 0.5 * (V.min(axis=0) + V.max(axis=0))
    radius = float(np.sqrt(((V - centre) ** 2).sum(axis=1)).max()) * (1.0 + 1e-12) + 1e-12
    return np.concatenate([[len(V), len(both)], centre, [radius], V.ravel(), off, both[:, 1]]).astype(np.float64)


def cover_consts(axes, points, oMi0, sjoint, scentre, radius, groups, dref) -> Consts:
    """The constants of a sphere cover, for :func:`cover_centres`, :func:`scene_hit`, :func:`pairs_hit`."""
    f, i = np.float64, np.int64
    return Consts((axes, f), (points, f), (oMi0, f), (sjoint, i), (scentre, f), (radius, f),
                  (np.asarray(groups).reshape(-1, 3), i), (dref, f))


def scene_consts(bR, bp, bh, bmask, cp, crad, chalf, cmask) -> Consts:
    """The constants of a scene's boxes and cylinders, for :func:`scene_hit`."""
    f, u = np.float64, np.uint8
    return Consts((np.asarray(bR).reshape(-1, 3, 3), f), (np.asarray(bp).reshape(-1, 3), f),
                  (np.asarray(bh).reshape(-1, 3), f), (bmask, u), (np.asarray(cp).reshape(-1, 3), f),
                  (np.asarray(crad).reshape(-1), f), (np.asarray(chalf).reshape(-1), f), (cmask, u))


def cover_centres(cover: Consts, q) -> np.ndarray:
    """:func:`sphere_centres` with a cover's prepared constants."""
    axes, points, oMi0, sjoint, scentre = cover.arrays[:5]
    q = np.atleast_2d(q)
    if _LIB is None or len(axes) + 1 > 64:
        return sphere_centres_np(q, axes, points, oMi0, sjoint, scentre)
    q = _f(q)
    out = np.empty((q.shape[0], len(sjoint), 3))
    pa, pp, po, pj, pc = cover.ptrs[:5]
    _LIB.ers_sphere_centres(_ptr(q), q.shape[0], q.shape[1], pa, pp, po, pj, pc, len(sjoint), _ptr(out))
    return out


def scene_hit(scene: Consts, cover: Consts, C: np.ndarray, r: np.ndarray) -> np.ndarray:
    """:func:`spheres_hit_primitives` with prepared constants, each geometry's bounding sphere first;
    ``r`` (S,) (the same radii for every configuration) or (N, S)."""
    bR, bp, bh, bm, cp, crad, chalf, cm = scene.arrays
    groups = cover.arrays[6]
    if _LIB is None or len(groups) > 256:
        return spheres_hit_primitives_np(C, r, bR, bp, bh, bm.astype(bool), cp, crad, chalf, cm.astype(bool))
    C = _f(C)
    N, S = C.shape[0], C.shape[1]
    r = _f(r)
    stride = 0 if r.ndim == 1 else S
    if r.shape[-1] != S or (r.ndim == 2 and r.shape[0] != N):
        raise ValueError(f"radii of shape {r.shape} for centres of shape {C.shape}")
    hit = np.zeros(N, dtype=np.uint8)
    pR, pp, ph, pm, pc, pr, pz, pcm = scene.ptrs
    _LIB.ers_spheres_hit_primitives(_ptr(C), _ptr(r), stride, N, S, cover.ptrs[6], len(groups), cover.ptrs[7],
                                    pR, pp, ph, pm, len(bp), pc, pr, pz, pcm, len(cp), _ptr(hit))
    return hit.view(bool)


def scene_hit_rows(scene: Consts, cover: Consts, C: np.ndarray, rows: np.ndarray, r: np.ndarray) -> np.ndarray:
    """:func:`scene_hit` of the configurations ``rows`` of ``C`` (N, S, 3), their centres read where
    they are (no gathered copy), at radii ``r`` (S,)."""
    groups = cover.arrays[6]
    rows = np.ascontiguousarray(rows, dtype=np.int64)
    if _LIB is None or len(groups) > 256 or not C.flags.c_contiguous or C.dtype != np.float64:
        return scene_hit(scene, cover, C[rows], r)
    r = _f(r)
    if rows.size and (rows.min() < 0 or rows.max() >= C.shape[0]):
        raise IndexError(f"rows outside the {C.shape[0]} configurations")
    hit = np.zeros(len(rows), dtype=np.uint8)
    pR, pp, ph, pm, pc, pr, pz, pcm = scene.ptrs
    _LIB.ers_spheres_hit_rows(_ptr(C), _ptr(rows), _ptr(r), len(rows), C.shape[1], cover.ptrs[6], len(groups),
                              cover.ptrs[7], pR, pp, ph, pm, len(scene.arrays[1]), pc, pr, pz, pcm,
                              len(scene.arrays[4]), _ptr(hit))
    return hit.view(bool)


def pairs_hit(cover: Consts, pairs: Consts, C: np.ndarray) -> np.ndarray:
    """:func:`self_spheres_hit` with prepared constants (``pairs``: a :class:`Consts` of the (P, 2)
    group pairs), at the cover's own radii."""
    groups, dref, radius = cover.arrays[6], cover.arrays[7], cover.arrays[5]
    (P,) = pairs.arrays
    if _LIB is None or len(groups) > 256:
        return self_spheres_hit_np(C, radius, groups, P)
    C = _f(C)
    hit = np.zeros(C.shape[0], dtype=np.uint8)
    _LIB.ers_self_spheres_hit(_ptr(C), cover.ptrs[5], C.shape[0], C.shape[1], cover.ptrs[6], len(groups),
                              cover.ptrs[7], pairs.ptrs[0], len(P), _ptr(hit))
    return hit.view(bool)


def config_spheres_hit(cover: Consts, scene: Consts, pairs: Consts | None, q, r: np.ndarray | None = None
                       ) -> np.ndarray | None:
    """(N,) whether some sphere of configuration ``q[n]`` (rad) touches the scene's boxes and cylinders
    or (``pairs``) the spheres of some self-collision pair of groups overlap: what :func:`scene_hit` of
    :func:`cover_centres` or :func:`pairs_hit` says, in one pass (the same tests). Radii: the cover's
    own, or ``r`` (N, S), m, one row a configuration (then no ``pairs``: the swept test of
    :class:`~ease_of_reach.arm.spheres.SweptSpheres`). None without the compiled kernels or beyond
    their sizes (the caller then takes the two-pass way)."""
    axes, _, _, sjoint, _, _, groups, _ = cover.arrays
    if not _fits(cover):
        return None
    q = _f(np.atleast_2d(q))
    hit = np.zeros(q.shape[0], dtype=np.uint8)
    pa, pp, po, pj, pc, pr, pg, pd = cover.ptrs
    stride = 0
    if r is not None:
        if pairs is not None:
            raise ValueError("per-configuration radii go without self-collision pairs")
        r = _f(r)
        if r.shape != (q.shape[0], len(sjoint)):
            raise ValueError(f"radii of shape {r.shape} for {q.shape[0]} configurations of {len(sjoint)} spheres")
        pr, stride = _ptr(r), len(sjoint)
    pairs_ptr, n_pairs = (pairs.ptrs[0], len(pairs.arrays[0])) if pairs is not None else (None, 0)
    bR, bp, bh, bm, cp, crad, chalf, cm = scene.ptrs
    _LIB.ers_config_spheres_hit(_ptr(q), q.shape[0], q.shape[1], pa, pp, po, pj, pc, len(sjoint), pr, stride, pg,
                                len(groups), pd, bR, bp, bh, bm, len(scene.arrays[1]), cp, crad, chalf, cm,
                                len(scene.arrays[4]), pairs_ptr, n_pairs, _ptr(hit))
    return hit.view(bool)


def config_spheres_pairs(cover: Consts, scene: Consts, pairs: Consts, q, slot_pair: Consts, apart: tuple | None = None
                         ) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """The coal pairs that may touch in each configuration ``q[n]`` (rad), at the cover's own radii:
    ``(hit (N,), count (N,), ids (N, K))``, ``hit`` as :func:`config_spheres_hit` with ``pairs`` says,
    ``ids[n, :count[n]]`` the coal pair indices of the slots that may touch (``count[n]`` -1: the
    compiled test declined, every pair must be checked). A slot is a (box, group), a (cylinder, group)
    or a self-collision pair of groups: box ``b`` and group ``g`` at ``b·G + g``, cylinder ``e`` at
    ``(B + e)·G + g``, self pair ``p`` at ``(B + C)·G + p``; ``slot_pair`` (K,) maps each to its coal
    pair, -1 where coal checks none (it is then free). ``apart``: :func:`pairs_apart_args` of the same
    pairs, or None: the pairs then proven apart are dropped from the lists (:func:`pairs_apart`), ``hit``
    unchanged. None without the compiled kernels."""
    axes, _, _, sjoint, _, _, groups, _ = cover.arrays
    if not _fits(cover):
        return None
    q = _f(np.atleast_2d(q))
    n = q.shape[0]
    (sp,) = slot_pair.arrays
    hit = np.zeros(n, dtype=np.uint8)
    count = np.zeros(n, dtype=np.int64)
    ids = np.empty((n, max(1, len(sp))), dtype=np.int64)
    pa, pp, po, pj, pc, pr, pg, pd = cover.ptrs
    bR, bp, bh, bm, cp, crad, chalf, cm = scene.ptrs
    pq, pcount, pids = _ptr(q), _ptr(count), _ptr(ids)
    _LIB.ers_config_spheres_pairs(pq, n, q.shape[1], pa, pp, po, pj, pc, len(sjoint), pr, pg, len(groups), pd,
                                  bR, bp, bh, bm, len(scene.arrays[1]), cp, crad, chalf, cm, len(scene.arrays[4]),
                                  pairs.ptrs[0], len(pairs.arrays[0]), slot_pair.ptrs[0], ids.shape[1], _ptr(hit),
                                  pcount, pids)
    if apart is not None and count.any():  # the slots' pairs are the checker's: indices below P
        _LIB.ers_pairs_apart(pq, n, q.shape[1], pcount, pids, ids.shape[1], *apart)
    return hit.view(bool), count, ids


def sphere_centres(q, axes, points, oMi0, sjoint, scentre) -> np.ndarray:
    """Sphere centres (N, S, 3), base frame, m, of configurations ``q`` (N, dof) rad."""
    n = len(sjoint)
    return cover_centres(cover_consts(axes, points, oMi0, sjoint, scentre, np.zeros(n), *single_groups(n)), q)


def spheres_hit_primitives(C, r, bR, bp, bh, bmask, cp, crad, chalf, cmask, groups=None, dref=None) -> np.ndarray:
    """(N,) whether some sphere (centres ``C`` (N, S, 3), radii ``r`` (S,) or (N, S), m) touches some
    box (``bR`` (B, 3, 3) base_R_box, ``bp`` (B, 3), half sizes ``bh`` (B, 3), spheres tested ``bmask``
    (B, S)) or upright cylinder (centres ``cp`` (C, 3), radii ``crad``, half heights ``chalf``, mask
    ``cmask``): strictly closer than its radius. ``groups`` (G, 3) ``[start, end, ref)`` and ``dref``
    (S,) (:attr:`~ease_of_reach.arm.spheres.SphereCover.groups`): the spheres of one rigid body, tested
    first as one bounding sphere (the same verdicts, fewer tests); default: no groups."""
    S = np.shape(C)[1]
    if groups is None:
        groups, dref = single_groups(S)
    z = np.zeros(S)
    cover = cover_consts(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((1, 4, 4)), np.zeros(S), np.zeros((S, 3)), z,
                         groups, dref)
    bmask = np.asarray(bmask, dtype=bool).reshape(-1, S)
    cmask = np.asarray(cmask, dtype=bool).reshape(-1, S)
    return scene_hit(scene_consts(bR, bp, bh, bmask, cp, crad, chalf, cmask), cover, C, r).copy()


def self_spheres_hit(C, r, groups, dref, pairs) -> np.ndarray:
    """(N,) whether, in some configuration, two spheres of some pair of groups overlap: ``C``
    (N, S, 3) centres, ``r`` (S,) radii, m; ``groups``, ``dref`` as :func:`spheres_hit_primitives`';
    ``pairs`` (P, 2) group indices (strictly closer than the sum of the radii)."""
    S = np.shape(C)[1]
    cover = cover_consts(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((1, 4, 4)), np.zeros(S), np.zeros((S, 3)), r,
                         groups, dref)
    return pairs_hit(cover, Consts((np.asarray(pairs).reshape(-1, 2), np.int64)), C).copy()


def directional_count(consts: Consts, p: np.ndarray, cup: np.ndarray, nx: int, ny: int, dx0: float, dy0: float,
                      sx: float, sy: float) -> np.ndarray | None:
    """The per-direction estimate's count (n,) at world bases ``p`` (n, 2), m, of a prepared scene (see
    ``ers_directional_count`` in ``_kernels.c``); ``consts``: a :class:`Consts` of ``keep_top``
    (TOP_BINS,), the obstacles' positions (m, 2) and Gaussians [A, σ] (m, 2), the base regions' axes
    (R, M, 2), bounds (R, M) twice and boxes (R, 2, 2), and the side and top grids (ny + 2, nx + 2) of
    :class:`~ease_of_reach.blocking.estimator.CupGrid`. None without the compiled kernels."""
    if _LIB is None:
        return None
    p = _f(p)
    if not np.isfinite(p).all():
        return None  # the NumPy code says what it says of a NaN base
    cup = _f(cup)
    keep_top, pos, params, A, lo, hi, box, side, top = consts.arrays
    out = np.empty(p.shape[0])
    pk, pp, pa, pA, plo, phi, pb, ps, pt = consts.ptrs
    _LIB.ers_directional_count(_ptr(p), p.shape[0], _ptr(cup), pk, len(keep_top), pp, pa, len(pos), pA, plo, phi, pb,
                               A.shape[0], A.shape[1], ps, pt, nx, ny, dx0, dy0, sx, sy, _ptr(out))
    return out


def hand_columns(xy: np.ndarray, z: np.ndarray, start: np.ndarray, end: np.ndarray, cand: np.ndarray, kind: int,
                 rx: float, ry: float, c: float, s: float, hx: float, hy: float, r2: float, dz: float,
                 top: float) -> np.ndarray | None:
    """(len(cand),) bool: which of the hand's sweep columns ``cand`` a box (``kind`` 0) or upright
    cylinder (1) standing on the table meets: see ``ers_hand_columns`` in ``_kernels.c`` (``xy``, ``z``:
    the points, m, sorted by column, then by ``z`` within each; ``start``, ``end``: each column's
    points). None without the compiled kernels."""
    if _LIB is None:
        return None
    cand = np.ascontiguousarray(cand, dtype=np.int64)
    hit = np.zeros(len(cand), dtype=np.uint8)
    _LIB.ers_hand_columns(_kept_ptr(xy), _kept_ptr(z), _kept_ptr(start), _kept_ptr(end), _ptr(cand), len(cand),
                          int(kind), float(rx), float(ry), float(c), float(s), float(hx), float(hy), float(r2),
                          float(dz), float(top), _ptr(hit))
    return hit.view(bool)


#: :func:`hull_verdicts`' codes: undecided (coal decides), every hull proven apart, a sure collision, not
#: tested (a configuration of the same group before it collides).
UNDECIDED, APART, COLLIDES, SKIPPED = 0, 1, 2, 3


def _skip_after_hits(codes: np.ndarray, group: np.ndarray | None) -> np.ndarray:
    """``codes`` with :data:`SKIPPED` for every configuration after a :data:`COLLIDES` in its run of
    consecutive configurations of one ``group``."""
    if group is None or not len(codes):
        return codes
    group = np.asarray(group)
    start = np.r_[True, group[1:] != group[:-1]]
    run = np.cumsum(start) - 1
    first = np.full(run[-1] + 1, len(codes))
    hits = np.flatnonzero(codes == COLLIDES)
    np.minimum.at(first, run[hits], hits)
    out = codes.copy()
    out[np.arange(len(codes)) > first[run]] = SKIPPED
    return out


def hull_verdicts_np(q, axes, points, oMi0, off, ljoint, lplace, D, hk, vert, voff, bsph, inner, ioff, kind, Ro, po,
                     half, eps) -> np.ndarray:
    """NumPy twin of :func:`hull_verdicts` (the same tests, every hull at once per configuration batch)."""
    q = np.atleast_2d(q)
    M = joint_placements_np(q, axes, points, oMi0)  # (N, dof + 1, 4, 4)
    n = len(q)
    Ro, po, half = np.asarray(Ro, float).reshape(3, 3), np.asarray(po, float), np.asarray(half, float)

    def dist(c):  # (..., 3) -> distance to the obstacle
        if kind == 0:
            return np.linalg.norm(np.maximum(np.abs((c - po) @ Ro) - half, 0.0), axis=-1)
        dr = np.maximum(np.hypot(c[..., 0] - po[0], c[..., 1] - po[1]) - half[0], 0.0)
        return np.hypot(dr, np.maximum(np.abs(c[..., 2] - po[2]) - half[1], 0.0))

    collides = np.zeros(n, dtype=bool)
    apart = np.ones(n, dtype=bool)
    for l, j in enumerate(np.asarray(ljoint).tolist()):
        P = np.vstack([np.asarray(lplace[l], float).reshape(3, 4), [0, 0, 0, 1]])
        T = M[:, j] @ P
        R, t = T[:, :3, :3], T[:, :3, 3] + off
        S = inner[ioff[l]:ioff[l + 1]]
        if len(S):
            c = np.einsum("nij,sj->nsi", R, S[:, :3]) + t[:, None, :]
            collides |= (dist(c) < S[:, 3]).any(axis=1)
        bs = bsph[l]
        far = dist(np.einsum("nij,j->ni", R, bs[:3]) + t) > bs[3] + eps
        pc = np.einsum("nji,nj->ni", R, po - t)  # R^T (po - t)
        A = np.einsum("nji,jk->nik", R, Ro)  # R^T Ro: the obstacle's axes (columns), geometry frame
        uA = np.einsum("kd,ndj->nkj", D, A)  # (N, K, 3)
        ho = (np.abs(uA) @ half if kind == 0 else
              half[1] * np.abs(uA[..., 2]) + half[0] * np.sqrt(np.maximum(1.0 - uA[..., 2] ** 2, 0.0)))
        sep = ((pc @ D.T - ho) > hk[l] + eps).any(axis=1)
        V = vert[voff[l]:voff[l + 1]]
        for k in (range(3) if kind == 0 else (2,)):
            a = A[:, :, k]
            tv = a @ V.T  # (N, v)
            c0 = np.einsum("ni,ni->n", a, pc)
            hj = half[k] if kind == 0 else half[1]
            sep |= (tv.min(axis=1) > c0 + hj + eps) | (tv.max(axis=1) < c0 - hj - eps)
        if kind == 1:
            a = A[:, :, 2]
            w = bs[:3] - pc
            w = w - np.einsum("ni,ni->n", w, a)[:, None] * a
            wn = np.linalg.norm(w, axis=1)
            ok = wn > 1e-12
            u = w / np.where(ok, wn, 1.0)[:, None]
            lo = np.einsum("nvi,ni->nv", V[None] - pc[:, None, :], u).min(axis=1)
            sep |= ok & (lo > half[0] + eps)
        apart &= far | sep
    return np.where(collides, COLLIDES, np.where(apart, APART, UNDECIDED)).astype(np.uint8)


def hull_verdicts(cover: Consts, bounds: Consts, q, off, kind: int, Ro, po, half, eps: float,
                  group: np.ndarray | None = None) -> np.ndarray:
    """(N,) :data:`COLLIDES`, :data:`APART` or :data:`UNDECIDED` for configurations ``q`` (N, dof), rad,
    each with its arm base moved by ``off`` (N, 3), m, against one box (``kind`` 0: ``Ro`` base_R_box,
    ``po`` its centre, ``half`` its half sizes) or upright cylinder (1: ``half`` = (radius, half height)),
    in the arm base frame, m: see ``ers_hull_verdicts`` in ``_kernels.c``. ``cover``: a sphere cover's
    constants (its joints); ``bounds``: :attr:`~ease_of_reach.arm.spheres.HullBounds.consts`; ``group``
    (N,): the configurations of one grasp are consecutive and share a value, and those after a sure
    collision in their run are :data:`SKIPPED`."""
    axes, points, oMi0 = cover.arrays[:3]
    ljoint, lplace, D, hk, vert, voff, bsph, inner, ioff = bounds.arrays
    q = _f(np.atleast_2d(q))
    off = _f(np.broadcast_to(off, (q.shape[0], 3)))
    Ro, po, half = _f(Ro).reshape(3, 3), _f(po).reshape(3), _f(np.resize(np.asarray(half, float), 3))
    if _LIB is None or len(axes) + 1 > 64 or len(ljoint) > 64:
        return _skip_after_hits(hull_verdicts_np(q, axes, points, oMi0, off, ljoint, lplace, D, hk, vert, voff, bsph,
                                                 inner, ioff, kind, Ro, po, half, eps), group)
    out = np.zeros(q.shape[0], dtype=np.uint8)
    g = None if group is None else np.ascontiguousarray(group, dtype=np.int64)
    pa, pp, po_ = cover.ptrs[:3]
    pj, pl, pD, ph, pv, pvo, pb, pi, pio = bounds.ptrs
    _LIB.ers_hull_verdicts(_ptr(q), q.shape[0], q.shape[1], pa, pp, po_, _ptr(off), None if g is None else _ptr(g),
                           len(ljoint), pj, pl, len(D), pD, ph, pv, pvo, pb, pi, pio, int(kind), _ptr(Ro), _ptr(po),
                           _ptr(half), float(eps), _ptr(out))
    return out


def body_codes(cover: Consts, bounds: Consts, scene: Consts, q: np.ndarray, rows: np.ndarray, owner: np.ndarray,
               base: np.ndarray, z: float, box: tuple[np.ndarray, np.ndarray], obstacle, n: int,
               C: np.ndarray | None = None, lo: np.ndarray | None = None, hi: np.ndarray | None = None,
               hull_group: np.ndarray | None = None, eps: float = 1e-6, solid: Consts | None = None,
               hit_margin: float = 1e-5, hit_hulls: np.ndarray | None = None,
               placements: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray] | None:
    """The body check of configurations ``q[rows]`` (rad) against one padded box or upright cylinder, in
    one pass: ``(blocked, undecided)``, ``blocked`` (n,) bool the grasps (``owner``) with a sure
    collision, ``undecided`` the rows of the other grasps that coal must decide, in order.

    A configuration is apart where its box (``lo``, ``hi`` (N, 3), or None) misses the obstacle's
    ``box`` (lo (3,), hi (3,)) or no sphere touches it (:func:`scene_hit_rows` of ``scene``, a
    one-obstacle sphere scene; centres ``C`` (N, S, 3) read in place, or computed), else its hulls'
    verdict decides (:func:`hull_verdicts`), where a hull whose spheres all miss the obstacle is apart
    (``hull_group`` (L,): each hull's group of the cover, -1 for none; None: every hull is tested).
    ``rows`` come in runs of one grasp each (``owner[rows]``),
    each grasp's arm base at (``base[owner]`` (E, 2), ``z``), m, in the frame of the cup (x, y) and the
    table top (z); ``obstacle``: ``(kind, Ro, po, half)`` as :func:`hull_verdicts` takes them, in that
    frame, or both as one :func:`obstacle_consts` (``box`` then unread). The verdicts of those three
    tests one after the other, without the work whose result is known. ``solid``:
    :attr:`~ease_of_reach.arm.spheres.HullBounds.solid_consts` (or None): a solid hull that no separating
    axis of its polytope proves apart goes to GJK on the hull's own vertices, which proves it apart by
    more than ``eps`` or overlapping by more than ``hit_margin`` (m), or leaves it to coal: coal's
    verdict either way, far fewer rows left to it. ``hit_hulls``: an (n,) int64 array (or None), written
    for each grasp blocked here: the hull that showed its sure collision (tried from the hand back).
    ``placements``: each configuration's joint placements (:func:`joint_placements`, (N, dof +
    1, 3, 4)) or None: read instead of computed (the same numbers). None without the compiled kernels (the
    caller runs the three)."""
    axes, points, oMi0, sjoint, scentre, radius, groups, dref = cover.arrays
    if not _fits(cover) or len(bounds.arrays[0]) > 64:
        return None
    rows = np.ascontiguousarray(rows, dtype=np.int64)
    owner = np.ascontiguousarray(owner, dtype=np.int64)
    if C is not None and (not C.flags.c_contiguous or C.dtype != np.float64 or C.shape[1:] != (len(sjoint), 3)):
        return None
    for a in (lo, hi):
        if a is not None and (not a.flags.c_contiguous or a.dtype != np.float64):
            return None
    if placements is not None and (not placements.flags.c_contiguous or placements.dtype != np.float64
                                   or placements.shape != (len(q), len(axes) + 1, 3, 4)):
        raise ValueError(f"placements of shape {placements.shape} for {len(q)} configurations of {len(axes)} joints")
    q, base = _f(q), _f(base)
    if not isinstance(obstacle, ObstacleConsts):
        obstacle = obstacle_consts(box, obstacle)
    # the rows' bounds are checked in the pass, row by row (no read beyond the arrays)
    n_configs = min(len(owner), len(q), *(len(a) for a in (C, lo, hi) if a is not None))
    n_grasps = min(n, len(base))
    key = (cover, bounds, scene, hull_group, solid)
    st = obstacle.static
    if st is None or st[1] != eps or not all(a is b for a, b in zip(st[0], key)):
        st = obstacle.static = (key, eps, *_static_args(cover, bounds, scene, obstacle, hull_group, solid, eps))
    before, after = st[2], st[3]
    blocked = np.zeros(n, dtype=np.uint8)
    undecided = np.empty(len(rows), dtype=np.int64)
    out = np.zeros(2, dtype=np.int64)  # the count of undecided rows, the fault
    pout = _ptr(out)
    _LIB.ers_body_codes(_ptr(rows), len(rows), _kept_ptr(owner), _kept_ptr(q), q.shape[1], _kept_ptr(base),
                        float(z), None if lo is None else _kept_ptr(lo), None if hi is None else _kept_ptr(hi),
                        obstacle.ptrs[0], obstacle.ptrs[1], None if C is None else _kept_ptr(C), *before, _ptr(blocked),
                        _ptr(undecided), pout, *after, float(hit_margin),
                        None if hit_hulls is None else _hit_ptr(hit_hulls, n),
                        None if placements is None else _kept_ptr(placements), n_configs, n_grasps, pout + 8)
    if out[1] == 1:
        raise IndexError(f"rows outside the {n_configs} configurations")
    if out[1] == 2:
        raise IndexError(f"grasps outside the {n_grasps}")
    return blocked.view(bool), undecided[:int(out[0])]


def _static_args(cover: Consts, bounds: Consts, scene: Consts, obstacle: "ObstacleConsts", hull_group, solid,
                 eps: float) -> tuple[tuple, tuple, object]:
    """:func:`body_codes`' arguments from the cover's to the hull groups' and the solid hulls' (``(before,
    after, kept)``: around the outputs, and the hull groups' array they point into, kept alive with
    them), checked and converted once per obstacle and constants."""
    groups = cover.arrays[6]
    L = len(bounds.arrays[0])
    if hull_group is not None:
        hull_group = np.ascontiguousarray(hull_group, dtype=np.int64)
        if hull_group.shape != (L,) or hull_group.max(initial=-1) >= len(groups):
            raise ValueError(f"hull groups of shape {hull_group.shape} for {L} hulls")
    pa, pp, po_, pj, pc, pr, pg, pd = cover.ptrs
    bR, bp, bh, bm, cp, crad, chalf, cm = scene.ptrs
    _, _, D, *_ = bounds.arrays
    qj, ql, qD, qh, qv, qvo, qb, qi, qio = bounds.ptrs
    _, _, pRo, ppo, phalf = obstacle.ptrs
    before = (pa, pp, po_, pj, pc, len(cover.arrays[3]), pr, pg, len(groups), pd,
              bR, bp, bh, bm, len(scene.arrays[1]), cp, crad, chalf, cm, len(scene.arrays[4]),
              L, qj, ql, len(D), qD, qh, qv, qvo, qb, qi, qio, obstacle.kind, pRo, ppo, phalf, float(eps),
              None if hull_group is None else _kept_ptr(hull_group))
    after = tuple(solid.ptrs) if solid is not None else (None,) * 4
    return before, after, hull_group


def joint_placements(cover: Consts, q: np.ndarray) -> np.ndarray | None:
    """(N, dof + 1, 3, 4): ``base_T_joint`` (the last row of each dropped) of configurations ``q`` (N, dof),
    rad, as :func:`body_codes` computes them (the same numbers: its ``placements``); 8 (dof + 1) x 12 bytes
    a configuration. None without the compiled kernels."""
    axes, points, oMi0 = cover.arrays[:3]
    if _LIB is None or len(axes) + 1 > 64:
        return None
    q = _f(np.atleast_2d(q))
    out = np.empty((q.shape[0], len(axes) + 1, 3, 4))
    pa, pp, po = cover.ptrs[:3]
    _LIB.ers_joint_placements(_ptr(q), q.shape[0], q.shape[1], pa, pp, po, _ptr(out))
    return out


def chain_consts(axes, points, base_T_end0) -> Consts:
    """The constants of :func:`chain_ends` for a chain of revolute joints: (dof, 3) axes and (dof, 3)
    points on them in the base frame at q = 0, and the end frame's pose ``base_T_end0`` (4, 4) at q = 0."""
    dof = len(axes)
    oMi = np.broadcast_to(np.eye(4), (dof + 1, 4, 4)).copy()
    oMi[dof] = base_T_end0
    return Consts((axes, np.float64), (points, np.float64), (oMi, np.float64))


def chain_ends(chain: Consts, q: np.ndarray) -> np.ndarray | None:
    """(N, 4, 4) ``base_T_end`` of configurations ``q`` (N, dof), rad, by the product of exponentials of
    :func:`joint_placements` (the kernels' arithmetic), for ``chain`` (:func:`chain_consts`); None
    without the compiled kernels (the caller's NumPy product runs)."""
    axes, points, oMi = chain.arrays
    dof = len(axes)
    if _LIB is None or dof + 1 > 64:
        return None
    q = _f(np.atleast_2d(q))
    M = np.empty((q.shape[0], dof + 1, 3, 4))
    pa, pp, po = chain.ptrs
    _LIB.ers_joint_placements(_ptr(q), q.shape[0], q.shape[1], pa, pp, po, _ptr(M))
    out = np.zeros((q.shape[0], 4, 4))
    out[:, :3] = M[:, dof]
    out[:, 3, 3] = 1.0
    return out


def _hit_ptr(a, n: int):
    """The address of :func:`body_codes`' ``hit_hulls`` (a writable (n,) int64 array)."""
    if not (isinstance(a, np.ndarray) and a.dtype == np.int64 and a.flags.c_contiguous and a.flags.writeable
            and a.shape == (n,)):
        raise ValueError(f"hit_hulls: a writable contiguous int64 array of shape ({n},)")
    return _ptr(a)


def gjk_code(points: np.ndarray, neighbour_offset: np.ndarray, neighbours: np.ndarray, pc, A, half, kind: int,
             eps: float = 1e-6, hit_margin: float = 1e-5) -> int | None:
    """The body check's GJK (``gjk`` in ``_kernels.c``) of one solid hull, its vertices ``points`` (P, 3)
    and vertex graph (``neighbour_offset`` (P + 1,), ``neighbours``, local indices) in its geometry
    frame, against a box (``kind`` 0: centre ``pc``, axes the columns of ``A`` (3, 3), ``half`` its half
    sizes) or a cylinder about ``A``'s third column (1: ``half`` = (radius, half height)), m:
    :data:`COLLIDES` (overlapping by more than ``hit_margin``), :data:`APART` (by more than ``eps``) or
    :data:`UNDECIDED`; None without the compiled kernels."""
    if _LIB is None:
        return None
    V, no, nb = _f(points), np.ascontiguousarray(neighbour_offset, np.int64), np.ascontiguousarray(neighbours, np.int64)
    if len(V) == 0 or no.shape != (len(V) + 1,) or (len(nb) and (nb.min() < 0 or nb.max() >= len(V))):
        raise ValueError("gjk_code: a hull of no points or a vertex graph outside them")
    pc, A, half = _f(pc).reshape(3), _f(A).reshape(3, 3), _f(np.resize(np.asarray(half, float), 3))
    return int(_LIB.ers_gjk_code(_ptr(V), _ptr(no), _ptr(nb), _ptr(pc), _ptr(A), _ptr(half), int(kind), float(eps),
                                 float(hit_margin)))


def sphere_boxes(C: np.ndarray, r: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """``(lo, hi)``, (N, 3) each: the boxes of configurations' spheres (centres ``C`` (N, S, 3), radii
    ``r`` (S,), m); None without the compiled kernels (the caller's NumPy code then runs: the same
    numbers, min and max being exact)."""
    if _LIB is None:
        return None
    C, r = _f(C), _f(r)
    lo, hi = np.empty((C.shape[0], 3)), np.empty((C.shape[0], 3))
    _LIB.ers_sphere_boxes(_ptr(C), C.shape[0], C.shape[1], _ptr(r), _ptr(lo), _ptr(hi))
    return lo, hi


def joint_axes_local(axes, oMi0) -> np.ndarray:
    """(dof, 3) each joint's axis in its own frame: ``axes`` (dof, 3), in the base frame at q = 0,
    turned by the joint's placement there (``oMi0[j + 1]``'s rotation transposed), for
    :func:`swept_unresolved`."""
    axes, oMi0 = np.asarray(axes, dtype=float), np.asarray(oMi0, dtype=float)
    return np.einsum("jba,jb->ja", oMi0[1:len(axes) + 1, :3, :3], axes)


def swept_unresolved(cover: Consts, scene: Consts, pairs: Consts, aloc: Consts, q, leaf: int = 1,
                     hit_leaf: int = 1, margin: float = 1e-9, stats: np.ndarray | None = None) -> np.ndarray | None:
    """(N,) bool: the configurations of the chain ``q`` (N, dof), rad, in motion order, that the swept
    spheres leave unresolved: runs of consecutive configurations tested at once, each sphere grown by
    how far its centre can move over the run's joint-space box (the sum over the joints of the box's
    half-extent times the centre's distance from the joint's axis at the box's centre: exact for the
    joints moved one after the other; of the self pairs, only the later body's spheres, by the joints
    after the earlier body's), halved where they may touch, down to runs of ``leaf`` (``hit_leaf``
    where a sphere at the box's centre itself may touch). A configuration left False is proven
    collision-free by its own spheres against the scene's boxes and cylinders and every pair of
    ``pairs`` (:func:`config_spheres_hit` with ``pairs`` would say False of it); the True ones need
    that test. ``aloc``: a :class:`Consts` of :func:`joint_axes_local`. ``margin`` (m): added to every
    grown radius, for the rounding. ``stats`` (2,) int64: adds the runs tested and the configurations
    marked. None without the compiled kernels (then every configuration needs the test)."""
    if not _fits(cover):
        return None
    sjoint, groups = cover.arrays[3], cover.arrays[6]
    q = _f(np.atleast_2d(q))
    n = q.shape[0]
    (al,) = aloc.arrays
    if al.shape != (q.shape[1], 3):
        raise ValueError(f"local axes of shape {al.shape} for {q.shape[1]} joints")
    out = np.zeros(n, dtype=np.uint8)
    st = np.zeros(2, dtype=np.int64)
    pa, pp, po, pj, pc, pr, pg, pd = cover.ptrs
    bR, bp, bh, bm, cp, crad, chalf, cm = scene.ptrs
    _LIB.ers_swept_unresolved(_ptr(q), n, q.shape[1], pa, pp, po, pj, pc, len(sjoint), pr, pg, len(groups), pd,
                              aloc.ptrs[0], bR, bp, bh, bm, len(scene.arrays[1]), cp, crad, chalf, cm,
                              len(scene.arrays[4]), pairs.ptrs[0], len(pairs.arrays[0]), int(leaf), int(hit_leaf),
                              float(margin), _ptr(out), _ptr(st))
    if stats is not None:
        stats += st
    return out.view(bool)


def pairs_apart_args(cover: Consts, bounds: Consts, solid: Consts, pairs: Consts, start: np.ndarray,
                     direction: np.ndarray, eps: float, stats: np.ndarray) -> tuple | None:
    """The arguments of ``ers_pairs_apart`` that do not change from call to call (:func:`pairs_apart`,
    :func:`config_spheres_pairs`' ``apart``), checked and made once: ``bounds``:
    :attr:`~ease_of_reach.arm.spheres.HullBounds.consts` (its joints, placements, bounding spheres),
    ``solid``: its ``solid_consts``; ``pairs``: a :class:`Consts` of each coal pair's kind (P,) (0 a box,
    1 a cylinder, 2 two hulls, -1 left to coal), its hull (P,), its second hull (P,), the primitive's
    ``base_R_obj`` (P, 9), centre (P, 3) and half sizes (P, 3) (a cylinder's: radius, half height), m,
    arm base frame; ``start`` (P, 2) int64 and ``direction`` (P, 3) float64: each pair's hill climbing
    starts and last separating direction, updated by the kernel (hints: a proof is one whatever they
    hold); ``eps`` (m): the margin of a proof; ``stats`` (4,) int64: adds the pairs tested, those proven
    apart, those of them a bounding sphere or the last direction proved, and the calls that GJK ended at
    an overlapping pair (:func:`pairs_apart`). None without the compiled
    kernels or beyond their sizes (64 joints, 64 hulls). The arrays must outlive the arguments."""
    axes = cover.arrays[0]
    L = len(bounds.arrays[0])
    if _LIB is None or len(axes) + 1 > 64 or L > 64:
        return None
    P = len(pairs.arrays[0])
    for name, a, dt, shape in (("start", start, np.int64, (P, 2)), ("direction", direction, np.float64, (P, 3)),
                               ("stats", stats, np.int64, (4,))):
        if not (isinstance(a, np.ndarray) and a.dtype == dt and a.flags.c_contiguous and a.flags.writeable
                and a.shape == shape):
            raise ValueError(f"pairs_apart: {name} must be a writable contiguous {np.dtype(dt).name} array of shape {shape}")
    kind, a, b = pairs.arrays[:3]
    solid_n = np.diff(solid.arrays[1])
    if len(solid_n) != L or len(kind) and (a.min() < -1 or a.max() >= L or b.max() >= L):
        raise ValueError("pairs_apart: a pair names a hull the bounds do not have")
    pa, pp, po = cover.ptrs[:3]
    return (pa, pp, po, L, bounds.ptrs[0], bounds.ptrs[1], bounds.ptrs[6], *solid.ptrs, P, *pairs.ptrs,
            _ptr(start), _ptr(direction), float(eps), _ptr(stats))


def pairs_apart(q, count: np.ndarray, ids: np.ndarray, args: tuple | None) -> bool:
    """Drop from each configuration's list of coal pairs (``ids[n, :count[n]]``, as
    :func:`config_spheres_pairs` gives them; ``count[n]`` lowered in place, the rest kept in order,
    ``count[n]`` <= 0 untouched) the pairs proven apart by more than ``eps`` (m) at configuration ``q[n]``
    (rad): the arm's solid hull against a box or cylinder, or two hulls, by their bounding spheres or a
    support plane of the two that GJK finds on the hulls' vertices (``ers_pairs_apart`` in
    ``_kernels.c``). Where GJK finds a pair overlapping, the call ends there: that configuration's other
    pairs and the later configurations keep their lists (a caller checks them in order and stops at the
    first collision). ``args``: :func:`pairs_apart_args`. False without the compiled kernels (``args``
    None: nothing dropped, coal checks every pair)."""
    if args is None:
        return False
    q = _f(np.atleast_2d(q))
    n = q.shape[0]
    for name, a in (("count", count), ("ids", ids)):
        if not (isinstance(a, np.ndarray) and a.dtype == np.int64 and a.flags.c_contiguous and a.flags.writeable):
            raise ValueError(f"pairs_apart: {name} must be a writable contiguous int64 array")
    if count.shape != (n,) or ids.ndim != 2 or ids.shape[0] != n or bool(np.any(count > ids.shape[1])):
        raise ValueError(f"pairs_apart: counts of shape {count.shape} and ids of shape {ids.shape} for {n} configurations")
    P = args[11]
    if bool(np.any((ids >= P) & (np.arange(ids.shape[1]) < count[:, None]))):
        raise ValueError(f"pairs_apart: a pair index beyond the {P} pairs")
    _LIB.ers_pairs_apart(_ptr(q), n, q.shape[1], _ptr(count), _ptr(ids), ids.shape[1], *args)
    return True


def ik_rows_consts(lower, upper, wide) -> Consts:
    """The constants of :func:`ik_rows`: an arm's joint limits ``lower``, ``upper`` (dof,) rad and ``wide``
    (dof,) bool, the joints of range at least 2π (wrapped to the value nearest a reference)."""
    return Consts((lower, np.float64), (upper, np.float64), (wide, np.uint8))


def ik_rows(limits: Consts, chain: Consts, q: np.ndarray, per: int, ref: np.ndarray, two_pi: float, lim_tol: float,
            joint: int, v: np.ndarray, fixed, T: np.ndarray, tol_p: float, tol_R: float,
            err: np.ndarray | None = None):
    """The searched IK's rows (``ers_ik_rows`` in ``_kernels.c``; :meth:`~ease_of_reach.arm.ik.ArmIK._verified`
    is its NumPy twin): ``q`` (N, dof) rad, EAIK's rows, ``per`` a pose, wrapped in place into ``limits``
    (:func:`ik_rows_consts`) as :meth:`~ease_of_reach.arm.ik.ArmIK._into_limits` does around ``ref`` (dof,),
    joint ``joint`` set to ``v`` (N / per,) and the ``fixed`` (joint, value) pairs set; returns ``(mask,
    ok)`` (N,): the row's state (-1: not finite, or within the limits but not verified; else a bit per
    limit it is beyond) and whether it is verified by forward kinematics (``chain``, :func:`chain_consts`)
    against its pose ``T`` (N / per, 4, 4) within ``tol_p`` m and ``tol_R`` (the rotation's Frobenius
    distance). ``err`` (N, 2) float64 or None: receives the two distances of the verified rows. None
    without the compiled kernels (the twin runs)."""
    if _LIB is None:
        return None
    lo, hi, wide = limits.arrays
    dof = len(lo)
    if dof + 1 > 64 or 2 * dof > 62:
        return None
    if not (isinstance(q, np.ndarray) and q.dtype == np.float64 and q.flags.c_contiguous and q.flags.writeable):
        raise ValueError("ik_rows: q must be a writable contiguous float64 array")
    n = q.size // dof if dof else 0
    if q.size != n * dof or per < 1 or n % per:
        raise ValueError(f"ik_rows: q of {q.size} values is not rows of {dof} joints, {per} a pose")
    m = n // per
    T, v, ref = _f(T), _f(v), _f(ref)
    if T.shape != (m, 4, 4) or v.shape != (m,) or ref.shape != (dof,):
        raise ValueError(f"ik_rows: {m} poses need T (m, 4, 4), v (m,), ref ({dof},): got {T.shape}, {v.shape}, {ref.shape}")
    fj = np.ascontiguousarray([j for j, _ in fixed], dtype=np.int64)
    fv = np.ascontiguousarray([x for _, x in fixed], dtype=np.float64)
    if len(fj) and (fj.min() < 0 or fj.max() >= dof) or not -1 <= int(joint) < dof:
        raise ValueError(f"ik_rows: a joint index outside the {dof} joints")
    if err is not None and not (isinstance(err, np.ndarray) and err.dtype == np.float64 and err.flags.c_contiguous
                                and err.flags.writeable and err.shape == (n, 2)):
        raise ValueError(f"ik_rows: err must be a writable contiguous float64 array of shape ({n}, 2)")
    mask = np.empty(n, dtype=np.int64)
    ok = np.empty(n, dtype=np.uint8)
    pl, ph, pw = limits.ptrs
    pa, pp, po = chain.ptrs
    _LIB.ers_ik_rows(_ptr(q), n, dof, int(per), pl, ph, _ptr(ref), pw, float(two_pi), float(lim_tol), int(joint),
                     _ptr(v), _ptr(fj), _ptr(fv), len(fj), _ptr(T), pa, pp, po, float(tol_p), float(tol_R),
                     _ptr(mask), _ptr(ok), None if err is None else _ptr(err))
    return mask, ok.view(bool)


def follow_approaches(Q: np.ndarray, ok: np.ndarray, start, limit: float):
    """Approaches followed along one IK column (``ers_follow_approaches`` in ``_kernels.c``;
    :meth:`~ease_of_reach.exact.evaluator.CellEvaluator.approach_configs_of` is its NumPy twin): ``Q``
    (steps, branches, dof) rad and ``ok`` (steps, branches) the column's IK, ``start`` (B,) branches at
    step 0; at each step the solution nearest the configuration before, farther than ``limit`` rad a break.
    Returns ``(out (B, steps, dof), alive (B,))``, ``False`` where some step has no solution (every
    approach breaks), or None without the compiled kernels or for more than 7 joints (the twin runs)."""
    if _LIB is None or Q.ndim != 3 or not 1 <= Q.shape[2] <= 7:
        return None
    steps, nb, dof = Q.shape
    if ok.shape != (steps, nb):
        raise ValueError(f"follow_approaches: ok of shape {ok.shape} for Q of shape {Q.shape}")
    Q = _f(Q)
    okc = np.ascontiguousarray(ok, dtype=np.uint8)
    b = np.ascontiguousarray(start, dtype=np.int64)
    if len(b) and (b.min() < 0 or b.max() >= nb):
        raise ValueError(f"follow_approaches: a start branch outside the {nb} branches")
    out = np.empty((len(b), steps, dof))
    alive = np.zeros(len(b), dtype=np.uint8)
    r = _LIB.ers_follow_approaches(_ptr(Q), _ptr(okc), steps, nb, dof, _ptr(b), len(b), float(limit), _ptr(out),
                                   _ptr(alive))
    if r == -1:
        return False
    return out, alive.view(bool)
