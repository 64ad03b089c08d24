"""The 17 grasp approach directions of the paper's Figure 1 and their pre-grasp / grasp poses.

Directions (world frame, z up), π/4 apart: 8 horizontal at azimuths k·π/4, 8 from 45° above at
the same azimuths, 1 straight down; the 8 from 45° below and the one from straight below are blocked by
the table and not counted. Direction k is stored as the unit vector ``d`` along which the hand
*moves* toward the cup (so a hand coming from the +x side has ``d = (-1, 0, 0)``).

Poses of the arm's grasp frame (its arm file's ``tcp``: its x axis is the approach axis, its y
axis the axis along which the two fingers close):

* grasp: the frame's origin (between the finger tips) at the cup's axis, half-way up the cup;
  x along ``d``; y horizontal and perpendicular to ``d`` so the fingers close across the cup's axis.
  For the top grasp the roll about the vertical is free; we fix y perpendicular to the bearing from
  the cup to the arm base, which keeps the map rotation-invariant about the cup.
* pre-grasp: the grasp pose moved back along ``-d`` by the standoff (default 0.10 m: 6 cm between the
  finger tips and a 4 cm-radius cup, room for the open hand).

Lengths are metres, angles radians.
"""

from __future__ import annotations

import numpy as np

#: Number of approach directions the paper counts (Figure 1).
N_DIRECTIONS = 17


def grasp_point(scene) -> np.ndarray:
    """The grasp point (world frame, m): on the target's vertical axis, at its ``grasp_height`` above the
    table top (default half-way up the target)."""
    t = scene.target
    return np.array([t.position[0], t.position[1], scene.table.height + t.grasp_z])


def approach_directions() -> np.ndarray:
    """The 17 unit approach vectors ``d`` (17, 3), world frame: the hand moves along ``d`` into the cup."""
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
    return out


def grasp_frames(p_grasp_world: np.ndarray, bearing_to_base: float) -> np.ndarray:
    """Rotation matrices ``world_R_ee`` (17, 3, 3) of the grasp for every approach direction.

    ``bearing_to_base``: azimuth (rad) of the arm base seen from the cup, used for the top grasp's roll.
    """
    del p_grasp_world  # the rotation does not depend on where the cup is
    Rs = []
    for d in approach_directions():
        x = d
        horiz = np.array([d[0], d[1], 0.0])
        if np.linalg.norm(horiz) < 1e-9:  # straight down: roll free, fingers across the base bearing
            y = np.array([-np.sin(bearing_to_base), np.cos(bearing_to_base), 0.0])
        else:
            h = horiz / np.linalg.norm(horiz)
            y = np.array([-h[1], h[0], 0.0])
        z = np.cross(x, y)
        Rs.append(np.column_stack([x, y, z]))
    return np.array(Rs)


def approach_offsets(standoff: float, approach_step: float) -> np.ndarray:
    """Distances (m) before the grasp at which the straight approach is checked: from the pre-grasp
    (``standoff``) down to 0, at most ``approach_step`` apart."""
    n_steps = max(1, int(np.ceil(standoff / approach_step)))
    return np.linspace(standoff, 0.0, n_steps + 1)


def grasp_poses(p_grasp_world: np.ndarray, bearing_to_base: float, standoff: float, offsets: np.ndarray | None = None) -> np.ndarray:
    """``world_T_ee`` (17, n, 4, 4) along each approach, at distances ``offsets`` (m) before the grasp.

    ``offsets`` defaults to ``[standoff]`` (the pre-grasp); 0 is the grasp itself.
    """
    offsets = np.array([standoff] if offsets is None else offsets, dtype=float)
    Rs = grasp_frames(p_grasp_world, bearing_to_base)
    dirs = approach_directions()
    T = np.zeros((N_DIRECTIONS, len(offsets), 4, 4))
    T[..., :3, :3] = Rs[:, None]
    T[..., :3, 3] = np.asarray(p_grasp_world, dtype=float)[None, None] - dirs[:, None, :] * offsets[None, :, None]
    T[..., 3, 3] = 1.0
    return T
