"""The arm, from its description file: where its URDF is, its joints, grasp frame, hand and home rule.

An arm is data: a small YAML file (``data/arms/<name>.yaml`` for the shipped ones, or any user file;
docs/ARMS.md lists every field) read into an :class:`ArmSpec`, validated like a scene (a bad field is
one line naming the file and the field), and turned into an :class:`Arm`, which every layer below
the scene asks for what it needs: the pinocchio model of the actuated joints, the collision geometry
(convex hulls of the link meshes), the grasp (tool centre point) frame, the home rule, the joints the
IK locks. Nothing else in the package names a joint, a link or a frame of a particular robot.

Conventions, each for a reason:

* The model keeps the spec's ``joints`` only, in that order (the configuration vector); every other
  movable joint (fingers) is locked at its ``fixed_joints`` value (default 0) by
  ``pinocchio.buildReducedModel``. ``continuous`` joints are loaded as ``revolute`` with limits ±2π rad,
  so that pinocchio stores one angle per joint (nq = nv) and the planner sees a box-shaped joint space.
* The grasp frame (``tcp``) is a URDF frame, moved by ``xyz`` (m, in that frame) and turned so that
  its x axis is ``approach_axis`` (the hand moves along it into the target) and its y axis
  ``closing_axis`` (the fingers close along it): :mod:`ease_of_reach.grasps` poses that frame. When it
  is the URDF frame itself (no offset, axes +x/+y) the URDF frame is used as it is.
* The base frame is the URDF root; the world puts it at ``world_T_base`` (a pure translation: the
  first joint turns the arm about the vertical, so the base's yaw is irrelevant).

Lengths are metres, angles radians.
"""

from __future__ import annotations

import functools
import os
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .catalog import ArmDescription, describe_arm
from ..memo import cached

#: The name of the grasp frame added to the model when ``tcp`` is not a URDF frame as it is.
TCP_FRAME = "ers_tcp"

#: The environment variable listing the arms (identity hashes) whose ``ik: auto`` choice of the
#: numerical IK has been said (:meth:`Arm._note_auto_ik`).
_IK_NOTED_ENV = "ERS_IK_NOTED"


def _frame_id(model: pin.Model, name: str) -> int:
    """The id of frame ``name``: a link's (body) frame before a joint's or an operational one of that name."""
    for kind in (pin.FrameType.BODY, pin.FrameType.OP_FRAME, pin.FrameType.FIXED_JOINT, pin.FrameType.JOINT):
        if model.existFrame(name, kind):
            return model.getFrameId(name, kind)
    raise KeyError(name)


def _rotation_to_tcp(approach: str, closing: str) -> np.ndarray:
    """``frame_R_tcp``: columns are the tcp's x (approach), y (closing), z = x × y in the frame's axes."""
    def axis(a: str) -> np.ndarray:
        v = np.zeros(3)
        v["xyz".index(a[1])] = 1.0 if a[0] == "+" else -1.0
        return v

    x, y = axis(approach), axis(closing)
    return np.column_stack([x, y, np.cross(x, y)])


@dataclass(frozen=True)
class ArmModel:
    """Pinocchio kinematic model, collision geometry (convex hulls) and the grasp frame id of one arm."""

    model: pin.Model
    collision_model: pin.GeometryModel
    ee_frame_id: int
    arm: "Arm"

    @property
    def lower(self) -> np.ndarray:
        """Lower joint limits, radians."""
        return np.array(self.model.lowerPositionLimit)

    @property
    def upper(self) -> np.ndarray:
        """Upper joint limits, radians."""
        return np.array(self.model.upperPositionLimit)

    def base_T_ee(self, q: np.ndarray, data: pin.Data | None = None) -> pin.SE3:
        """Forward kinematics of the grasp frame in the arm base frame."""
        data = data if data is not None else self.model.createData()
        pin.framesForwardKinematics(self.model, data, np.asarray(q, dtype=float))
        return data.oMf[self.ee_frame_id].copy()


class Arm(ArmDescription):
    """One arm, from its description file, with its pinocchio models; built once per file and process
    (:func:`get_arm`)."""

    # -- models ----------------------------------------------------------------------------------
    @functools.cached_property
    def _full(self) -> tuple[pin.Model, list[int]]:
        """The URDF's model and the ids of the joints the reduced model locks."""
        try:
            full = pin.buildModelFromXML(self.urdf_text)
        except (RuntimeError, ValueError) as e:
            raise self._fail("urdf", f"pinocchio cannot read it: {' '.join(str(e).split())}") from None
        names = [self.file_joint(full.names[i]) for i in range(1, full.njoints)]
        for j in self.spec.joints:
            if j not in names:
                raise self._fail("joints", f"{j!r}: no such movable joint in the URDF")
        for j in self.spec.fixed_joints:
            if j not in names:
                raise self._fail(f"fixed_joints.{j}", "no such movable joint in the URDF")
        for i in range(1, full.njoints):
            if full.nqs[i] != 1:
                raise self._fail("joints", f"{self.file_joint(full.names[i])!r}: only one-angle (revolute, prismatic, "
                                           "continuous) joints are supported")
        lock = [i for i in range(1, full.njoints) if self.file_joint(full.names[i]) not in self.spec.joints]
        return full, lock

    def _q_locked(self, full: pin.Model) -> np.ndarray:
        q = pin.neutral(full)
        for j, v in self.spec.fixed_joints.items():
            q[full.idx_qs[full.getJointId(self.urdf_joint(j))]] = v
        return q

    def _reduce(self, geometry: pin.GeometryModel | None = None):
        full, lock = self._full
        if not lock:
            return (full, geometry) if geometry is not None else full
        q = self._q_locked(full)
        if geometry is None:
            return pin.buildReducedModel(full, lock, q)
        model, (geom,) = pin.buildReducedModel(full, [geometry], lock, q)
        return model, geom

    @functools.cached_property
    def kinematic_model(self) -> pin.Model:
        """The model of :attr:`ArmSpec.joints` (nq = nv = dof, in that order), with the grasp frame."""
        model = self._reduce()
        names = tuple(self.file_joint(model.names[i]) for i in range(1, model.njoints))
        if names != self.spec.joints:
            raise self._fail("joints", f"must be listed in the URDF's order {list(names)}")
        self._add_tcp(model)
        return model

    def _add_tcp(self, model: pin.Model) -> None:
        t = self.spec.tcp
        if not model.existFrame(t.frame):
            raise self._fail("tcp.frame", f"{t.frame!r}: no such frame in the URDF")
        if self._tcp_is_urdf_frame:
            return
        parent = _frame_id(model, t.frame)
        f = model.frames[parent]
        frame_T_tcp = pin.SE3(_rotation_to_tcp(t.approach_axis, t.closing_axis), np.array(t.xyz, dtype=float))
        model.addFrame(pin.Frame(TCP_FRAME, f.parentJoint, parent, f.placement * frame_T_tcp, pin.FrameType.OP_FRAME))

    @property
    def _tcp_is_urdf_frame(self) -> bool:
        """The grasp frame is the URDF frame as it is (no offset, x approaching, y closing)."""
        t = self.spec.tcp
        return t.xyz == (0.0, 0.0, 0.0) and (t.approach_axis, t.closing_axis) == ("+x", "+y")

    @property
    def ee_frame_name(self) -> str:
        """The grasp frame's name in :attr:`kinematic_model`."""
        return self.spec.tcp.frame if self._tcp_is_urdf_frame else TCP_FRAME

    @functools.cached_property
    def home_q(self) -> np.ndarray:
        """The home reference configuration (rad)."""
        q = np.array(self.spec.home.q, dtype=float)
        q.flags.writeable = False
        return q

    @functools.cached_property
    def home_preference(self) -> tuple[np.ndarray, np.ndarray]:
        """(prefer_q, weights): the home pose's branch minimising Σ w |q − prefer_q| is taken."""
        h = self.spec.home
        p = np.array(h.prefer_q if h.prefer_q is not None else h.q, dtype=float)
        w = np.array(h.prefer_weights if h.prefer_weights is not None else np.ones(self.dof), dtype=float)
        return p, w

    @functools.cached_property
    def locked(self) -> list[tuple[int, tuple[float, ...]]]:
        """(joint index, values) the IK holds, in joint order."""
        return [(self.spec.joints.index(j), tuple(v)) for j, v in self.spec.locked.items()]

    def geometry(self, kind: str = "collision") -> pin.GeometryModel:
        """The reduced model's ``collision`` or ``visual`` geometry (meshes as the URDF has them)."""
        full, _ = self._full
        gtype = pin.GeometryType.COLLISION if kind == "collision" else pin.GeometryType.VISUAL
        try:
            geom = pin.buildGeomFromUrdfString(full, self.urdf_text, gtype, package_dirs=self.package_dirs)
        except (RuntimeError, ValueError) as e:
            raise self._fail("urdf", f"cannot load its {kind} meshes: {' '.join(str(e).split())}") from None
        _, geom = self._reduce(geom)
        return geom

    def load(self, convex: bool = True) -> ArmModel:
        """The arm with its real meshes; ``convex`` replaces each link mesh by its convex hull.

        Convex hulls contain the meshes, so a hull check is never less conservative than a mesh check.
        The hulls are kept on disk (:mod:`ease_of_reach.arm.hullcache`): reading the meshes and building
        the hulls takes ~0.4 s (the JACO), reading them back ~15 ms, bit for bit the same geometry.
        """
        model = self.kinematic_model
        geom = self._convex_geometry() if convex else self.geometry("collision")
        out = ArmModel(model=model, collision_model=geom, ee_frame_id=_frame_id(model, self.ee_frame_name), arm=self)
        self._check_home(out)
        return out

    def _convex_geometry(self) -> pin.GeometryModel:
        """The collision geometry with each mesh replaced by its convex hull, from the hull cache when
        it holds this arm's (same URDF, joints, libraries and mesh files), else built and cached."""
        from . import hullcache

        key = hullcache.arm_key(self)
        geom = hullcache.load(key)
        if geom is not None:
            return geom
        geom = self.geometry("collision")
        for go in geom.geometryObjects:
            mesh = go.geometry
            if hasattr(mesh, "buildConvexHull"):  # a mesh (BVH); primitives (boxes) are convex already
                mesh.buildConvexHull(True, "Qt")
                go.geometry = mesh.convex
        hullcache.save(key, geom)
        return geom

    def _check_home(self, arm: ArmModel) -> None:
        """The home reference must be within the joint limits and free of self-collision."""
        from .collision import CollisionChecker

        q, lo, hi = self.home_q, arm.lower, arm.upper
        for i, name in enumerate(self.spec.joints):
            if not lo[i] - 1e-9 <= q[i] <= hi[i] + 1e-9:
                raise self._fail("home.q", f"{name} = {q[i]:g} rad is outside its limits [{lo[i]:g}, {hi[i]:g}]")
        pairs = CollisionChecker(arm, []).colliding_pairs(q)
        if pairs:
            raise self._fail("home.q", f"the arm collides with itself there ({pairs[0][0]} with {pairs[0][1]})")

    def horizontal_reach(self, dz: float) -> float:
        """An upper bound (m) on the horizontal distance from the base's vertical axis at which the grasp
        frame can be ``dz`` m above the base: the IK's reach ball (:attr:`~ease_of_reach.arm.ik.ArmIK.reach_radius`
        round its centre on the first joint's axis) cut at that height."""
        ik = self.ik()
        c = np.asarray(ik.reach_centre, dtype=float)
        h2 = ik.reach_radius ** 2 - (float(dz) - float(c[2])) ** 2
        return float(np.hypot(c[0], c[1])) + (float(np.sqrt(h2)) if h2 > 0 else 0.0)

    @property
    def redundancy(self):
        """The searched redundant joint (:class:`~ease_of_reach.arm.ik.Redundancy`), or None."""
        from .ik import Redundancy

        r = self.spec.redundancy
        return None if r is None else Redundancy(self.spec.joints.index(r.joint), float(r.step), float(r.refine),
                                                 include=tuple(float(v) for v in r.include))

    def ik(self, tol: float = 1e-6):
        """The IK of the grasp frame the arm file's ``ik`` chooses: analytical
        (:class:`~ease_of_reach.arm.ik.ArmIK`) or numerical (:class:`~ease_of_reach.arm.numeric_ik.NumericIK`;
        ``auto``: where EAIK has no decomposition, see :attr:`ik_choice`); ``tol``: m and rad, the
        largest FK residual of a returned solution. One solver per ``tol`` and arm."""
        cache = self.__dict__.setdefault("_ik_solvers", {})
        if tol not in cache:
            cache[tol] = self._build_ik(tol)
        return cache[tol]

    @property
    def ik_choice(self) -> tuple[str, str]:
        """(``"analytical"`` or ``"numerical"``, why: empty, or what made ``ik: auto`` choose the
        numerical IK)."""
        self.ik()
        return self.__dict__["_ik_kind"]

    def _build_ik(self, tol: float):
        from .ik import ArmIK, IkError

        model = self.kinematic_model
        ee = _frame_id(model, self.ee_frame_name)
        solver = self.spec.ik.solver
        searched = self.spec.redundancy is not None
        free = self.dof - len(self.locked) - int(searched)
        why = ""
        if solver == "auto" and self.dof > 6 and not self.locked and not searched:
            solver, why = "numeric", f"{self.dof} joints, none locked"
        if solver != "numeric":
            try:
                ik = ArmIK(model, ee, locked=self.locked, tol=tol, redundancy=self.redundancy)
                self.__dict__["_ik_kind"] = ("analytical", "")
                return ik
            except IkError as e:
                # auto: only an arm EAIK cannot split falls back, not a wrong count or type of joints
                field = "redundancy" if searched else "locked" if self.locked else "joints"
                if solver != "auto" or free != 6 or "decomposition" not in str(e) and "EAIK rejects" not in str(e):
                    hint = ("" if solver != "auto" or "outside its limits" in str(e)
                            else "; or write ik: numeric (without locked): every joint solved numerically")
                    raise self._fail(field, f"{e}{hint}") from None
                solver, why = "numeric", "EAIK knows no decomposition" + (" (locked ignored)" if self.locked else "")
        from .numeric_ik import NumericIK

        s = self.spec.ik
        try:
            ik = NumericIK(model, ee, restarts=s.restarts, seed=s.seed, branches=s.branches, tol=tol)
        except IkError as e:
            raise self._fail("ik", str(e)) from None
        self.__dict__["_ik_kind"] = ("numerical", why)
        if why:
            self._note_auto_ik(why)
        return ik

    def _note_auto_ik(self, why: str) -> None:
        """One stderr line a process tree (the environment carries it to worker processes) saying
        that ``ik: auto`` chose the numerical IK."""
        import sys

        noted = os.environ.get(_IK_NOTED_ENV, "").split(os.pathsep)
        if self.identity_sha256 in noted:
            return
        os.environ[_IK_NOTED_ENV] = os.pathsep.join([*filter(None, noted), self.identity_sha256])
        print(f"ers: note: {self.source}: ik: the arm {self.name!r} uses the numerical IK ({why}; slower than "
              "the analytical one, docs/ARMS.md; write ik: numeric to choose it)", file=sys.stderr)


@cached("arm.model.get_arm", 16, "one Arm per shipped name or arm file (the URDF's models: MBs)")
def get_arm(name_or_path: str | os.PathLike | None = None) -> Arm:
    """The arm a shipped name (``ers arms``) or an arm file path stands for (None: the default JACO);
    one object per name or path and process, from the spec :func:`~ease_of_reach.arm.catalog.describe_arm`
    read."""
    d = describe_arm(name_or_path)
    return Arm(d.spec, d.source)


def load_arm(name_or_path: str | os.PathLike | None = None, convex: bool = True) -> ArmModel:
    """:meth:`Arm.load` of :func:`get_arm` (``name_or_path``)."""
    return get_arm(name_or_path).load(convex=convex)


@cached("arm.model.shared_arm", 4, "one loaded arm (convex hulls) per name or arm file")
def shared_arm(name_or_path: str | None = None) -> ArmModel:
    """One loaded arm (convex hulls) per name and process, for the readers that only read it (the exact
    engine's checkers copy its geometry; the hand's hulls and opening); ``name_or_path``: a scene's
    ``arm.name`` (None: the default arm)."""
    return get_arm(name_or_path).load()
