"""Where the open hand first touches the target along a straight approach: the grasp's contact stop.

The hand (every geometry on the grasp frame's joint, :func:`hand_geometries`) is rigid and the target
fixed, so along direction ``d`` the hand at distance ``s`` before the grasp point (the target's axis,
half-way up) is the hand of the axis pose translated by ``-s·d``. The stop ``s*`` is the largest ``s``
at which the hand meets the target, coming from far away (:func:`contact_offset`):

* the fingers (:func:`finger_mask`) may come to contact with the *unpadded* target: their hulls stop
  when they touch it;
* the hand's other geometries (the JACO's link 6, a palm or wrist plate) stop at the *padded* target:
  they never come within the padding of it.

Convex hulls cannot tell a finger's inner face from its back or tip, so "only the fingers' inner faces
may touch the cup" is approximated by "only finger geometries may come within the padding, nothing
penetrates the unpadded target". The translation is rigid, so the distance between one convex piece and
the (convex) target is a convex, 1-Lipschitz function of ``s``: stepping down by the current distance
(sphere tracing) never jumps over a contact, and converges to the first one (to ``tol``, 0.5 mm by
default, always on the free side). It needs no base: it is computed once per evaluator (and per roll of
the top grasp).

Lengths are metres, angles radians.
"""

from __future__ import annotations

import coal
import numpy as np
import pinocchio as pin

#: Substrings (lower case) of the hand's geometry names that are fingers, per arm file name; the default
#: is ``"finger"`` (the JACO's ``link_finger_*``/``finger_tip_*``, the Panda's ``left/rightfinger``).
#: Where (m before the axis pose) the contact search starts: beyond any hand. The stop depends on it
#: within ``tol``, so every caller (engine and estimate) uses this one.
S_MAX = 0.6


def hand_geometries(arm) -> list[int]:
    """Indices in ``arm.collision_model`` of the hand: every geometry on the grasp frame's joint."""
    last = arm.model.frames[arm.ee_frame_id].parentJoint
    return [i for i, g in enumerate(arm.collision_model.geometryObjects) if g.parentJoint == last]


def finger_mask(arm, geoms: list[int]) -> np.ndarray:
    """Which of the hand's geometries ``geoms`` (:func:`hand_geometries`) are fingers (bool array): those
    whose name says "finger"; in a hand with none so named (the UR5's plates, ``tool0_0`` and
    ``tool0_1``), its jaws, the tips on either side of the closing axis that its opening is read between
    (:func:`~ease_of_reach.arm.opening.jaws`). The rule reads the URDF's geometries, not the arm's name,
    so an arm file of another name for the same hand gets the same fingers."""
    from .opening import hand_vertices, jaws

    names = [arm.collision_model.geometryObjects[i].name.lower() for i in geoms]
    named = np.array(["finger" in n for n in names], dtype=bool)
    if named.any() or not len(geoms):
        return named
    parts = hand_vertices(arm)
    if len(parts) != len(geoms):
        return named
    return jaws(parts)


class HandContact:
    """The hand's geometries relative to the grasp frame, and their contact stops against a target.

    ``target`` / ``target_padded``: the target's coal geometry, unpadded and padded, and ``world_T_target``
    its pose (the same for both; world axes, m).
    """

    def __init__(self, arm, target: coal.CollisionGeometry, target_padded: coal.CollisionGeometry,
                 world_T_target: pin.SE3, tol: float = 5e-4):
        self.arm = arm
        self.geoms = hand_geometries(arm)
        self.fingers = finger_mask(arm, self.geoms)
        ee = arm.model.frames[arm.ee_frame_id]
        joint_T_ee = ee.placement
        self.ee_T_geom = [joint_T_ee.inverse() * arm.collision_model.geometryObjects[i].placement for i in self.geoms]
        self.shapes = [arm.collision_model.geometryObjects[i].geometry for i in self.geoms]
        self.target, self.target_padded = target, target_padded
        self.tf_target = coal.Transform3s(world_T_target.rotation, world_T_target.translation)
        self.tol = tol

    def distances(self, world_T_ee: np.ndarray) -> np.ndarray:
        """Distance (m; <= 0 when they meet) of each hand geometry to its target (unpadded for
        fingers, padded for the rest) with the grasp frame at ``world_T_ee`` (4, 4)."""
        T = pin.SE3(world_T_ee[:3, :3], world_T_ee[:3, 3])
        out = np.empty(len(self.geoms))
        for n, (shape, eTg, finger) in enumerate(zip(self.shapes, self.ee_T_geom, self.fingers)):
            g = T * eTg
            req, res = coal.DistanceRequest(), coal.DistanceResult()
            target = self.target if finger else self.target_padded
            out[n] = coal.distance(shape, coal.Transform3s(g.rotation, g.translation), target, self.tf_target, req, res)
        return out

    def contact_offset(self, world_T_ee_axis: np.ndarray, d: np.ndarray, s_max: float = S_MAX) -> float:
        """The stop ``s*`` (m): the largest ``s`` in [0, ``s_max``] at which the hand, at
        ``world_T_ee_axis`` moved back by ``s·d``, is within ``tol`` of its target; 0 if it meets
        nothing before the axis pose (also when no geometry is on the grasp frame's joint). Always on the
        free side (distance > 0) unless the hand meets the target even at ``s_max``."""
        if not self.geoms:
            return 0.0
        s = float(s_max)
        T = np.array(world_T_ee_axis, dtype=float)
        d = np.asarray(d, dtype=float)
        p0 = T[:3, 3].copy()
        for _ in range(10_000):
            T[:3, 3] = p0 - s * d
            dist = float(self.distances(T).min())
            if dist <= self.tol:
                return s
            s -= dist - self.tol / 2  # a 1-Lipschitz distance: no contact in between
            if s <= 0.0:
                T[:3, 3] = p0
                return 0.0 if self.distances(T).min() > 0 else self._bisect(T, p0, d, 0.0, s + dist - self.tol / 2)
        raise RuntimeError("contact search did not converge")

    def _bisect(self, T, p0, d, lo, hi) -> float:
        """Bisection between ``lo`` (the hand meets the target) and ``hi`` (free), to ``tol / 4``."""
        while hi - lo > self.tol / 4:
            mid = (lo + hi) / 2
            T[:3, 3] = p0 - mid * d
            if self.distances(T).min() > 0:
                hi = mid
            else:
                lo = mid
        return hi


def contact_target(scene, padding: float):
    """The target's coal geometries (unpadded, padded by ``padding``) and world pose, as
    :func:`~ease_of_reach.arm.collision.env_objects` builds them (of the scene's empty version: no
    obstacle is built)."""
    from .collision import env_objects

    empty = scene.empty() if hasattr(scene, "empty") else scene
    bare = next(o for o in env_objects(empty, 0.0) if o.kind == "target")
    padded = next(o for o in env_objects(empty, padding) if o.kind == "target")
    return bare.geometry, padded.geometry, bare.world_T_obj
