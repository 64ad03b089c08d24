"""Collision checking of an arm against itself and a table-top scene (pinocchio + coal).

One :class:`CollisionChecker` serves one scene and any number of arm base positions: the environment
objects (table top, target cup, obstacles) are attached to the universe and their ``base_T_obj``
placements are rewritten when the base moves (:meth:`CollisionChecker.set_base`).

Choices, each for a reason:

* Links are convex hulls of the real meshes: a hull contains its mesh, so the check is never less
  conservative than the meshes, and GJK on convex shapes is fast.
* Adjacent links (and geometries on the same joint) are not checked against each other: their meshes
  touch by construction. Neither is the base link against the table top it is bolted to.
* Every environment object is inflated by ``padding`` (default 1 cm). This is a safety margin for a real
  wheelchair, and it makes motions validated at a finite joint step also collision-free between the
  checks (a 0.01 rad step moves no point of the arm by more than about 1.4 cm).
* The table top is a 10 m x 10 m x 1 m box whose upper face is the table plane: the paper's infinite
  table, seen by the arm. When the arm base is below the table top (``Scene.table_is_slab``) it is the
  table's footprint times its thickness instead, padded on every side, and the base link is checked
  against it too.
* The approach to the grasp (``in_collision(q, approach=True)``) has its own target rule: every link
  but the fingers is checked against the padded target as everywhere else, and the fingers (the
  ``contact`` geometries) against a second, unpadded copy of the target (kind ``"target_contact"``),
  so that they may come to contact but not penetrate (the contact stop:
  :mod:`ease_of_reach.arm.contact`). The copy's pairs are inactive in the other checks (the padded
  target contains it).

Lengths are metres, angles radians.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import coal
import numpy as np
import pinocchio as pin

from ..memo import cached

if TYPE_CHECKING:  # annotations only: the arm model builds its checker (arm/model.py imports this module)
    from .model import ArmModel

_compute_collisions = pin.computeCollisions
_compute_collision = pin.computeCollision  # one pair's narrow phase
_update_placements = pin.updateGeometryPlacements

#: Half-extent of the table-top slab (m): "infinite" for a 1 m-reach arm.
TABLE_HALF_EXTENT = 5.0
TABLE_THICKNESS = 1.0

#: GJK's tolerance (m) in every collision query. At coal's 1e-6 its collision test declared some
#: pairs apart (a distance "lower bound" of ~1e-7 m) that penetrate by millimetres: a JACO wrist
#: link 4.7 mm deep in a box in the benchmark scene ``scene6``, 211 of the hull's 1,066 vertices
#: inside the box (``tests/test_collision.py``). At 1e-9 that case and every
#: recorded one are right, at the same cost a call (2.6-3.7 µs a pair, measured on 3,000 pairs).
GJK_TOLERANCE = 1e-9


def deterministic_requests(gd: pin.GeometryData) -> None:
    """Make every collision query of ``gd`` a function of the two placements alone: GJK starts from
    coal's default guess, not from the last query's answer on the same pair (pinocchio's default
    keeps that answer, so a verdict would depend on which configurations were checked before, and the
    same configuration could get different verdicts in different runs of the same map: a speed change
    that only reorders checks would change maps), at :data:`GJK_TOLERANCE`."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)  # coal's old name of the same switch
        for req in gd.collisionRequests:
            req.enable_cached_gjk_guess = False
            req.gjk_initial_guess = coal.GJKInitialGuess.DefaultGuess
            req.gjk_tolerance = GJK_TOLERANCE


@dataclass(frozen=True)
class EnvObject:
    """A static environment body: coal geometry and its pose in the world frame."""

    name: str
    kind: str  # "table" | "target" | "obstacle"
    geometry: coal.CollisionGeometry
    world_T_obj: pin.SE3
    #: For the sphere tests (:class:`~ease_of_reach.arm.spheres.SphereScene`) of a mesh's inflated hull:
    #: its face planes (F, 4) in the object frame, ``n·x + d <= 0`` inside, and its vertices (k, 3); of
    #: a point cloud's voxels: a :class:`~ease_of_reach.arm.spheres.VoxelSet`. None for a box or cylinder.
    planes: np.ndarray | None = None
    vertices: np.ndarray | None = None
    voxels: object | None = None
    #: A mesh's piece as the compiled pass reads it: its packed polytope
    #: (:func:`~ease_of_reach.arm.kernels.polytope_half`) and the towers that hold it
    #: (:func:`~ease_of_reach.shapes.polytope_towers`), in the object frame; None otherwise.
    polytope: tuple | None = None


def _yaw_se3(x: float, y: float, z: float, yaw: float = 0.0) -> pin.SE3:
    c, s = np.cos(yaw), np.sin(yaw)
    R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return pin.SE3(R, np.array([x, y, z], dtype=float))


def target_geometry(target, table_height: float, padding: float = 0.0) -> tuple[coal.CollisionGeometry, pin.SE3]:
    """The target's solid inflated by ``padding`` m (0: the target itself) and its world pose: an
    upright cylinder, or a box turned by its yaw, standing on the table top at ``table_height`` m."""
    tx, ty = target.position
    if target.shape == "box":
        sx, sy, sz = target.size
        geom = coal.Box(sx + 2 * padding, sy + 2 * padding, sz + 2 * padding)
        return geom, _yaw_se3(tx, ty, table_height + sz / 2, target.yaw)
    return coal.Cylinder(target.radius + padding, target.height + 2 * padding), _yaw_se3(tx, ty, table_height + target.height / 2)


def env_objects(scene, padding: float = 0.01) -> list[EnvObject]:
    """The table plane, the target cup and the obstacles of ``scene`` (world frame), inflated by ``padding`` m."""
    h = scene.table.height
    tx, ty = scene.target.position
    if scene.table_is_slab:  # the arm base below the table top: the slab it reaches over, padded all round
        fp, th = scene.table.footprint, scene.table.thickness
        objs = [EnvObject("table_slab", "table", coal.Box(fp.size[0] + 2 * padding, fp.size[1] + 2 * padding,
                                                          th + 2 * padding),
                          _yaw_se3(fp.center[0], fp.center[1], h - th / 2, fp.yaw))]
    else:
        objs = [
            EnvObject(
                "table", "table",
                coal.Box(2 * TABLE_HALF_EXTENT, 2 * TABLE_HALF_EXTENT, TABLE_THICKNESS),
                _yaw_se3(tx, ty, h - TABLE_THICKNESS / 2 + padding),
            )
        ]
    objs.append(EnvObject("target", "target", *target_geometry(scene.target, h, padding)))
    for i, o in enumerate(scene.obstacles):
        name = f"obstacle_{i}"
        if o.shape == "box":
            sx, sy, sz = o.size
            geom = coal.Box(sx + 2 * padding, sy + 2 * padding, sz + 2 * padding)
            objs.append(EnvObject(name, "obstacle", geom, _yaw_se3(o.position[0], o.position[1], h + sz / 2, o.yaw)))
        elif o.shape == "cylinder":
            geom = coal.Cylinder(o.radius + padding, o.height + 2 * padding)
            objs.append(EnvObject(name, "obstacle", geom, _yaw_se3(o.position[0], o.position[1], h + o.height / 2)))
        elif o.shape == "mesh":
            objs.extend(_mesh_objects(name, o, h, padding))
        else:
            objs.append(_points_object(name, o, h, padding))
    return objs


def _mesh_objects(name: str, o, table_height: float, padding: float) -> list[EnvObject]:
    """A mesh obstacle as its convex pieces (its hull, or its decomposition:
    :func:`~ease_of_reach.shapes.mesh_pieces`), each inflated face by face
    (:func:`~ease_of_reach.shapes.inflated_hull`)."""
    from ..shapes import _stamp

    pose = _yaw_se3(o.position[0], o.position[1], table_height, o.yaw)
    pieces = _mesh_parts(_stamp(str(o.file)), float(o.scale), str(o.collision), float(padding))
    return [EnvObject(name if len(pieces) == 1 else f"{name}_{k}", "obstacle", geom, pose, planes=planes,
                      vertices=verts, polytope=(half, towers))
            for k, (verts, planes, geom, half, towers) in enumerate(pieces)]


@cached("arm.collision._mesh_parts", 64, "a mesh's inflated convex pieces in its own frame (vertices, planes, coal's "
        "geometry, the compiled pass's packed polytope and towers) per file stamp, scale, collision and padding")
def _mesh_parts(stamp: tuple[str, int, int], scale: float, collision: str, padding: float) -> tuple:
    """Each inflated piece of a mesh (:func:`~ease_of_reach.shapes.inflated_pieces`) with what every place
    and yaw of the mesh reads again: coal's convex geometry (a geometry is not changed by placing it), the
    packed polytope of the compiled pass (:func:`~ease_of_reach.arm.kernels.polytope_half`) and the towers
    that hold it (:func:`~ease_of_reach.shapes.polytope_towers`), found once."""
    from ..shapes import inflated_pieces, polytope_towers
    from .kernels import polytope_half

    out = []
    for verts, planes in inflated_pieces(stamp[0], scale, collision, padding):
        half = polytope_half(verts)
        half.setflags(write=False)
        out.append((verts, planes, coal.ConvexBase.convexHull([v for v in verts], False, None), half,
                    polytope_towers(verts)))
    return tuple(out)


def _points_object(name: str, o, table_height: float, padding: float) -> EnvObject:
    """A point cloud as an octree of its voxels dilated by the padding (world frame)."""
    from .spheres import VoxelSet

    g = o.geometry(table_height)
    centres = g.voxel_centres(padding)
    geom = coal.makeOctree(centres, g.resolution)
    return EnvObject(name, "obstacle", geom, pin.SE3.Identity(), voxels=VoxelSet(centres, g.resolution))


class CollisionChecker:
    """Is a configuration of the arm, based at ``p_world``, free of self- and scene collisions?"""

    def __init__(self, arm: ArmModel, objects: list[EnvObject], self_collision: bool = True,
                 contact: tuple[EnvObject, list[int]] | None = None):
        """``self_collision=False`` checks the arm against ``objects`` only. ``contact``: the unpadded
        target and the arm geometries (indices in ``arm.collision_model``: the fingers) that the
        approach checks against it instead of the padded target."""
        self.arm = arm
        self.model = arm.model
        self.data = arm.model.createData()
        gm = arm.collision_model.copy()
        n_arm = gm.ngeoms
        arm_joint = [gm.geometryObjects[i].parentJoint for i in range(n_arm)]
        self.objects = list(objects)
        self._env_ids = []
        for obj in self.objects:
            go = pin.GeometryObject(obj.name, 0, 0, obj.world_T_obj, obj.geometry)
            self._env_ids.append(gm.addGeometryObject(go))
        fingers = set(contact[1]) if contact is not None else set()
        self._placed = list(zip(self.objects, self._env_ids))  # every universe object, for set_base
        contact_id = None  # the unpadded target the fingers may touch during the approach
        if contact is not None:
            obj = contact[0]
            contact_id = gm.addGeometryObject(pin.GeometryObject(obj.name, 0, 0, obj.world_T_obj, obj.geometry))
            self._placed.append((obj, contact_id))
        # Index pairs only (never hold pair objects from gm.collisionPairs while editing the list).
        pairs = []
        for i in range(n_arm):
            for j in range(i + 1, n_arm):
                if self_collision and abs(arm_joint[i] - arm_joint[j]) > 1:
                    pairs.append((i, j))
        self._target_pairs = []
        self._finger_target_pairs = []  # fingers vs the padded target: off during the approach
        for obj, k in zip(self.objects, self._env_ids):
            for i in range(n_arm):
                if obj.name == "table" and arm_joint[i] == 0:
                    continue  # the base link stands on the table plane (not on a slab it is below)
                if obj.kind == "target":
                    self._target_pairs.append(len(pairs))
                    if i in fingers:
                        self._finger_target_pairs.append(len(pairs))
                pairs.append((i, k))
        self._contact_pairs = []  # fingers vs the unpadded target: on during the approach only
        if contact_id is not None:
            for i in sorted(fingers):
                self._contact_pairs.append(len(pairs))
                pairs.append((i, contact_id))
        gm.removeAllCollisionPairs()
        for i, j in pairs:
            gm.addCollisionPair(pin.CollisionPair(i, j))
        self.geom_model = gm
        self.pairs = pairs
        self.contact_id = contact_id
        self.n_self_pairs = sum(1 for i, j in pairs if j < n_arm)
        # GeometryData only now, after the pair list is final (an earlier one segfaults).
        self.geom_data = pin.GeometryData(gm)
        self.geom_data_no_target = pin.GeometryData(gm)
        self.geom_data_approach = pin.GeometryData(gm)
        for p in self._target_pairs + self._contact_pairs:
            self.geom_data_no_target.deactivateCollisionPair(p)
        for p in self._contact_pairs:
            self.geom_data.deactivateCollisionPair(p)
        for p in self._finger_target_pairs:
            self.geom_data_approach.deactivateCollisionPair(p)
        for gd in (self.geom_data, self.geom_data_no_target, self.geom_data_approach):
            deterministic_requests(gd)
        # Broad phase (AABB culling, then GJK on the surviving registered pairs): ~5x faster than
        # checking every pair. It reads the object placements at each call, so set_base needs no update.
        self._manager = pin.BroadPhaseManager_NaiveCollisionManager(self.model, gm, self.geom_data)
        self._manager_no_target = pin.BroadPhaseManager_NaiveCollisionManager(self.model, gm, self.geom_data_no_target)
        self._manager_approach = pin.BroadPhaseManager_NaiveCollisionManager(self.model, gm, self.geom_data_approach)
        self.world_T_base = pin.SE3.Identity()
        self.set_base(np.zeros(3))

    def set_base(self, p_world: np.ndarray) -> None:
        """Put the arm base at world position ``p_world`` (m); the base frame has the world's axes."""
        self.world_T_base = pin.SE3(np.eye(3), np.asarray(p_world, dtype=float))
        base_T_world = self.world_T_base.inverse()
        for obj, k in self._placed:
            self.geom_model.geometryObjects[k].placement = base_T_world * obj.world_T_obj

    def _data_for(self, ignore_target: bool, approach: bool):
        if ignore_target:
            return self.geom_data_no_target, self._manager_no_target
        if approach:
            return self.geom_data_approach, self._manager_approach
        return self.geom_data, self._manager

    def in_collision(self, q: np.ndarray, ignore_target: bool = False, approach: bool = False) -> bool:
        """True if ``q`` (radians) collides. ``ignore_target``: the target is ignored for every link;
        ``approach``: the approach's rule (the ``contact`` fingers against the unpadded target, every
        other link against the padded one; without ``contact`` the same as the default check)."""
        manager = self._data_for(ignore_target, approach)[1]
        return bool(pin.computeCollisions(self.model, self.data, manager, np.asarray(q, dtype=float), True))

    def in_collision_pairwise(self, q: np.ndarray, ignore_target: bool = False, approach: bool = False) -> bool:
        """The same test, every registered pair checked in turn (no broad phase): the reference."""
        gd = self._data_for(ignore_target, approach)[0]
        return bool(pin.computeCollisions(self.model, self.data, self.geom_model, gd, np.asarray(q, dtype=float), True))

    def pairs_collide(self, q: np.ndarray, pair_ids, ignore_target: bool = False, approach: bool = False) -> bool:
        """True if one of the registered pairs ``pair_ids`` (indices into :attr:`pairs`) collides at ``q``
        (radians), under the rule of :meth:`in_collision` with the same flags; coal's narrow phase on
        those pairs alone, in order, stopping at the first collision. The same verdict as
        :meth:`in_collision` wherever every other active pair is known to be apart (the sphere
        prefilter's proof: :meth:`~ease_of_reach.arm.spheres.ConfigSpheres.maybe_hit_pairs`)."""
        gm, gd = self.geom_model, self._data_for(ignore_target, approach)[0]
        _update_placements(self.model, self.data, gm, gd, q)
        for p in pair_ids:
            if _compute_collision(gm, gd, p):
                return True
        return False

    def is_valid(self, q: np.ndarray) -> bool:
        """Collision-free: the planner's validity checker, called a few thousand times a query, so it
        goes straight to coal (``q``: a float64 array of the arm's joints, radians; the same test as
        ``not in_collision(q)``, about 1 µs less a call)."""
        return not _compute_collisions(self.model, self.data, self._manager, q, True)

    def colliding_pairs(self, q: np.ndarray, approach: bool = False) -> list[tuple[str, str]]:
        """Names of every colliding pair at ``q`` (diagnostics; ``approach``: the approach's rule)."""
        gd = self._data_for(False, approach)[0]
        pin.computeCollisions(self.model, self.data, self.geom_model, gd, np.asarray(q, dtype=float), False)
        out = []
        for k, (i, j) in enumerate(self.pairs):
            if gd.activeCollisionPairs[k] and gd.collisionResults[k].isCollision():
                out.append((self.geom_model.geometryObjects[i].name, self.geom_model.geometryObjects[j].name))
        return out
