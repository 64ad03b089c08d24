"""Validated scene description: table, target cup, obstacles on the table, the base grid, the arm base.

All lengths are metres, angles radians, the world frame has z up. Positions are (x, y) on the table
top; every object stands on the table top, so overlap checks are 2-D (in the xy plane).

Scene files are YAML or JSON; :func:`load_scene` turns every user mistake into one
:class:`~ease_of_reach.errors.SceneError` line ``"{path}: {field}: {message}"``.
"""

from __future__ import annotations

import json
import math
import os
from contextvars import ContextVar
from importlib import resources
from pathlib import Path
from typing import Annotated, Any, Iterable, Literal, Sequence, Union

import numpy as np
import yaml
from pydantic import AfterValidator, BaseModel, ConfigDict, Field, PrivateAttr, ValidationError, field_validator, model_validator
from pydantic_core import PydanticCustomError

from ease_of_reach.datafile import data_error, describe_errors, read_data_file, type_name
from ease_of_reach.errors import ErsError
from ease_of_reach.fileio import atomic_write_text

__all__ = [
    "OVERLAP_TOL",
    "Arm",
    "BoxObstacle",
    "CylinderObstacle",
    "MeshObstacle",
    "PointsObstacle",
    "Room",
    "Footprint",
    "Grid",
    "MAX_TARGETS",
    "MAX_OBSTACLES",
    "Obstacle",
    "Scene",
    "Table",
    "Target",
    "default_scene_path",
    "load_default_scene",
    "load_scene",
    "penetration",
    "read_data_file",
    "save_scene",
    "scene_from_dict",
    "shapes_overlap",
]

#: The largest grid a scene may ask for, cells a side: 200 x 200 bases at the default 0.1 m cover 20 m
#: (an arm reaches about 1 m), and an exact map of the reachable ones would take hours.
MAX_GRID_CELLS = 200

#: The arm base counts as below the table top (the table is a slab) when it is more than this below (m).
SLAB_TOL = 1e-3

#: The most targets a scene may list (``target:`` a list): each is an estimate (and an exact map) of its own.
MAX_TARGETS = 8

#: The most obstacles a scene may have: each is a collision object of every check of the exact engine
#: (a scene of that many is validated in well under a second).
MAX_OBSTACLES = 1000

#: Two shapes overlap when they penetrate by more than this (m); touching is allowed.
OVERLAP_TOL = 1e-9

# Strict floats: ints are accepted, strings/bools/None are not; NaN and +-inf are rejected.
_Real = Annotated[float, Field(strict=True, allow_inf_nan=False)]
_Positive = Annotated[float, Field(strict=True, allow_inf_nan=False, gt=0)]
_XY = tuple[_Real, _Real]

#: Bounds of the physical quantities (m unless said): what a room, a table, a target, an obstacle, a
#: grid and an arm mount can be. Beyond them the numbers still pass through the engine but mean nothing
#: (a table 1e30 m high makes a map that ignores its obstacle, a 1e-9 m grid an all-zero map), so they
#: are refused, the bound in the error.
MAX_COORD = 100.0  #: any world or wheelchair xy coordinate (|x|, |y|)
MAX_YAW = 100.0  #: any rotation about z (|yaw|, rad)
MIN_LENGTH = 1e-4  #: any size of a target or an obstacle
MAX_TABLE_HEIGHT = 3.0  #: table.height and arm.base_height above the floor
MAX_TABLE_SIZE = 50.0  #: table.footprint.size, each side
MAX_THICKNESS = 1.0  #: table.thickness
MAX_TARGET_SIZE = 1.0  #: a target's radius, box sides; its height and grasp height: 2 m
MAX_OBSTACLE_SIZE = 10.0  #: an obstacle's size, radius and height
MIN_SPACING, MAX_SPACING = 1e-3, 2.0  #: grid.spacing
MAX_WHEELCHAIR = 5.0  #: wheelchair.size, each side; |arm_offset| each coordinate
MIN_SCALE, MAX_SCALE = 1e-6, 1e3  #: a mesh's scale (no unit)
MAX_WEIGHT = 1e6  #: a target's weight (no unit)


def _within(hi: float, what: str, lo: float | None = None, unit: str = "m", signed: bool = False):
    """A check of a number already finite (and > 0 unless ``signed``): ``lo <= v <= hi`` (``|v| <= hi``
    when ``signed``), the bound and ``what`` it bounds said in the error."""
    u = f" {unit}" if unit else ""

    def check(v: float) -> float:
        if lo is not None and v < lo:
            raise ValueError(f"must be at least {lo:g}{u} for {what} (got {v:g})")
        if (abs(v) if signed else v) > hi:
            raise ValueError(f"must be {'within +-' if signed else 'at most '}{hi:g}{u} for {what} (got {v:g})")
        return v

    return AfterValidator(check)


def _bounded(hi: float, what: str, lo: float | None = None, unit: str = "m"):
    """A number > 0, finite, at most ``hi`` (and at least ``lo``)."""
    return Annotated[float, Field(strict=True, allow_inf_nan=False, gt=0), _within(hi, what, lo, unit)]


_Coord = Annotated[float, Field(strict=True, allow_inf_nan=False), _within(MAX_COORD, "a position in a room", signed=True)]
_Yaw = Annotated[float, Field(strict=True, allow_inf_nan=False), _within(MAX_YAW, "a rotation", unit="rad", signed=True)]
_XYpos = tuple[_Coord, _Coord]
_TargetSize = _bounded(MAX_TARGET_SIZE, "a target to grasp", MIN_LENGTH)
_TargetHeight = _bounded(2 * MAX_TARGET_SIZE, "a target to grasp", MIN_LENGTH)
_ObstacleSize = _bounded(MAX_OBSTACLE_SIZE, "an obstacle on a table", MIN_LENGTH)
_OnWheelchair = Annotated[float, Field(strict=True, allow_inf_nan=False), _within(MAX_WHEELCHAIR, "on a wheelchair", signed=True)]

_MODEL_CONFIG = ConfigDict(extra="forbid", frozen=True)


class Footprint(BaseModel):
    """Oriented rectangle the table occupies on the floor (where the wheelchair cannot stand)."""

    model_config = _MODEL_CONFIG

    center: _XYpos = Field(description="centre of the rectangle in the world xy plane (m)")
    size: tuple[_bounded(MAX_TABLE_SIZE, "a table"), _bounded(MAX_TABLE_SIZE, "a table")] = Field(
        description="full edge lengths along the rectangle's own x and y axes (m)"
    )
    yaw: _Yaw = Field(default=0.0, description="rotation of the rectangle about world z (rad)")


class Table(BaseModel):
    """The table: its top height above the floor, optional floor footprint and the top's thickness.

    With the arm base on or above the table top the table is the paper's infinite plane (its footprint,
    if given, only keeps the wheelchair out). With the arm base *below* the table top (a counter higher
    than the armrest) it is a slab: the footprint's rectangle, ``thickness`` thick, which the arm must
    reach over; the footprint is then required.
    """

    model_config = _MODEL_CONFIG

    height: _bounded(MAX_TABLE_HEIGHT, "a table") = Field(description="height of the table top above the floor (m)")
    footprint: Footprint | None = Field(
        default=None, description="floor rectangle occupied by the table (m, rad); None if unknown"
    )
    thickness: _bounded(MAX_THICKNESS, "a table top") = Field(default=0.04, description="thickness of the table top (m): the slab the arm "
                                 "reaches over when its base is below the table top")


class Target(BaseModel):
    """The object to grasp, standing on the table top: an upright cylinder (a cup, a bottle, a mug: the
    default, a 4 cm x 12 cm cup) or a box turned by ``yaw`` about z.

    The grasp point is on the target's vertical axis at ``grasp_height`` above the table top (default:
    half its height). ``height`` is the target's top above the table top for both shapes (a box's is
    ``size[2]``). ``weight`` counts only when the scene has several targets (``target:`` a list).
    """

    model_config = _MODEL_CONFIG

    shape: Literal["cylinder", "box"] = Field(default="cylinder", description="'cylinder' or 'box' (no unit)")
    position: _XYpos = Field(description="centre of the target's base in the world xy plane (m)")
    radius: _TargetSize | None = Field(default=None, description="radius of a cylinder (m); default 0.04")
    height: _TargetHeight | None = Field(default=None, description="height above the table top (m); a cylinder's "
                                     "default 0.12, a box's is size[2]")
    size: tuple[_TargetSize, _TargetSize, _TargetHeight] | None = Field(
        default=None, description="a box's full edge lengths along its own x, y and z axes (m)")
    yaw: _Yaw = Field(default=0.0, description="a box's rotation about world z (rad)")
    grasp_height: _TargetHeight | None = Field(
        default=None, description="height of the grasp point above the table top (m); default half the height")
    weight: _bounded(MAX_WEIGHT, "a weight", unit="") = Field(default=1.0, description="its weight among several targets (no unit)")

    @model_validator(mode="before")
    @classmethod
    def _fill(cls, data: Any) -> Any:
        if not isinstance(data, dict):
            return data
        d = dict(data)
        if d.get("shape", "cylinder") == "box":
            if d.get("size") is None:
                raise PydanticCustomError("subfield_error", "{field}: {detail}",
                                          {"field": "size", "detail": "a box target needs size [x, y, z] (m)"})
            if d.get("radius") is not None:
                raise PydanticCustomError("subfield_error", "{field}: {detail}",
                                          {"field": "radius", "detail": "a box target has no radius (use size)"})
            size = d["size"]
            if d.get("height") is None and isinstance(size, (list, tuple)) and len(size) == 3:
                d["height"] = size[2]
        else:
            if d.get("size") is not None:
                raise PydanticCustomError("subfield_error", "{field}: {detail}", {
                    "field": "size", "detail": "a cylinder target has radius and height (or shape: box)"})
            if d.get("yaw", 0.0) not in (0, 0.0):
                raise PydanticCustomError("subfield_error", "{field}: {detail}",
                                          {"field": "yaw", "detail": "only a box target has a yaw"})
            d.setdefault("radius", 0.04)
            d.setdefault("height", 0.12)
            if d["radius"] is None:
                d["radius"] = 0.04
            if d["height"] is None:
                d["height"] = 0.12
        return d

    @model_validator(mode="after")
    def _consistent(self) -> "Target":
        if self.shape == "box" and abs(self.height - self.size[2]) > 1e-9:
            raise PydanticCustomError("subfield_error", "{field}: {detail}", {
                "field": "height", "detail": f"is {self.height:g} m but the box's size[2] is {self.size[2]:g} m"})
        if self.grasp_height is not None and self.grasp_height > self.height:
            raise PydanticCustomError("subfield_error", "{field}: {detail}", {
                "field": "grasp_height", "detail": f"{self.grasp_height:g} m is above the target's top "
                f"({self.height:g} m above the table)"})
        return self

    @property
    def grasp_z(self) -> float:
        """Height of the grasp point above the table top (m)."""
        return self.grasp_height if self.grasp_height is not None else self.height / 2

    @property
    def footprint_radius(self) -> float:
        """Circumscribed radius of its footprint (m): a cylinder's radius, a box's half diagonal."""
        return self.radius if self.shape == "cylinder" else 0.5 * math.hypot(self.size[0], self.size[1])

    def contains_xy(self, xy: np.ndarray) -> np.ndarray:
        """Which of the points ``xy`` (n, 2), world, m, lie strictly inside its footprint."""
        d = np.asarray(xy, dtype=float) - np.asarray(self.position, dtype=float)
        if self.shape == "box":
            c, s = math.cos(self.yaw), math.sin(self.yaw)
            u, v = c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]
            return (np.abs(u) < self.size[0] / 2) & (np.abs(v) < self.size[1] / 2)
        return np.hypot(d[:, 0], d[:, 1]) < self.radius

    def as_obstacle(self) -> "BoxObstacle | CylinderObstacle":
        """The same solid as an obstacle (what it is for the arm when another target is grasped)."""
        if self.shape == "box":
            return BoxObstacle(shape="box", position=self.position, size=self.size, yaw=self.yaw)
        return CylinderObstacle(shape="cylinder", position=self.position, radius=self.radius, height=self.height)


class BoxObstacle(BaseModel):
    """A box standing on the table top, rotated by yaw about z."""

    model_config = _MODEL_CONFIG

    shape: Literal["box"] = Field(description="shape tag, always 'box' (no unit)")
    position: _XYpos = Field(description="centre of the box's base in the world xy plane (m)")
    size: tuple[_ObstacleSize, _ObstacleSize, _ObstacleSize] = Field(
        description="full edge lengths along the box's own x, y and z axes (m)"
    )
    yaw: _Yaw = Field(default=0.0, description="rotation of the box about world z (rad)")

    @property
    def footprint_radius(self) -> float:
        """Circumscribed radius of the box's xy rectangle (m)."""
        return 0.5 * math.hypot(self.size[0], self.size[1])

    @property
    def height_z(self) -> float:
        """Height of the box above the table top (m)."""
        return self.size[2]

    @property
    def size_m(self) -> float:
        """Scalar size for the paper's blocking model: the longer xy edge (m)."""
        return max(self.size[0], self.size[1])


class CylinderObstacle(BaseModel):
    """An upright cylinder standing on the table top."""

    model_config = _MODEL_CONFIG

    shape: Literal["cylinder"] = Field(description="shape tag, always 'cylinder' (no unit)")
    position: _XYpos = Field(description="centre of the cylinder's base in the world xy plane (m)")
    radius: _ObstacleSize = Field(description="radius of the cylinder (m)")
    height: _ObstacleSize = Field(description="height of the cylinder above the table top (m)")

    @property
    def footprint_radius(self) -> float:
        """Circumscribed radius in the xy plane, i.e. the radius (m)."""
        return self.radius

    @property
    def height_z(self) -> float:
        """Height of the cylinder above the table top (m)."""
        return self.height

    @property
    def size_m(self) -> float:
        """Scalar size for the paper's blocking model: the diameter (m)."""
        return 2.0 * self.radius


def _file_error(field: str, exc: Exception) -> PydanticCustomError:
    return PydanticCustomError("subfield_error", "{field}: {detail}", {"field": field, "detail": str(exc)})


class MeshObstacle(BaseModel):
    """A triangle mesh (STL, OBJ or PLY) standing on the table top: its own frame scaled by ``scale``,
    lifted so that its lowest point rests on the table top, turned by ``yaw`` about z and its origin put
    at ``position``. The exact engine checks its convex hull (or, with ``collision: decomposed``, its
    convex pieces), the estimate its hull's towers (:meth:`towers`; Eq. 4, the plots and the 2-D checks its
    bounding box, :meth:`primitives`) (:mod:`ease_of_reach.shapes`)."""

    model_config = _MODEL_CONFIG

    shape: Literal["mesh"] = Field(description="shape tag, always 'mesh' (no unit)")
    file: str = Field(min_length=1, description="the mesh file (STL/OBJ/PLY); relative to the scene file's folder")
    position: _XYpos = Field(description="where the mesh frame's origin stands, world xy (m)")
    yaw: _Yaw = Field(default=0.0, description="rotation of the mesh about world z (rad)")
    scale: _bounded(MAX_SCALE, "a unit factor", MIN_SCALE, unit="") = Field(default=1.0, description="factor from the file's units to metres (e.g. 0.001 for mm)")
    collision: Literal["hull", "decomposed"] = Field(
        default="hull", description="what the exact engine checks: its convex hull (conservative) or CoACD's "
        "convex decomposition (follows a concave mesh; approximate)")

    @model_validator(mode="after")
    def _readable(self) -> "MeshObstacle":
        from .shapes import ShapeFileError

        try:
            g = self.geometry()
        except ShapeFileError as exc:
            across = self._across_unscaled()
            if across is not None and across * self.scale < 10 * MIN_LENGTH:  # fine at scale 1, too small here
                raise _file_error("scale", ValueError(
                    f"the mesh is {across * self.scale:.3g} m across at scale {self.scale:g}: too small to have a "
                    f"volume (a file in mm needs scale: 0.001, in m scale: 1)")) from None
            raise _file_error("file", exc) from None
        size = np.ptp(g.hull, axis=0)
        if size.max() > MAX_OBSTACLE_SIZE:
            raise _file_error("scale", ValueError(
                f"the mesh is {size.max():g} m across at scale {self.scale:g}, more than the {MAX_OBSTACLE_SIZE:g} m "
                "of an obstacle on a table (a file in mm needs scale: 0.001)"))
        try:
            if self.collision == "decomposed":
                from .shapes import mesh_pieces

                mesh_pieces(self.file, self.scale, self.collision)  # now, once, and on disk for the workers
        except ShapeFileError as exc:
            raise _file_error("file", exc) from None
        return self

    def _across_unscaled(self) -> float | None:
        """The mesh's largest extent in its file's own units, where the file reads as a solid at scale 1
        (None where it does not: the fault is the file's, not the scale's)."""
        from .shapes import ShapeFileError, mesh_geometry

        if self.scale == 1.0:
            return None
        try:
            return float(np.ptp(mesh_geometry(self.file, 1.0).hull, axis=0).max())
        except ShapeFileError:
            return None

    def geometry(self):
        """The mesh in its own frame (:class:`~ease_of_reach.shapes.MeshGeometry`, m), read once."""
        from .shapes import mesh_geometry

        return mesh_geometry(self.file, self.scale)

    def world_hull_xy(self) -> np.ndarray:
        """The xy of its convex hull's vertices in the world frame (m)."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        h = self.geometry().hull
        return np.column_stack([self.position[0] + c * h[:, 0] - s * h[:, 1],
                                self.position[1] + s * h[:, 0] + c * h[:, 1]])

    def primitives(self, table_height: float) -> tuple["BoxObstacle", ...]:
        """The box the estimate and the 2-D checks read: the smallest rectangle around its footprint
        (m, rad) times its height."""
        from .shapes import box_proxy

        return (BoxObstacle(**box_proxy(self.world_hull_xy(), self.geometry().height)),)

    def towers(self) -> tuple["BoxObstacle | CylinderObstacle", ...]:
        """The boxes and cylinders the per-direction estimate reads (m, rad): its convex hull cut into
        :data:`~ease_of_reach.shapes.TOWER_SLABS` slabs of its height, each slab's footprint in the smaller
        of a rectangle and a circle, standing from the table top to the slab's top
        (:func:`~ease_of_reach.shapes.hull_towers`). Their union holds the hull, as the bounding box does,
        with less to spare where the mesh narrows upwards or is round."""
        from .shapes import mesh_towers

        return tuple(BoxObstacle(**t) if t["shape"] == "box" else CylinderObstacle(**t)
                     for t in mesh_towers(self.file, self.scale, self.position, self.yaw))


class PointsObstacle(BaseModel):
    """A point cloud (PLY or PCD) in the world frame, as a depth camera sees the things on a table.

    Points at or below the table top (within half a voxel) are the table's and are dropped. The exact
    engine checks voxels of ``resolution`` m dilated by the padding, the estimate one box per cluster
    (:mod:`ease_of_reach.shapes`)."""

    model_config = _MODEL_CONFIG

    shape: Literal["points"] = Field(description="shape tag, always 'points' (no unit)")
    file: str = Field(min_length=1, description="the point file (PLY/PCD, world frame, m); relative to the scene file's folder")
    resolution: _bounded(0.1, "a point cloud's voxels", 0.002) = Field(
        default=0.01, description="voxel side of the exact engine's octree (m)")

    @field_validator("file")
    @classmethod
    def _readable(cls, v: str) -> str:
        from .shapes import ShapeFileError, read_points

        try:
            from .shapes import _check_file

            _check_file(v)
            if os.path.splitext(v)[1].lower() not in (".ply", ".pcd"):
                read_points(v)  # the suffix error
        except ShapeFileError as exc:
            raise ValueError(str(exc)) from None
        return v

    def geometry(self, table_height: float):
        """Its points above a table top at ``table_height`` m, voxels and clusters
        (:class:`~ease_of_reach.shapes.PointsGeometry`), read once."""
        from .shapes import points_geometry

        return points_geometry(self.file, self.resolution, table_height)

    def primitives(self, table_height: float) -> tuple["BoxObstacle", ...]:
        """One box per cluster of its points (m, rad): the footprint test's and the plots'."""
        return tuple(BoxObstacle(**p) for p in self.geometry(table_height).proxies())

    def estimate_primitives(self, table_height: float, targets=()) -> tuple["BoxObstacle | CylinderObstacle", ...]:
        """Boxes and upright cylinders that hold the exact engine's voxels of it, less the padding (m, rad;
        :meth:`~ease_of_reach.shapes.PointsGeometry.estimate_proxies`), kept off ``targets``' footprints
        where they can be: what the estimates read."""
        keep_out = tuple((*t.position, t.footprint_radius) for t in targets)
        return tuple(CylinderObstacle(**p) if p["shape"] == "cylinder" else BoxObstacle(**p)
                     for p in self.geometry(table_height).estimate_proxies(keep_out=keep_out))


Obstacle = Annotated[Union[BoxObstacle, CylinderObstacle, MeshObstacle, PointsObstacle],
                     Field(discriminator="shape")]  # tags: datafile.UNION_TAGS


class Grid(BaseModel):
    """Square grid of candidate arm-base positions, centred on the target (the first one when the scene
    has several), or on ``center``."""

    model_config = _MODEL_CONFIG

    cells: int = Field(default=20, ge=1, strict=True, description="number of cells along x and along y (count)")
    spacing: _bounded(MAX_SPACING, "a grid of arm bases", MIN_SPACING) = Field(
        default=0.1, description="distance between neighbouring cell centres (m)")
    center: _XYpos | None = Field(default=None, description="world xy of the grid's centre (m); None: the (first) "
                               "target's position")

    @field_validator("cells")
    @classmethod
    def _computable(cls, v: int) -> int:
        if v > MAX_GRID_CELLS:
            raise ValueError(f"at most {MAX_GRID_CELLS} cells a side ({MAX_GRID_CELLS ** 2:,} bases: an exact map "
                             f"of that many takes hours), got {v:,}")
        return v


class Arm(BaseModel):
    """Which arm (its description file) and where its base is mounted."""

    model_config = _MODEL_CONFIG

    base_height: _bounded(MAX_TABLE_HEIGHT, "an arm mount") | None = Field(
        default=None, description="height of the arm base above the floor (m); None means the table height"
    )
    name: str | None = Field(
        default=None, min_length=1,
        description="a shipped arm's name (`ers arms`) or an arm file's path; None means the default arm (jaco)",
    )

    @field_validator("name")
    @classmethod
    def _known_arm(cls, v: str | None) -> str | None:
        from .arm.catalog import arm_file

        if v is not None:
            try:
                arm_file(v)
            except ErsError as e:
                raise ValueError(str(e).removeprefix("arm: ")) from None
        return v


class Wheelchair(BaseModel):
    """The wheelchair: a footprint rectangle in its own frame (origin at the rectangle's centre, x
    forward, y to the left) and where the arm base is mounted in that frame."""

    model_config = _MODEL_CONFIG

    size: tuple[_bounded(MAX_WHEELCHAIR, "a wheelchair"), _bounded(MAX_WHEELCHAIR, "a wheelchair")] = Field(
        default=(1.10, 0.66), description="footprint length (along x) and width (along y) (m)"
    )
    arm_offset: tuple[_OnWheelchair, _OnWheelchair] = Field(
        default=(0.20, -0.30),
        description="arm base position in the wheelchair frame (m); the default is a JACO on the right armrest",
    )
    start: tuple[_Real, _Real, _Real] | None = Field(
        default=None, description="where the wheelchair stands now, world [x, y, yaw] (m, m, rad): `ers place` "
        "then chooses only poses it can drive to from here (with `room`, in the room; docs/SCENES.md)")


class Room(BaseModel):
    """The room around the table: an occupancy map in the ROS map_server / Nav2 format, in the world frame
    (:mod:`ease_of_reach.room`)."""

    model_config = _MODEL_CONFIG

    map: str = Field(min_length=1, description="the map's YAML (image, resolution, origin, negate, occupied_thresh, "
                     "free_thresh); relative to the scene file's folder")

    @model_validator(mode="after")
    def _readable(self) -> "Room":
        from .room import RoomMapError, load_room_map

        try:
            load_room_map(self.map)
        except RoomMapError as exc:
            raise _file_error("map", exc) from None
        return self


def _primitives(o, table_height: float) -> tuple:
    return (o,) if isinstance(o, (BoxObstacle, CylinderObstacle)) else o.primitives(table_height)


# ---------------------------------------------------------------------------------------------
# 2-D overlap geometry (exact): circles and oriented rectangles in the xy plane.
# ---------------------------------------------------------------------------------------------

_Shape = Union[BoxObstacle, CylinderObstacle, Target]


def _rect_axes(yaw: float) -> tuple[np.ndarray, np.ndarray]:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([c, s]), np.array([-s, c])


def _rect_rect_penetration(
    c1: Sequence[float], h1: Sequence[float], yaw1: float,
    c2: Sequence[float], h2: Sequence[float], yaw2: float,
) -> float:
    """Penetration depth of two oriented rectangles (centres, half sizes, yaws) by SAT; <= 0 if apart."""
    a1 = _rect_axes(yaw1)
    a2 = _rect_axes(yaw2)
    d = np.asarray(c2, dtype=float) - np.asarray(c1, dtype=float)
    depth = math.inf
    for axis in (*a1, *a2):
        r1 = h1[0] * abs(float(axis @ a1[0])) + h1[1] * abs(float(axis @ a1[1]))
        r2 = h2[0] * abs(float(axis @ a2[0])) + h2[1] * abs(float(axis @ a2[1]))
        depth = min(depth, r1 + r2 - abs(float(axis @ d)))
    return depth


def _rect_circle_penetration(
    c: Sequence[float], h: Sequence[float], yaw: float, p: Sequence[float], r: float
) -> float:
    """Penetration depth of an oriented rectangle and a circle; <= 0 if apart."""
    ax, ay = _rect_axes(yaw)
    d = np.asarray(p, dtype=float) - np.asarray(c, dtype=float)
    lx, ly = float(d @ ax), float(d @ ay)  # circle centre in the rectangle's frame
    qx = min(max(lx, -h[0]), h[0])
    qy = min(max(ly, -h[1]), h[1])
    dist = math.hypot(lx - qx, ly - qy)
    if dist > 0.0:
        return r - dist
    # Centre inside the rectangle: it must move to the nearest edge and then a radius further.
    return r + min(h[0] - abs(lx), h[1] - abs(ly))


def _as_primitive(shape: _Shape) -> tuple[str, tuple[float, float], Any, float]:
    if isinstance(shape, BoxObstacle) or (isinstance(shape, Target) and shape.shape == "box"):
        return "rect", shape.position, (0.5 * shape.size[0], 0.5 * shape.size[1]), shape.yaw
    if isinstance(shape, (CylinderObstacle, Target)):
        return "circle", shape.position, shape.radius, 0.0
    raise TypeError(f"not a scene shape: {type(shape).__name__}")


def penetration(a: _Shape, b: _Shape) -> float:
    """Exact 2-D penetration depth of two shapes' xy footprints (m): > 0 overlap, 0 touching, < 0 apart.

    For two circles and for a rectangle and a circle this is the signed gap negated; for two
    rectangles it is the minimum projection overlap over the four SAT axes (negative means some
    axis separates them; its magnitude is then a lower bound of the gap, not the gap itself).
    """
    ka, ca, ga, ya = _as_primitive(a)
    kb, cb, gb, yb = _as_primitive(b)
    if ka == "circle" and kb == "circle":
        return ga + gb - math.hypot(cb[0] - ca[0], cb[1] - ca[1])
    if ka == "rect" and kb == "rect":
        return _rect_rect_penetration(ca, ga, ya, cb, gb, yb)
    if ka == "rect":
        return _rect_circle_penetration(ca, ga, ya, cb, gb)
    return _rect_circle_penetration(cb, gb, yb, ca, ga)


def near_pairs(centers: np.ndarray, radii: np.ndarray, tol: float = OVERLAP_TOL) -> list[tuple[int, int]]:
    """Every pair (i, j), j < i, of circles (``centers`` (n, 2), ``radii`` (n,), m) that may overlap
    (centre distance < r_i + r_j + tol), sorted: the candidates of the pairwise overlap check, found in
    about n log(size range) steps instead of n^2 (a hierarchical grid: a circle is hashed at the level
    whose cell holds its diameter; each circle looks in the 3 x 3 cells around it at its level and
    every coarser one, which finds each pair once, from its smaller circle)."""
    n = len(radii)
    if n < 2:
        return []
    d = np.maximum(2.0 * np.asarray(radii, dtype=float) + tol, 1e-9)
    base = float(d.min())
    level = np.ceil(np.log2(d / base)).astype(int).clip(0)
    grids: dict[int, dict[tuple[int, int], list[int]]] = {}
    for i in range(n):
        size = base * 2.0 ** level[i]
        key = (int(math.floor(centers[i, 0] / size)), int(math.floor(centers[i, 1] / size)))
        grids.setdefault(int(level[i]), {}).setdefault(key, []).append(i)
    levels = sorted(grids)
    out = set()
    for i in range(n):
        for k in levels:
            if k < level[i]:
                continue
            size = base * 2.0 ** k
            cx, cy = int(math.floor(centers[i, 0] / size)), int(math.floor(centers[i, 1] / size))
            g = grids[k]
            for gx in (cx - 1, cx, cx + 1):
                for gy in (cy - 1, cy, cy + 1):
                    for j in g.get((gx, gy), ()):
                        if j == i:
                            continue
                        if math.hypot(*(centers[i] - centers[j])) < radii[i] + radii[j] + tol:
                            out.add((max(i, j), min(i, j)))
    return sorted(out)


def shapes_overlap(a: _Shape, b: _Shape, tol: float = OVERLAP_TOL) -> bool:
    """True if the xy footprints of two shapes (obstacles or the target) penetrate by more than tol (m)."""
    return penetration(a, b) > tol


# ---------------------------------------------------------------------------------------------
# The scene.
# ---------------------------------------------------------------------------------------------


#: The targets of the scene being validated (``target:`` a list), for :meth:`Scene._check_overlaps`:
#: set by :meth:`Scene._target_list` around the rest of the validation.
_PENDING_TARGETS: ContextVar[tuple | None] = ContextVar("_PENDING_TARGETS", default=None)


def _error(field: str, detail: str) -> PydanticCustomError:
    return PydanticCustomError("scene_overlap", "{field}: {detail}", {"field": field, "detail": detail})


def _validate_targets(raw: Sequence) -> tuple[Target, ...]:
    """Each entry of a ``target:`` list as a :class:`Target`; a bad one is one error naming
    ``target[i].field``."""
    if len(raw) == 0:
        raise _error("target", f"an empty list (give one target, or a list of 1 to {MAX_TARGETS})")
    if len(raw) > MAX_TARGETS:
        raise _error("target", f"at most {MAX_TARGETS} targets, got {len(raw)}")
    out = []
    for i, t in enumerate(raw):
        try:
            out.append(Target.model_validate(t))
        except ValidationError as exc:
            errors = exc.errors(include_url=False)
            field, message = describe_errors(errors, "invalid target", Target)
            raise _error(f"target[{i}]" + ("" if field == "<top level>" else f".{field}"), message) from None
    return tuple(out)


class Scene(BaseModel):
    """A complete scene: table, target cup, obstacles on the table, base grid and arm mount.

    ``target:`` may be a list of up to :data:`MAX_TARGETS` targets (a cup and a bottle, each with a
    ``weight``): then :attr:`target` is the first (the primary, on which the grid is centred unless
    ``grid.center`` says otherwise) and :attr:`targets` all of them; :meth:`for_target` gives the
    single-target scene of each, the others as obstacles.
    """

    model_config = _MODEL_CONFIG

    table: Table = Field(description="the table (m)")
    target: Target = Field(description="the cup to grasp (m); or a list of targets, the first the primary")
    obstacles: tuple[Obstacle, ...] = Field(default=(), description="obstacles standing on the table top (m, rad)")
    grid: Grid = Field(default_factory=Grid, description="candidate arm-base grid centred on the target (m)")
    arm: Arm = Field(default_factory=Arm, description="arm mount (m)")
    wheelchair: Wheelchair = Field(default_factory=Wheelchair, description="the wheelchair the arm is on (m)")
    room: Room | None = Field(default=None, description="the room's occupancy map (Nav2 format): `ers place` then "
                              "drives the wheelchair from wheelchair.start to the pose it chooses")

    #: every target when ``target:`` is a list of more than one (see :attr:`targets`); () otherwise
    _targets: tuple[Target, ...] = PrivateAttr(default=())

    @model_validator(mode="after")
    def _check_overlaps(self) -> "Scene":
        from .shapes import ShapeFileError

        h = self.table.height
        fp = self.table.footprint
        if self.base_height < h - SLAB_TOL and fp is None:
            raise PydanticCustomError("scene_overlap", "{field}: {detail}", {
                "field": "arm.base_height", "detail": f"the arm base is {h - self.base_height:.3g} m below the table top: "
                "give table.footprint (the table is then a slab the arm reaches over, docs/SCENES.md)"})
        if self.table_is_slab and self.base_height <= h - self.table.thickness - 2.0:
            raise PydanticCustomError("scene_overlap", "{field}: {detail}", {
                "field": "arm.base_height", "detail": f"the arm base is {h - self.base_height:.3g} m below the table top: "
                "no arm reaches 2 m up"})
        if self.room is not None and self.wheelchair.start is None:
            raise _error("wheelchair.start", "required with room (where the wheelchair stands: [x, y, yaw], m, m, rad)")
        pending = _PENDING_TARGETS.get()
        targets = pending if pending is not None and len(pending) > 1 else (self.target,)
        names = [f"target[{k}]" for k in range(len(targets))] if len(targets) > 1 else ["target"]
        if fp is not None:  # the cup must stand on the table
            c, s = math.cos(fp.yaw), math.sin(fp.yaw)
            for name, t in zip(names, targets):
                dx, dy = t.position[0] - fp.center[0], t.position[1] - fp.center[1]
                if abs(c * dx + s * dy) > fp.size[0] / 2 or abs(-s * dx + c * dy) > fp.size[1] / 2:
                    raise _error(f"{name}.position", "stands off the table (outside table.footprint)")
        for k, t in enumerate(targets):  # two targets must not overlap
            for j in range(k):
                if shapes_overlap(t, targets[j]):
                    raise _error(names[k], f"overlaps {names[j]}")
        what = names if len(targets) > 1 else ["the target"]
        # two primitives must not overlap (a modelling error; meshes and clouds may touch): the first
        # obstacle (in order) that overlaps an earlier one, and the first of those, as a pairwise check
        prim = [i for i, o in enumerate(self.obstacles) if isinstance(o, (BoxObstacle, CylinderObstacle))]
        first_overlap: dict[int, int] = {}
        if len(prim) > 1:
            centers = np.array([self.obstacles[i].position for i in prim], dtype=float)
            radii = np.array([self.obstacles[i].footprint_radius for i in prim])
            for a, b in near_pairs(centers, radii):
                i, j = prim[a], prim[b]
                if j < first_overlap.get(i, i) and shapes_overlap(self.obstacles[i], self.obstacles[j]):
                    first_overlap[i] = j
        for i, obstacle in enumerate(self.obstacles):
            try:
                mine = _primitives(obstacle, h)
            except ShapeFileError as exc:
                raise _file_error(f"obstacles[{i}].file", exc) from None
            for name, t in zip(what, targets):
                if isinstance(obstacle, PointsObstacle):
                    # the points themselves against the cup (a cluster's box may reach round it)
                    pts = obstacle.geometry(h).points
                    near = pts[t.contains_xy(pts[:, :2]) & (pts[:, 2] < h + t.height)]
                    if len(near):
                        raise _error(f"obstacles[{i}]", f"{len(near)} of its points are inside {name}")
                elif any(shapes_overlap(p, t) for p in mine):
                    raise _error(f"obstacles[{i}]", f"overlaps {name}")
            if i in first_overlap:
                raise PydanticCustomError(
                    "scene_overlap",
                    "{field}: {detail}",
                    {"field": f"obstacles[{i}]", "detail": f"overlaps obstacles[{first_overlap[i]}]"},
                )
        return self

    @field_validator("obstacles", mode="before")
    @classmethod
    def _not_too_many(cls, v: Any) -> Any:
        if isinstance(v, (list, tuple)) and len(v) > MAX_OBSTACLES:
            raise ValueError(f"at most {MAX_OBSTACLES:,} obstacles (got {len(v):,})")
        return v

    @model_validator(mode="wrap")
    @classmethod
    def _target_list(cls, data: Any, handler) -> "Scene":
        """``target:`` a list: each entry validated (errors name ``target[i]``), the first as
        :attr:`target`, all of them (when more than one) as :attr:`targets`."""
        if not (isinstance(data, dict) and isinstance(data.get("target"), (list, tuple))):
            return handler(data)
        targets = _validate_targets(data["target"])
        token = _PENDING_TARGETS.set(targets)
        try:
            scene = handler({**data, "target": targets[0]})
        finally:
            _PENDING_TARGETS.reset(token)
        if len(targets) > 1:
            scene._targets = targets
        return scene

    @property
    def targets(self) -> tuple[Target, ...]:
        """Every target, the primary (:attr:`target`) first: one element unless ``target:`` is a list."""
        return self._targets or (self.target,)

    @property
    def weights(self) -> np.ndarray:
        """The targets' weights (:attr:`Target.weight`), normalised to sum 1 (no unit)."""
        w = np.array([t.weight for t in self.targets], dtype=float)
        return w / w.sum()

    @property
    def grid_center(self) -> tuple[float, float]:
        """World xy of the grid's centre (m): ``grid.center``, else the (first) target's position."""
        c = self.grid.center if self.grid.center is not None else self.target.position
        return float(c[0]), float(c[1])

    def for_target(self, i: int, shared_grid: bool = True) -> "Scene":
        """The single-target scene of target ``i``: it the target, the other targets obstacles (their
        :meth:`Target.as_obstacle`, after this scene's obstacles, in order). With ``shared_grid`` its grid
        is this scene's cells in the world (``grid.center`` set when target ``i`` is not the grid's
        centre), so that every target's map is on the same cells; else centred on target ``i``.
        Itself when the scene has one target."""
        targets = self.targets
        if not 0 <= i < len(targets):
            raise IndexError(f"target {i}: the scene has {len(targets)} target(s)")
        if len(targets) == 1:
            return self
        t = targets[i]
        others = tuple(o.as_obstacle() for k, o in enumerate(targets) if k != i)
        centre = self.grid_center if shared_grid else t.position
        grid = self.grid.model_copy(update={"center": None if tuple(centre) == tuple(t.position) else centre})
        return type(self)(table=self.table, target=t, obstacles=(*self.obstacles, *others), grid=grid, arm=self.arm,
                          wheelchair=self.wheelchair, room=self.room)

    @property
    def primitive_obstacles(self) -> tuple[BoxObstacle | CylinderObstacle, ...]:
        """Every obstacle as boxes and cylinders (m, rad): itself for a box or cylinder, its bounding
        box for a mesh, a box per cluster for a point cloud. What Eq. 4, the plots and the wheelchair's
        footprint test read (:mod:`ease_of_reach.shapes`; the default estimate: :meth:`for_estimate`)."""
        return tuple(p for o in self.obstacles for p in _primitives(o, self.table.height))

    def for_estimate(self, towers: bool = True) -> "Scene":
        """This scene with its obstacles as boxes and cylinders (not re-validated): the scene the
        estimators read. A mesh is its hull's towers (:meth:`MeshObstacle.towers`), or with ``towers``
        False its bounding box (:attr:`primitive_obstacles`: what Eq. 4 reads, one Gaussian an obstacle
        as in the paper); a point cloud the shapes that hold the engine's voxels of it
        (:meth:`PointsObstacle.estimate_primitives`), or with ``towers`` False a box per cluster (Eq. 4's).
        Itself when every obstacle is already a box or a cylinder."""
        if all(isinstance(o, (BoxObstacle, CylinderObstacle)) for o in self.obstacles):
            return self
        h = self.table.height
        # Eq. 4 (``towers`` False) one Gaussian an obstacle: a cloud's box per cluster, a mesh's bounding box
        obstacles = tuple(p for o in self.obstacles
                          for p in (o.estimate_primitives(h, self.targets) if isinstance(o, PointsObstacle) and towers
                                    else o.towers() if isinstance(o, MeshObstacle) and towers
                                    else _primitives(o, h)))
        return self.model_copy(update={"obstacles": obstacles})

    def body_obstacles(self) -> tuple:
        """The obstacles the per-direction estimate's body check reads (:mod:`~ease_of_reach.blocking.body`):
        a mesh whose exact check is its convex hull (``collision: hull``) as itself, so that the body check
        tests its inflated hull as the exact engine does; every other obstacle as :meth:`for_estimate` reads
        it (a decomposed mesh its towers, a point cloud a box per cluster)."""
        return tuple(p for o in self.obstacles
                     for p in ((o,) if isinstance(o, MeshObstacle) and o.collision == "hull"
                               else o.towers() if isinstance(o, MeshObstacle)
                               else (o,) if isinstance(o, (BoxObstacle, CylinderObstacle))
                               else o.estimate_primitives(self.table.height, self.targets)))

    @property
    def table_is_slab(self) -> bool:
        """Whether the table is a slab (footprint x thickness) rather than an infinite plane: the arm base
        is more than :data:`SLAB_TOL` below the table top (and the footprint, then required, is given)."""
        return self.table.footprint is not None and self.base_height < self.table.height - SLAB_TOL

    def base_under_table(self, xy: np.ndarray) -> np.ndarray:
        """(n,) which arm-base positions ``xy`` (n, 2), world, m, stand inside the table's footprint while
        the table is a slab: no base there (the wheelchair stays outside the table); all False otherwise."""
        p = np.asarray(xy, dtype=float).reshape(-1, 2)
        if not self.table_is_slab:
            return np.zeros(len(p), dtype=bool)
        fp = self.table.footprint
        c, s = math.cos(fp.yaw), math.sin(fp.yaw)
        d = p - np.asarray(fp.center, dtype=float)
        u, v = c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]
        return (np.abs(u) < fp.size[0] / 2) & (np.abs(v) < fp.size[1] / 2)

    @property
    def base_height(self) -> float:
        """Height of the arm base above the floor (m): arm.base_height if set, else the table height."""
        return self.arm.base_height if self.arm.base_height is not None else self.table.height

    def with_obstacles(self, obstacles: Iterable[Obstacle | dict]) -> "Scene":
        """A validated copy of this scene with the given obstacles instead of its own."""
        return type(self)(
            table=self.table, target=list(self.targets) if self._targets else self.target, obstacles=tuple(obstacles),
            grid=self.grid, arm=self.arm, wheelchair=self.wheelchair, room=self.room,
        )

    def with_arm(self, name_or_path: str | os.PathLike[str] | None) -> "Scene":
        """A validated copy of this scene with another arm (``arm.name``: a shipped arm's name or an arm
        file, made absolute); None keeps this scene's."""
        if name_or_path is None:
            return self
        from .arm.catalog import is_arm_name

        text = os.fspath(name_or_path)
        name = text if is_arm_name(text) else os.fspath(Path(text).resolve())
        return scene_from_dict({**self.to_dict(), "arm": {**self.arm.model_dump(mode="json"), "name": name}},
                               source="--arm")

    def file_hashes(self) -> dict[str, str]:
        """The SHA-256 of every mesh and point file the obstacles read, by path: what a cached map of
        this scene must match besides its fields (the same path may hold a new scan)."""
        from .shapes import file_sha256

        return {o.file: file_sha256(o.file) for o in self.obstacles if o.shape in ("mesh", "points")}

    def empty(self) -> "Scene":
        """A copy of this scene with no obstacles."""
        return self.with_obstacles(())

    def grid_xy(self) -> tuple[np.ndarray, np.ndarray]:
        """Cell-centre coordinates (x, y) of the base grid in the world frame (m), centred on the target
        (the first one) or ``grid.center`` (:attr:`grid_center`)."""
        n, spacing = self.grid.cells, self.grid.spacing
        offsets = (np.arange(n, dtype=float) - (n - 1) / 2.0) * spacing
        cx, cy = self.grid_center
        return cx + offsets, cy + offsets

    def to_dict(self) -> dict[str, Any]:
        """Plain dict (lists, floats, ints, None) that round-trips through :func:`scene_from_dict`; the
        target without its unset fields (a cup's entry names no shape), so that an optional field left
        unset does not change the dict."""
        d = self.model_dump(mode="json")
        d["target"] = self.target.model_dump(mode="json", exclude_defaults=True)
        if self._targets:  # several: the list, the primary first
            d["target"] = [t.model_dump(mode="json", exclude_defaults=True) for t in self._targets]
        if d["grid"].get("center") is None:
            d["grid"].pop("center", None)  # a grid on the target: no ``center`` entry
        if d.get("room") is None:
            d.pop("room", None)  # no room: no ``room`` entry
        if d["wheelchair"].get("start") is None:
            d["wheelchair"].pop("start", None)
        return d


# ---------------------------------------------------------------------------------------------
# Loading and saving, with one-line error messages.
# ---------------------------------------------------------------------------------------------


def scene_from_dict(data: Any, source: str = "<scene>") -> Scene:
    """Validate a plain dict into a :class:`Scene`; raise :class:`SceneError` naming source and field."""
    if not isinstance(data, dict):
        raise data_error(source, "<top level>", f"must be a mapping (got {type_name(data)})")
    try:
        return Scene.model_validate(data)
    except ValidationError as exc:
        errors = exc.errors(include_url=False)
        field, message = describe_errors(errors, "invalid scene", Scene)
        raise data_error(source, field, message) from None


def load_scene(path: str | os.PathLike[str]) -> Scene:
    """Read and validate a scene from a .yaml/.yml/.json file (other suffixes are parsed as YAML).

    An arm file named by a relative path (``arm.name``) is found from the scene file's folder.
    """
    from .arm.catalog import is_arm_name

    data = read_data_file(path)
    data = _resolve_obstacle_files(data, Path(path).parent)
    data = _resolve_room_file(data, Path(path).parent)
    arm = data.get("arm") if isinstance(data, dict) else None
    name = arm.get("name") if isinstance(arm, dict) else None
    if isinstance(name, str) and name and not is_arm_name(name) and not os.path.isabs(name):
        data = {**data, "arm": {**arm, "name": os.fspath((Path(path).parent / name).resolve())}}
    return scene_from_dict(data, source=os.fspath(path))


def _resolve_obstacle_files(data: Any, folder: Path) -> Any:
    """``data`` with every obstacle's relative ``file`` made absolute from the scene file's ``folder``."""
    if not isinstance(data, dict) or not isinstance(data.get("obstacles"), list):
        return data
    obstacles = []
    for o in data["obstacles"]:
        f = o.get("file") if isinstance(o, dict) else None
        if isinstance(f, str) and f and not os.path.isabs(f):
            o = {**o, "file": os.fspath((folder / f).resolve())}
        obstacles.append(o)
    return {**data, "obstacles": obstacles}


def _resolve_room_file(data: Any, folder: Path) -> Any:
    """``data`` with a relative ``room.map`` made absolute from the scene file's ``folder``."""
    room = data.get("room") if isinstance(data, dict) else None
    f = room.get("map") if isinstance(room, dict) else None
    if isinstance(f, str) and f and not os.path.isabs(f):
        data = {**data, "room": {**room, "map": os.fspath((folder / f).resolve())}}
    return data


def save_scene(scene: Scene, path: str | os.PathLike[str]) -> None:
    """Write a scene atomically (:func:`ease_of_reach.fileio.atomic_write_text`) as JSON (.json suffix) or YAML (anything else)."""
    p = Path(path)
    data = scene.to_dict()
    if p.suffix.lower() == ".json":
        text = json.dumps(data, indent=2) + "\n"
    else:
        text = yaml.safe_dump(data, sort_keys=False, default_flow_style=None)
    try:
        atomic_write_text(p, text, fsync=True)
    except OSError as exc:
        raise data_error(os.fspath(p), "cannot write file", exc.strerror or str(exc)) from None


def default_scene_path() -> Path:
    """Path of the embedded default scene, ``ease_of_reach/data/scenes/default.yaml``."""
    return Path(str(resources.files("ease_of_reach").joinpath("data", "scenes", "default.yaml")))


def load_default_scene() -> Scene:
    """Load the embedded default scene."""
    return load_scene(default_scene_path())
