"""Does the target fit between the open fingers? The hand's opening and the target's width across it.

A grasp closes the fingers across the target along the grasp frame's closing axis (y,
:mod:`ease_of_reach.grasps`). The target must enter between the open fingers' tips: its width along
that axis must be less than the **opening**, the gap between the tips' inner faces. We read the
opening from the same convex hulls the exact engine checks: the **tips** are the hand's geometries whose
foremost point along the approach axis is within :data:`TIP_DEPTH` of the hand's foremost point; the
opening is the gap between the innermost vertices of the tips on either side of the closing axis
(JACO j2s6s200: 0.122 m; the UR5's plates: 0.055 m; the Panda's hand, fingers open: 0.080 m). Lengths
are metres, angles radians.
"""

from __future__ import annotations


import numpy as np
from ..memo import cached

#: How far behind the hand's foremost point (m, along the approach axis) its tips are read.
TIP_DEPTH = 0.005
#: A target fits when it is at most this much wider than the opening (m): as wide as the open hand is
#: a grasp (closing needs no travel), and the hulls round the finger meshes by a fraction of a
#: millimetre (the Panda's 80 mm hand reads 79.96 mm).
FIT_TOL = 0.001


def fits(width: float, opening: float | None) -> bool:
    """Whether a target ``width`` m across fits an open hand of ``opening`` m (:data:`FIT_TOL`; None:
    an opening not known, every width fits)."""
    return opening is None or width <= opening + FIT_TOL


#: A tip geometry reaching more than this (m) across the closing axis on both sides spans it: the hand
#: has no gap there to read (a flange or a palm, no fingers).
SPAN_TOL = 0.001


@cached("arm.opening.hand_geometries_ee", 4, "the hand's hull vertices in the grasp frame per arm")
def hand_geometries_ee(arm_name: str | None = None) -> tuple[np.ndarray, ...]:
    """Hull vertices (n_i, 3) of each of the hand's geometries (every geometry on the grasp frame's
    joint, the last one), grasp frame, m; ``arm_name``: a scene's ``arm.name`` (None: the default arm)."""
    from .model import shared_arm

    return hand_vertices(shared_arm(arm_name))


def hand_vertices(arm) -> tuple[np.ndarray, ...]:
    """:func:`hand_geometries_ee` of a loaded arm (an :class:`~ease_of_reach.arm.model.ArmModel`), in the
    order of its collision model."""
    from .spheres import hull_vertices

    ee = arm.model.frames[arm.ee_frame_id]
    last = ee.parentJoint
    joint_T_ee = ee.placement
    pts = []
    for g in arm.collision_model.geometryObjects:
        if g.parentJoint != last:
            continue
        ee_T_geom = joint_T_ee.inverse() * g.placement
        v = hull_vertices(g.geometry)
        pts.append(v @ ee_T_geom.rotation.T + ee_T_geom.translation)
    return tuple(pts)


@cached("arm.opening.hand_opening", 8, "the open hand's gap (m) per arm")
def hand_opening(arm_name: str | None = None) -> float | None:
    """The gap (m) between the open fingers' tips of arm ``arm_name`` (a scene's ``arm.name``; None:
    the default arm), along the grasp frame's closing axis: the arm file's ``tcp.opening`` if it gives
    one, else read from the hulls; None when the hulls do not tell (:func:`opening_reading`): then no
    width is refused."""
    return opening_reading(arm_name)[0]


@cached("arm.opening.opening_reading", 8, "the open hand's gap and how it was read, per arm")
def opening_reading(arm_name: str | None = None) -> tuple[float | None, str]:
    """``(opening, how)``: :func:`hand_opening` (m, or None) and how it was found, in words (what
    ``ers arms`` shows). The hulls do not tell when a tip has no geometry on one side of the closing
    axis (a one-jaw gripper whose jaw closes onto its frame) or a tip geometry spans the axis (a
    flange without fingers, e.g. a UR's ``tool0``): then no target is refused for its width."""
    from .catalog import describe_arm

    given = describe_arm(arm_name).spec.tcp.opening
    if given is not None:
        return float(given), "the arm file's tcp.opening"
    parts = hand_geometries_ee(arm_name)  # each geometry's hull vertices, grasp frame: x approach, y closing
    if not parts:
        return None, "not read: no geometry on the grasp frame's link; no target refused (tcp.opening states it)"
    tips = [v for v, t in zip(parts, tip_mask(parts)) if t]
    if any(v[:, 1].min() < -SPAN_TOL and v[:, 1].max() > SPAN_TOL for v in tips):
        return None, ("not read: the hand's foremost geometry spans the closing axis (a flange without fingers?); "
                      "no target refused (tcp.opening states it)")
    tips = np.vstack(tips)
    left, right = tips[tips[:, 1] > 0, 1], tips[tips[:, 1] < 0, 1]
    if len(left) == 0 or len(right) == 0:
        return None, ("not read: the hand's tips are on one side of the closing axis (a one-jaw gripper?); "
                      "no target refused (tcp.opening states it)")
    return float(left.min() - right.max()), "read from the hand's hulls"


def tip_mask(parts) -> np.ndarray:
    """Which of the hand's geometries (hull vertices (n_i, 3) each, grasp frame: x approach, y closing, m)
    are its tips: their foremost point within :data:`TIP_DEPTH` of the hand's."""
    if not len(parts):
        return np.zeros(0, dtype=bool)
    front = max(float(v[:, 0].max()) for v in parts)
    return np.array([float(v[:, 0].max()) >= front - TIP_DEPTH for v in parts], dtype=bool)


def jaws(parts) -> np.ndarray:
    """Which of the hand's geometries (as :func:`tip_mask` takes them) are the jaws the opening is read
    between: the tips, when each lies on one side of the closing axis and both sides have one; none
    otherwise (a flange, a palm, a one-jaw gripper)."""
    tips = tip_mask(parts)
    out = np.zeros(len(tips), dtype=bool)
    sides = set()
    for i in np.flatnonzero(tips):
        v = parts[i]
        if v[:, 1].min() < -SPAN_TOL and v[:, 1].max() > SPAN_TOL:
            return out  # spans the axis: no gap to close
        sides.add(bool(v[:, 1].mean() > 0))
    if sides == {True, False}:
        out[tips] = True
    return out


def target_width(target, closing_axis: np.ndarray) -> float:
    """The target's width (m) along the horizontal ``closing_axis`` (a unit (3,) or (2,) vector, world):
    a cylinder's diameter; a box's extent projected on the axis (its yaw counted)."""
    a = np.asarray(closing_axis, dtype=float)[:2]
    n = float(np.hypot(a[0], a[1]))
    if n < 1e-12:
        return 0.0
    a = a / n
    if target.shape == "box":
        c, s = np.cos(target.yaw), np.sin(target.yaw)
        ux, uy = np.array([c, s]), np.array([-s, c])
        return float(target.size[0] * abs(a @ ux) + target.size[1] * abs(a @ uy))
    return 2.0 * float(target.radius)


def side_closing_axes() -> np.ndarray:
    """The closing axes (8, 2) of the horizontal and 45° directions of azimuth k·π/4 (both share one per
    azimuth: horizontal, perpendicular to the azimuth, :func:`~ease_of_reach.grasps.grasp_frames`); the
    top grasp's rolls are among them."""
    a = np.arange(8) * np.pi / 4
    return np.column_stack([-np.sin(a), np.cos(a)])


def check_target_fits(scene, source: str = "<scene>") -> None:
    """An :class:`~ease_of_reach.errors.ErsError` naming ``source`` and the target's field when the
    target (each of several) is wider than the scene's arm's open hand (:func:`hand_opening`) along
    every closing axis of the approach directions (the side ones at k·π/4; the top grasp's, which
    turns with the base's bearing, any horizontal axis): no grasp can put the fingers round it. (Where it is
    too wide along some axes only, those directions are ``approach_blocked`` in the exact map.)"""
    check_widths(scene, hand_opening(scene.arm.name), source)


@cached("arm.opening._narrowest", 256, "a target's narrowest width across the fingers (m) per target")
def _narrowest(target) -> float:
    """The target's width (m) across the fingers of its best grasp: the side and 45° directions' closing
    axes, and for a box the top grasp's (its fingers close across bearing + roll: any axis, at some base)."""
    widths = [target_width(target, a) for a in side_closing_axes()]
    if target.shape == "box":
        widths.append(float(min(target.size[0], target.size[1])))
    return min(widths)


def check_widths(scene, opening: float | None, source: str | None = "<scene>", arm: str | None = None) -> None:
    """:func:`check_target_fits` for a known ``opening`` (m; e.g. the one a model file records), NumPy
    only; ``source``: the file the message starts with (None: none); ``arm``: the arm's name for the
    message (default: the scene's)."""
    from ..errors import ErsError

    targets = scene.targets
    if opening is None:
        return
    for i, t in enumerate(targets):
        narrowest = _narrowest(t)
        if not fits(narrowest, opening):
            if arm is None:
                from .catalog import describe_arm

                arm = describe_arm(scene.arm.name).name
            name = "target" if len(targets) == 1 else f"target[{i}]"
            field = "size" if t.shape == "box" else "radius"
            raise ErsError(("" if source is None else f"{source}: ") + f"{name}.{field}: the target is "
                           f"{narrowest:.3g} m across at its narrowest, wider than the {arm} arm's open hand "
                           f"({opening:.3g} m between the finger tips, `ers arms` shows it): no grasp fits round it; "
                           "grasp a narrower target or use an arm whose hand fits it (an arm file states its "
                           "hand's opening as tcp.opening, docs/ARMS.md)")
