"""The arm files: which arm a name or path stands for, the file format (:class:`ArmSpec`), and an arm's
identity (name, URDF hash). No robotics library is imported here, so a scene's ``arm.name`` is
validated, and an estimate checks that its model was learned for the scene's arm, without pinocchio.
The models built from an arm file are in :mod:`ease_of_reach.arm.model`. Lengths are metres, angles
radians.
"""

from __future__ import annotations

import functools
import glob
import hashlib
import math
import os
import re
import sys
from importlib.resources import files
from pathlib import Path
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from ..errors import ErsError
from ..memo import cached

#: A ``continuous`` joint's type attribute, whatever the attribute order or quotes.
_CONTINUOUS = re.compile(r"""(<joint\b[^>]*?\btype\s*=\s*)(["'])continuous\2""")

#: Appended to the name of a joint that has a link's name, in the URDF pinocchio reads
#: (:attr:`ArmDescription.urdf_joint_names`).
JOINT_SUFFIX = "__joint"

#: The arm used when a scene names none.
DEFAULT_ARM = "jaco"


def shipped_arms_dir() -> Path:
    """The folder of the arm files shipped with the package."""
    return Path(str(files("ease_of_reach") / "data" / "arms"))


def shipped_arm_names() -> list[str]:
    """Names of the shipped arms (``data/arms/*.yaml``), sorted."""
    return sorted(p.stem for p in shipped_arms_dir().glob("*.yaml"))


def is_arm_name(text: str) -> bool:
    """Whether ``text`` is written as a name (letters, digits, ``_.-``, no file suffix), not a path."""
    return bool(re.fullmatch(r"[A-Za-z0-9_.-]+", text)) and not text.endswith((".yaml", ".yml", ".json"))


#: Where ``urdf: example-robot-data:<path>`` points: the package's ``share/example-robot-data``.
ROBOT_DATA = "example-robot-data"

_Axis = Literal["+x", "-x", "+y", "-y", "+z", "-z"]
_Real = Annotated[float, Field(strict=True, allow_inf_nan=False)]
_CONFIG = ConfigDict(extra="forbid", frozen=True)


class Tcp(BaseModel):
    """The grasp frame: a URDF frame, an offset in it (m) and which of its axes approach and close."""

    model_config = _CONFIG

    frame: str = Field(min_length=1, description="a frame of the URDF (link or joint name)")
    xyz: tuple[_Real, _Real, _Real] = Field(default=(0.0, 0.0, 0.0), description="offset in that frame (m)")
    approach_axis: _Axis = Field(default="+x", description="the frame axis the hand moves along into the target")
    closing_axis: _Axis = Field(default="+y", description="the frame axis along which the fingers close")
    opening: _Real | None = Field(default=None, gt=0, description="the gap between the open fingers along the "
                                  "closing axis (m): the widest target the hand fits round; default: read from the "
                                  "hand's hulls (ease_of_reach.arm.opening)")

    @model_validator(mode="after")
    def _perpendicular(self) -> "Tcp":
        if self.approach_axis[1] == self.closing_axis[1]:
            raise ValueError("approach_axis and closing_axis must be different axes")
        return self


class Home(BaseModel):
    """The home configuration rule: the IK reference and the branch preference (rad)."""

    model_config = _CONFIG

    q: tuple[_Real, ...] = Field(description="reference configuration (rad, one per joint): wrapping joints "
                                             "take the value nearest it")
    prefer_q: tuple[_Real, ...] | None = Field(default=None, description="of the home pose's IK branches, "
                                               "the one nearest this (rad; default q) is taken")
    prefer_weights: tuple[_Real, ...] | None = Field(default=None, description="weights of |q - prefer_q| "
                                                     "per joint (default 1 each)")
    ee_xyz: tuple[_Real, _Real, _Real] | None = Field(default=None, description="the home pose's hand position "
                                                      "in the base frame turned toward the target (m; default: "
                                                      "the engine's home_ee_xyz)")
    ee_roll: _Real = Field(default=0.0, description="the home pose's hand points down; its roll about the "
                                                    "vertical from the fingers closing along the base's y (rad)")


#: Version of the numerical IK's search (:mod:`~ease_of_reach.arm.numeric_ik`), part of the identity of
#: an arm whose file says ``ik: numeric``: a map cached with another version is computed again. (An
#: ``auto`` arm that falls back to it keeps its key: the fallback is known only once the arm is loaded.)
NUMERIC_IK_VERSION = 2


class IkSpec(BaseModel):
    """Which IK the arm uses (``ik: numeric`` is short for ``ik: {solver: numeric}``) and the numerical
    IK's settings (:class:`~ease_of_reach.arm.numeric_ik.NumericIK`)."""

    model_config = _CONFIG

    solver: Literal["auto", "analytical", "numeric"] = Field(
        default="auto", description="analytical: EAIK's closed form; numeric: multi-start damped least squares on "
        "every joint; auto: analytical where EAIK has a decomposition, else numeric (a 7-DOF arm with nothing "
        "locked, or a 6-joint one EAIK cannot split)")
    restarts: int = Field(default=64, ge=1, le=1000, strict=True,
                          description="the numerical IK's random starts a pose, besides the home reference")
    seed: int = Field(default=0, ge=0, strict=True, description="the numerical IK's seed of those starts")
    branches: int = Field(default=16, ge=1, le=64, strict=True,
                          description="the most distinct solutions the numerical IK returns a pose")

    @model_validator(mode="before")
    @classmethod
    def _short(cls, data):
        return {"solver": data} if isinstance(data, str) else data


#: The default sweep step and bisection tolerance (rad) of a searched redundant joint (:class:`Redundancy`;
#: docs/MODEL.md, "The Panda's joint 7", measures them).
REDUNDANCY_STEP = 0.2
REDUNDANCY_REFINE = 0.0125


class Redundancy(BaseModel):
    """The search over a 7-DOF arm's redundant joint (:class:`ease_of_reach.arm.ik.Redundancy`): swept
    over its limits at most ``step`` rad apart and at the values of ``include``, bisected down to
    ``refine`` rad where the solution set changes between two sweep values."""

    model_config = _CONFIG

    joint: str = Field(min_length=1, description="the joint searched (one of joints, not locked)")
    step: _Real = Field(default=REDUNDANCY_STEP, gt=0, description="largest spacing of the sweep over its "
                        "limits (rad)")
    refine: _Real = Field(default=REDUNDANCY_REFINE, gt=0, description="the bisection stops at intervals "
                          "this narrow (rad); at most step")
    include: tuple[_Real, ...] = Field(default=(), description="values (rad) the sweep always includes, "
                                       "within the joint's limits: e.g. those an older arm file locked, so "
                                       "that the search finds every grasp they found")


class ArmSpec(BaseModel):
    """An arm description file."""

    model_config = _CONFIG

    name: str = Field(min_length=1, pattern=r"^[A-Za-z0-9_.-]+$", description="short name (file names, keys)")
    description: str = ""
    urdf: str = Field(min_length=1, description="'example-robot-data:<path>' or a file path (relative to the "
                                                "arm file)")
    package_dirs: tuple[str, ...] = Field(default=(), description="folders the URDF's package:// meshes are "
                                                                  "found under (relative to the arm file)")
    joints: tuple[str, ...] = Field(min_length=1, description="the actuated joints, in configuration order")
    fixed_joints: dict[str, _Real] = Field(default_factory=dict, description="other movable joints (fingers) "
                                           "held at these values (rad or m); unnamed ones at 0")
    locked: dict[str, tuple[_Real, ...]] = Field(default_factory=dict, description="joints the IK holds at "
                                                 "each of these values (a 7-DOF arm: one joint, 6 left)")
    redundancy: Redundancy | None = Field(default=None, description="the joint a 7-DOF arm's IK searches "
                                          "instead of locking it (joint, step, refine, include)")
    tcp: Tcp
    home: Home
    ik: IkSpec = Field(default_factory=IkSpec, description="which IK (auto, analytical, numeric) and the "
                       "numerical IK's settings")

    @model_validator(mode="after")
    def _consistent(self) -> "ArmSpec":
        n = len(self.joints)
        if len(set(self.joints)) != n:
            raise ValueError("joints: a joint is named twice")
        for field in ("q", "prefer_q", "prefer_weights"):
            v = getattr(self.home, field)
            if v is not None and len(v) != n:
                raise ValueError(f"home.{field}: {len(v)} values for {n} joints")
        for j, values in self.locked.items():
            if j not in self.joints:
                raise ValueError(f"locked.{j}: not one of joints")
            if not values:
                raise ValueError(f"locked.{j}: at least one value")
        if self.locked and self.ik.solver == "numeric":
            raise ValueError("locked: the numerical IK (ik: numeric) solves every joint; remove locked")
        for j in self.fixed_joints:
            if j in self.joints:
                raise ValueError(f"fixed_joints.{j}: is one of joints (actuated)")
        r = self.redundancy
        if r is not None:
            if r.joint not in self.joints:
                raise ValueError(f"redundancy.joint: {r.joint!r} is not one of joints")
            if r.joint in self.locked:
                raise ValueError(f"redundancy.joint: {r.joint!r} is also locked (search it or lock it)")
            if r.refine > r.step:
                raise ValueError(f"redundancy.refine: {r.refine} rad is more than redundancy.step ({r.step} rad)")
            if self.ik.solver == "numeric":
                raise ValueError("redundancy: the numerical IK (ik: numeric) solves every joint; remove redundancy")
        return self


def robot_data_share() -> Path:
    """The ``share`` folder that holds ``example-robot-data`` (env ``ERS_ROBOT_DATA`` overrides it)."""
    env = os.environ.get("ERS_ROBOT_DATA")
    candidates = [Path(env)] if env else []
    for base in {sys.prefix, *sys.path}:
        candidates += [Path(p) for p in glob.glob(os.path.join(base, "cmeel.prefix", "share"))]
        candidates += [Path(p) for p in glob.glob(os.path.join(base, "lib", "python*", "site-packages", "cmeel.prefix", "share"))]
    for share in candidates:
        if (share / ROBOT_DATA / "robots").is_dir():
            return share
    raise ErsError(f"{ROBOT_DATA}: not found; install the package (pip install example-robot-data) or set ERS_ROBOT_DATA")


#: The environment variable that carries :func:`read_arm_files` to ``spawn`` worker processes (JSON
#: ``{name: absolute path}``).
ARM_FILES_ENV = "ERS_ARM_FILES"


def read_arm_files() -> dict[str, str]:
    """The arm files (not shipped) this process has read, by their ``name``: ``{name: absolute path}``,
    the last one read for each name. A model records its arm by name and URDF hash, not by path; this
    is how the name of an arm given as a file (``--arm FILE``, ``arm: {name: FILE}``) is found again,
    also in the worker processes started after the file was read (they inherit the environment)."""
    import json

    try:
        d = json.loads(os.environ.get(ARM_FILES_ENV) or "{}")
    except ValueError:
        return {}
    return {k: v for k, v in d.items() if isinstance(k, str) and isinstance(v, str)} if isinstance(d, dict) else {}


def _remember_arm_file(name: str, path: Path) -> None:
    import json

    d = read_arm_files()
    if d.get(name) != os.fspath(path):
        d[name] = os.fspath(path)
        os.environ[ARM_FILES_ENV] = json.dumps(d, sort_keys=True)


def arm_file(name_or_path: str | os.PathLike | None) -> Path:
    """The arm file a name or path stands for; None is :data:`DEFAULT_ARM`. A name is a shipped arm's
    or the ``name`` of an arm file this process has read (:func:`read_arm_files`)."""
    text = os.fspath(name_or_path) if name_or_path is not None else DEFAULT_ARM
    if is_arm_name(text):
        shipped = shipped_arms_dir() / f"{text}.yaml"
        if shipped.is_file():
            return shipped
        known = read_arm_files().get(text)
        if known is not None and Path(known).is_file():
            return Path(known)
        raise ErsError(f"arm: {text!r}: no such shipped arm (known: {', '.join(shipped_arm_names())}); "
                       f"for your own arm give its arm file's path (e.g. --arm {text}.yaml, or "
                       f"arm: {{name: {text}.yaml}} in the scene, relative to the scene file)")
    path = Path(text)
    if not path.is_file():
        why = "not a regular file" if path.exists() else "No such file"
        raise ErsError(f"{path}: cannot read file: {why} (an arm file)")
    return path


def read_arm_spec(path: Path) -> ArmSpec:
    """Read and validate an arm file; a bad field is one :class:`ErsError` line naming file and field."""
    from ..datafile import describe_errors, read_data_file

    data = read_data_file(path)
    if not isinstance(data, dict):
        raise ErsError(f"{path}: <top level>: must be a mapping")
    try:
        return ArmSpec.model_validate(data)
    except ValidationError as exc:
        errors = exc.errors(include_url=False)
        field, message = describe_errors(errors, "invalid arm file", ArmSpec)
        if field == "<top level>" and ": " in message:  # a cross-field check names its own field
            field, message = message.split(": ", 1)
        raise ErsError(f"{path}: {field}: {message}") from None


class ArmDescription:
    """An arm file, read and resolved: its spec, its URDF and their identity (no robotics library needed)."""

    def __init__(self, spec: ArmSpec, source: Path):
        """``spec``: the validated file; ``source``: its path (relative paths in it are from its folder)."""
        self.spec = spec
        self.source = source
        self.name = spec.name

    # -- files -----------------------------------------------------------------------------------
    def _fail(self, field: str, message: str) -> ErsError:
        return ErsError(f"{self.source}: {field}: {message}")

    @functools.cached_property
    def urdf_path(self) -> Path:
        """The URDF file."""
        u = self.spec.urdf
        if u.startswith(ROBOT_DATA + ":"):
            root = robot_data_share() / ROBOT_DATA
            p = root / u.split(":", 1)[1]
            if not p.resolve().is_relative_to(root.resolve()):
                raise self._fail("urdf", f"{u}: resolves outside {ROBOT_DATA} ({p.resolve()})")
        else:
            p = Path(u) if Path(u).is_absolute() else self.source.parent / u
        if not p.is_file():
            raise self._fail("urdf", f"{p}: {'not a regular file' if p.exists() else 'no such file'}")
        return p

    @functools.cached_property
    def package_dirs(self) -> list[str]:
        """Folders the URDF's ``package://`` mesh paths are resolved under."""
        dirs = [str(robot_data_share())] if self.spec.urdf.startswith(ROBOT_DATA + ":") else []
        dirs += [str(Path(d) if Path(d).is_absolute() else self.source.parent / d) for d in self.spec.package_dirs]
        return dirs + [str(self.urdf_path.parent)]

    @functools.cached_property
    def continuous_joints(self) -> tuple[str, ...]:
        """Names of the URDF's ``continuous`` joints."""
        return tuple(j.get("name", "") for j in self._urdf_tree.getroot().iter("joint") if j.get("type") == "continuous")

    @functools.cached_property
    def _urdf_tree(self):
        import xml.etree.ElementTree as ET

        try:
            return ET.ElementTree(ET.fromstring(self.urdf_path.read_text()))
        except ET.ParseError as e:
            raise self._fail("urdf", f"{self.urdf_path}: not valid XML: {e}") from None

    @functools.cached_property
    def urdf_joint_names(self) -> dict[str, str]:
        """``{name in the arm file: name in urdf_text}`` of the joints renamed because a link
        has their name (the SO-100's link and joint ``gripper``): pinocchio cannot reduce a model where
        two frames share a name. Empty for most URDFs (then the text keeps its names)."""
        root = self._urdf_tree.getroot()
        links = {lk.get("name") for lk in root.findall("link")}
        joints = {j.get("name") for j in root.findall("joint")}
        out = {}
        for name in sorted(n for n in joints if n in links):
            new = f"{name}{JOINT_SUFFIX}"
            while new in links or new in joints:
                new += "_"
            out[name] = new
        return out

    def urdf_joint(self, name: str) -> str:
        """The name a joint of the arm file has in :attr:`urdf_text` (:attr:`urdf_joint_names`)."""
        return self.urdf_joint_names.get(name, name)

    def file_joint(self, name: str) -> str:
        """The inverse of :meth:`urdf_joint`: a joint of :attr:`urdf_text` by its URDF file's name."""
        back = {v: k for k, v in self.urdf_joint_names.items()}
        return back.get(name, name)

    @functools.cached_property
    def urdf_text(self) -> str:
        """The URDF with continuous joints rewritten as revolute: their URDF limits kept, ±2π rad where
        it gives none; joints that share a link's name renamed (:attr:`urdf_joint_names`). In either of
        these last two cases the file is rewritten by the XML library."""
        import xml.etree.ElementTree as ET

        raw = self.urdf_path.read_text()
        missing = [j for j in self._urdf_tree.getroot().iter("joint") if j.get("type") == "continuous"
                   and (j.find("limit") is None or j.find("limit").get("lower") is None
                        or j.find("limit").get("upper") is None)]
        renamed = self.urdf_joint_names
        if not missing and not renamed:  # the text as it is, joint types swapped (the shipped models' urdf_sha256)
            return _CONTINUOUS.sub(r"\1\2revolute\2", raw)
        root = ET.fromstring(raw)
        for j in root.findall("joint"):
            if j.get("name") in renamed:
                j.set("name", renamed[j.get("name")])
            for m in j.findall("mimic"):
                if m.get("joint") in renamed:
                    m.set("joint", renamed[m.get("joint")])
        for j in root.iter("joint"):
            if j.get("type") != "continuous":
                continue
            j.set("type", "revolute")
            lim = j.find("limit")
            if lim is None:
                lim = ET.SubElement(j, "limit", {"effort": "0", "velocity": "0"})
            lim.set("lower", lim.get("lower", repr(-2 * math.pi)))
            lim.set("upper", lim.get("upper", repr(2 * math.pi)))
        return ET.tostring(root, encoding="unicode")

    @functools.cached_property
    def urdf_sha256(self) -> str:
        """Hash of the URDF as loaded (what maps and models computed for this arm depend on)."""
        return hashlib.sha256(self.urdf_text.encode()).hexdigest()

    @functools.cached_property
    def identity_sha256(self) -> str:
        """A hash of :meth:`identity` (a model records it: the arm file's grasp frame, home and held
        joints shape what the model learned, not only the URDF)."""
        import json

        return hashlib.sha256(json.dumps(self.identity(), sort_keys=True).encode()).hexdigest()

    @property
    def dof(self) -> int:
        """Number of actuated joints (the length of a configuration)."""
        return len(self.spec.joints)

    def identity(self) -> dict:
        """What a map or model of this arm depends on, for cache keys: its name, URDF and the fields of
        its file that differ from their defaults (so that an optional field at its default leaves the keys alone)."""
        spec = self.spec.model_dump(mode="json", exclude={"description"}, exclude_defaults=True)
        r = self.spec.redundancy
        if r is not None:  # the search's step and refine, also where they are the defaults; include if any
            spec["redundancy"] = r.model_dump(mode="json", exclude=None if r.include else {"include"})
        out = {"name": self.name, "urdf_sha256": self.urdf_sha256, "spec": spec}
        if self.spec.ik.solver == "numeric":  # what the numerical IK finds changes with its code
            out["numeric_ik"] = NUMERIC_IK_VERSION
        return out


@cached("arm.catalog._description_at", 16, "an arm file, read and validated, per resolved path")
def _description_at(path: str) -> ArmDescription:
    spec = read_arm_spec(Path(path))
    if Path(path).parent != shipped_arms_dir().resolve():
        if (shipped_arms_dir() / f"{spec.name}.yaml").is_file():
            raise ErsError(f"{path}: name: {spec.name!r} is a shipped arm's name; give your arm another name "
                           "(models and cached maps know an arm by its name and URDF hash)")
        _remember_arm_file(spec.name, Path(path))
    return ArmDescription(spec, Path(path))


@cached("arm.catalog.describe_arm", 32, "an arm file, read and validated, per name or path")
def describe_arm(name_or_path: str | os.PathLike | None = None) -> ArmDescription:
    """The arm file a shipped name or path stands for (None: the default), read and validated; one
    object per file and process (files are read once: a process sees an arm file as it first was)."""
    return _description_at(os.fspath(arm_file(name_or_path).resolve()))
