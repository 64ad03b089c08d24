"""The 17 grasp approach directions of the paper's Figure 1 and their pre-grasp / grasp poses.

Directions (world frame, z up), π/4 apart: 8 horizontal at azimuths k·π/4, 8 from 45° above at
the same azimuths, 1 straight down; the 8 from 45° below and the one from straight below are blocked by
the table and not counted. Direction k is stored as the unit vector ``d`` along which the hand
*moves* toward the cup (so a hand coming from the +x side has ``d = (-1, 0, 0)``).

Poses of the arm's grasp frame (its arm file's ``tcp``: its x axis is the approach axis, its y
axis the axis along which the two fingers close):

* axis pose: the frame's origin (between the finger tips) at the cup's axis, half-way up the cup;
  x along ``d``; y horizontal and perpendicular to ``d`` so the fingers close across the cup's axis.
  For the top grasp the roll about the vertical is free; roll 0 puts y perpendicular to the bearing
  from the cup to the arm base, which keeps the map rotation-invariant about the cup, and the exact
  engine tries ``top_rolls`` rolls ``k·π/top_rolls`` (:func:`top_rolls`) on top of it.
* grasp (contact) pose: the axis pose moved back along ``-d`` by the contact offset ``s*``, where the
  open hand first touches the target (:mod:`ease_of_reach.arm.contact`; it depends on the arm and the
  target, not on the base). The axis pose itself would put the JACO's palm 2.8 cm inside the cup.
* pre-grasp: the grasp pose moved back along ``-d`` by the standoff (default 0.10 m), i.e. the axis
  pose moved back by ``s* + standoff``: the same 10 cm of straight approach for every direction and
  arm, room for the open hand whatever the hand's size (the standoff is measured from the contact,
  not from the axis, so a longer hand does not start closer to the cup).

The offsets below (``offsets``) are distances before the *axis* pose; the exact engine passes
``s* + approach_offsets(standoff, approach_step)``.

Lengths are metres, angles radians.
"""

from __future__ import annotations


import numpy as np
from .memo import cached

#: Number of approach directions the paper counts (Figure 1).
N_DIRECTIONS = 17


def grasp_point(scene) -> np.ndarray:
    """The grasp point (world frame, m): on the target's vertical axis, at its ``grasp_height`` above the
    table top (default half-way up the target)."""
    t = scene.target
    return np.array([t.position[0], t.position[1], scene.table.height + t.grasp_z])


def approach_directions() -> np.ndarray:
    """The 17 unit approach vectors ``d`` (17, 3), world frame: the hand moves along ``d`` into the cup."""
    return _approach_directions().copy()


@cached("grasps._approach_directions", 1, "the 17 approach directions (17, 3), a few hundred bytes")
def _approach_directions() -> np.ndarray:
    dirs = []
    for elevation in (0.0, np.pi / 4):
        for k in range(8):
            a = k * np.pi / 4
            # The hand comes from azimuth a at this elevation above the cup, moving toward it.
            u = np.array([np.cos(elevation) * np.cos(a), np.cos(elevation) * np.sin(a), np.sin(elevation)])
            dirs.append(-u)
    dirs.append(np.array([0.0, 0.0, -1.0]))
    out = np.array(dirs)
    out[np.abs(out) < 1e-15] = 0.0
    out.flags.writeable = False
    return out


def quarter_turn_permutation() -> np.ndarray:
    """(17,) ``perm``: the direction each approach direction becomes when the scene turns a quarter turn
    (+π/2) about the vertical through the grasp point: ``R·d[k] = d[perm[k]]`` (the top one stays)."""
    d = _approach_directions()
    turned = d @ np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # rows R d, R = Rz(+π/2)
    perm = np.array([int(np.argmin(np.linalg.norm(d - t, axis=1))) for t in turned])
    assert np.allclose(d[perm], turned, atol=1e-12)
    return perm


def quarter_turn(ok: np.ndarray) -> np.ndarray:
    """A per-direction map ``ok`` (17, n, n) of bases on a square grid centred on the grasp point (rows
    y, columns x) turned a quarter turn (+π/2) about it: the map of the turned scene, where the base at
    (x, y) is moved to (−y, x) and each direction to its turned one (:func:`quarter_turn_permutation`).
    A scene that the turn leaves as it is (an upright cylinder on an unbounded table, an arm whose first
    joint turns all the way round) has a map equal to its turn."""
    ok = np.asarray(ok)
    n = ok.shape[1]
    out = np.empty_like(ok)
    iy, ix = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    out[quarter_turn_permutation()[:, None, None], ix[None], n - 1 - iy[None]] = ok
    return out


def top_rolls(n: int) -> np.ndarray:
    """The ``n`` rolls (rad) of the top grasp about the vertical, added to the base bearing:
    ``k·π/n`` for k in 0..n-1. A two-finger hand rolled by π is the same hand (its fingers swap,
    joint 6 turns by π), so the distinct rolls lie in [0, π): n = 4 tries every π/4."""
    return np.arange(int(n)) * np.pi / int(n)


def grasp_frames(p_grasp_world: np.ndarray, bearing_to_base: float, top_roll: float = 0.0) -> np.ndarray:
    """Rotation matrices ``world_R_ee`` (17, 3, 3) of the grasp for every approach direction.

    ``bearing_to_base``: azimuth (rad) of the arm base seen from the cup, used for the top grasp's roll;
    ``top_roll`` (rad) is added to it (:func:`top_rolls`).
    """
    del p_grasp_world  # the rotation does not depend on where the cup is
    Rs = np.empty((N_DIRECTIONS, 3, 3))
    Rs[:-1] = _side_frames()  # the same for every base: computed once
    Rs[-1] = _frame(_approach_directions()[-1], bearing_to_base, top_roll)
    return Rs


def _frame(d: np.ndarray, bearing_to_base: float, top_roll: float) -> np.ndarray:
    """``world_R_ee`` (3, 3) of approach direction ``d`` (see :func:`grasp_frames`)."""
    x = d
    horiz = np.array([d[0], d[1], 0.0])
    if np.linalg.norm(horiz) < 1e-9:  # straight down: roll free, fingers across the base bearing
        a = bearing_to_base + top_roll
        y = np.array([-np.sin(a), np.cos(a), 0.0])
    else:
        h = horiz / np.linalg.norm(horiz)
        y = np.array([-h[1], h[0], 0.0])
    z = np.cross(x, y)
    return np.column_stack([x, y, z])


@cached("grasps._side_frames", 1, "the side and 45 degree directions' grasp frames (16, 3, 3)")
def _side_frames() -> np.ndarray:
    """The frames (16, 3, 3) of the side and 45° directions (they do not depend on the base)."""
    out = np.array([_frame(d, 0.0, 0.0) for d in _approach_directions()[:-1]])
    out.flags.writeable = False
    return out


def approach_offsets(standoff: float, approach_step: float) -> np.ndarray:
    """Distances (m) before the grasp (contact) pose at which the straight approach is solved by IK:
    from the pre-grasp (``standoff``) down to 0, at most ``approach_step`` apart (the exact engine
    also checks collisions between them, every ``max_joint_step`` of joint motion)."""
    n_steps = max(1, int(np.ceil(standoff / approach_step)))
    return np.linspace(standoff, 0.0, n_steps + 1)


def grasp_poses(p_grasp_world: np.ndarray, bearing_to_base: float, standoff: float, offsets: np.ndarray | None = None,
                top_roll: float = 0.0) -> np.ndarray:
    """``world_T_ee`` (17, n, 4, 4) along each approach, at distances ``offsets`` (m) before the axis pose.

    ``offsets``: (n,) for every direction, or (17, n) one row per direction; defaults to ``[standoff]``;
    0 is the axis pose. ``top_roll``: see :func:`grasp_frames`.
    """
    offsets = np.array([standoff] if offsets is None else offsets, dtype=float)
    offsets = np.broadcast_to(offsets, (N_DIRECTIONS, offsets.shape[-1]))
    Rs = grasp_frames(p_grasp_world, bearing_to_base, top_roll)
    dirs = _approach_directions()
    T = np.zeros((N_DIRECTIONS, offsets.shape[1], 4, 4))
    T[..., :3, :3] = Rs[:, None]
    T[..., :3, 3] = np.asarray(p_grasp_world, dtype=float)[None, None] - dirs[:, None, :] * offsets[:, :, None]
    T[..., 3, 3] = 1.0
    return T
