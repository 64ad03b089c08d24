"""The Kinova JACO2 6-DOF arm (j2s6s200) from ``example-robot-data``: kinematic and collision models.

The URDF's three ``continuous`` joints (1, 4, 6) are loaded as ``revolute`` with limits ±2π rad so
that pinocchio stores one angle per joint (nq = 6) and the planner sees a box-shaped joint space.
Lengths are metres, angles radians. The arm's base frame ``base`` is the URDF root; the world frame
puts it at ``world_T_base`` (a pure translation here: joint 1 turns freely, so base yaw is irrelevant).
"""

from __future__ import annotations

import functools
import glob
import os
import re
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..errors import ErsError

#: The arm's joints, in URDF (and configuration-vector) order.
JOINT_NAMES = tuple(f"j2s6s200_joint_{i}" for i in range(1, 7))
#: The end-effector frame: its x axis is the approach axis, its y axis the fingers' closing axis.
EE_FRAME = "j2s6s200_end_effector"
#: The SRDF's ``arm_up`` state with joint 3 wrapped into its limits (radians): collision-free.
HOME_Q = np.array([np.pi / 2, 2.618, 3 * np.pi / 2, np.pi, 2.618, 0.0])

_URDF_REL = "example-robot-data/robots/kinova_description/robots/kinova.urdf"


def robot_data_share() -> Path:
    """The ``share`` folder that holds ``example-robot-data`` (env ``ERS_ROBOT_DATA`` overrides it)."""
    env = os.environ.get("ERS_ROBOT_DATA")
    candidates = [Path(env)] if env else []
    for base in {sys.prefix, *sys.path}:
        candidates += [Path(p) for p in glob.glob(os.path.join(base, "cmeel.prefix", "share"))]
        candidates += [Path(p) for p in glob.glob(os.path.join(base, "lib", "python*", "site-packages", "cmeel.prefix", "share"))]
    for share in candidates:
        if (share / _URDF_REL).is_file():
            return share
    raise ErsError("example-robot-data: kinova.urdf not found; install the package (pip install example-robot-data) or set ERS_ROBOT_DATA")


def urdf_path() -> Path:
    """Path of the JACO2 URDF shipped by ``example-robot-data``."""
    return robot_data_share() / _URDF_REL


@functools.lru_cache(maxsize=1)
def urdf_text() -> str:
    """The URDF with continuous joints rewritten as revolute (limits ±2π rad already present)."""
    return re.sub(r'type="continuous"', 'type="revolute"', urdf_path().read_text())


@dataclass
class ArmModel:
    """Pinocchio kinematic model, visual/collision geometry (convex hulls) and the EE frame id."""

    model: pin.Model
    collision_model: pin.GeometryModel
    ee_frame_id: int

    @property
    def lower(self) -> np.ndarray:
        """Lower joint limits, radians."""
        return np.array(self.model.lowerPositionLimit)

    @property
    def upper(self) -> np.ndarray:
        """Upper joint limits, radians."""
        return np.array(self.model.upperPositionLimit)

    def base_T_ee(self, q: np.ndarray, data: pin.Data | None = None) -> pin.SE3:
        """Forward kinematics of the end-effector frame in the arm base frame."""
        data = data if data is not None else self.model.createData()
        pin.framesForwardKinematics(self.model, data, np.asarray(q, dtype=float))
        return data.oMf[self.ee_frame_id].copy()


@functools.lru_cache(maxsize=1)
def kinematic_model() -> pin.Model:
    """The JACO2 kinematic model (nq = 6, joints in :data:`JOINT_NAMES` order)."""
    model = pin.buildModelFromXML(urdf_text())
    names = tuple(model.names[i] for i in range(1, model.njoints))
    assert names == JOINT_NAMES, names
    return model


def load_arm(convex: bool = True) -> ArmModel:
    """Build the arm with its real meshes; ``convex`` replaces each link mesh by its convex hull.

    Convex hulls contain the meshes, so a hull check is never less conservative than a mesh check.
    """
    model = kinematic_model()
    share = robot_data_share()
    geom = pin.buildGeomFromUrdfString(model, urdf_text(), pin.GeometryType.COLLISION, package_dirs=[str(share)])
    if convex:
        for go in geom.geometryObjects:
            mesh = go.geometry
            mesh.buildConvexHull(True, "Qt")
            go.geometry = mesh.convex
    return ArmModel(model=model, collision_model=geom, ee_frame_id=model.getFrameId(EE_FRAME))
