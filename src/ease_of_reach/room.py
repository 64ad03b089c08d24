"""The room the wheelchair drives in: a ROS map_server / Nav2 occupancy map, and the drive search from the
wheelchair's start pose to a parking pose.

**The map.** ``room: {map: room.yaml}`` names the map's YAML (``image``, ``resolution``, ``origin``,
``negate``, ``occupied_thresh``, ``free_thresh``, optional ``mode``: Nav2's fields and meanings), the image
(PGM P5/P2, read here with NumPy, or PNG, read with Pillow) relative to the YAML. A pixel's occupancy
``p`` is ``(255 - v) / 255`` (``negate: 0``) or ``v / 255`` (``negate: 1``) in the ``trinary`` and ``scale``
modes, ``v / 100`` in ``raw`` mode (above 100 unknown); a fully transparent PNG pixel is unknown. A cell is
free only when ``p < free_thresh``: occupied (``p > occupied_thresh``), unknown and in-between cells all
count as occupied, and so does everything outside the image. The image's first row is the map's top
(largest y), the origin is its lower-left corner's pose in the world frame (x, y m, yaw rad), as in Nav2.

**The wheelchair** drives like a differential-drive base: it turns on the spot and drives forward or
backward along its heading, never sideways. Its footprint (the scene's rectangle, grown by the placement's
clearance) is free at a pose when it overlaps no occupied cell of the map (a cell is a closed square; only
touching is allowed) and, exactly, neither the table's footprint nor an obstacle
(the caller's test, :func:`ease_of_reach.placement.pose_is_free`, passed in: this module imports
nothing of the placement).

**The drive search** (:class:`DriveSpace`), once per placement from the start pose, then one exact path:

1. A lattice over (x, y, yaw): cells of :data:`LATTICE_STEP` m in the map's frame (a lattice cell
   occupied when any map cell under it is), :data:`YAWS` headings.
2. Moves: turn on the spot by one heading step (5°), or drive one cell forward or backward along the
   heading, at the eight headings that point at a neighbouring cell (0°, 45°, ...): every lattice path
   is one the chair can drive. A turn is free when the footprint is free at every ``CHECK_TURN`` or
   finer step of it, a drive when the footprint lengthened by the step and centred half-way is (it
   holds every pose of the drive): against the map, one FFT correlation per heading and per driving
   direction of the occupancy with the rasterised footprints. Against the table and the obstacles,
   the exact rectangle test at the lattice poses near them, for the footprint grown by a further
   margin ``delta`` (half a diagonal cell, or the corners' travel over half a heading step, whichever
   is larger), which makes every pose between two such lattice poses free of them too. The cost is
   the distance driven plus :data:`TURN_COST` m per radian turned. Dijkstra (SciPy's csgraph) from the
   start over the eight driving headings, a 45° turn between two of them at a cell allowed when each
   of its 5° turns is.
3. The ends: the start (any pose) and a parking pose (the placement's poses, at headings of the lattice)
   are joined to lattice poses nearby by a drive along the pose's heading (:data:`JOIN_LEGS`, or none),
   a turn, a straight drive and a turn, checked exactly at steps of at most :data:`CHECK_STEP` m and
   :data:`CHECK_TURN` rad.

The path (:meth:`DriveSpace.path`) is the start's join, the lattice path and the goal's join, as poses at
most :data:`PATH_STEP` m and :data:`PATH_TURN` rad apart, every segment a turn on the spot or a straight
drive along the heading; it is checked once more, whole, at the exact test's steps before it is returned.
The lattice's cells, its eight driving directions and the margin near the table can call a pose
unreachable that a finer search would reach (a doorway where the footprint fits only off the cells'
centres, a spot the chair leaves only by shuffling, a parking spot that needs a sideways shuffle):
never the other way round.

Lengths are metres, angles radians; the map's frame is its origin's (x along its image's rows).
"""

from __future__ import annotations

import functools
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import ErsError
from .memo import cached

__all__ = ["RoomMap", "DriveSpace", "load_room_map", "interpolate_path", "footprint_hits_cells",
           "free_room_map", "LATTICE_STEP", "YAWS", "TURN_COST"]

#: The lattice's cell (m).
LATTICE_STEP = 0.05
#: Headings of the lattice (5° apart); the placement's headings (24) are among them.
YAWS = 72
#: What a turn on the spot costs in the search, metres of driving per radian (a half turn ≈ 0.94 m).
TURN_COST = 0.3
#: The exact footprint test's steps along a path: at most 2 cm and 2°.
CHECK_STEP = 0.02
CHECK_TURN = math.radians(2.0)
#: The path's poses are at most this far apart (5 cm, 5°).
PATH_STEP = 0.05
PATH_TURN = math.radians(5.0)
#: How far (cells) from a start or parking pose the lattice poses it may be joined to lie.
CONNECT_CELLS = 4
#: The start is joined to the lattice by its this many cheapest joins that pass the exact check.
START_JOINS = 24
#: At most this many joins of a parking pose are checked, the cheapest first.
MAX_JOINS = 64
#: A join may also drive this far (m) along the pose's heading, forward or backward, before it turns.
JOIN_LEGS = (0.1, 0.2, 0.3, 0.45)
#: The lattice cells within this many of a pose may start one of its joins (the window of
#: :meth:`DriveSpace.approx_cost`, a lower bound of the join's cost).
JOIN_REACH = max(CONNECT_CELLS, int(math.ceil(max(JOIN_LEGS) / LATTICE_STEP)) + 3)
#: A free floor around the scene when ``wheelchair.start`` is given without a room map: this far (m)
#: beyond the start and the placement's search radius.
FREE_FLOOR_MARGIN = 1.5


class RoomMapError(ErsError):
    """A room map (YAML or image) that cannot be read; one line naming the file and the field."""


def wrap(a):
    """Angles wrapped to [-π, π) (rad)."""
    return (np.asarray(a, dtype=float) + np.pi) % (2 * np.pi) - np.pi


@dataclass(frozen=True)
class RoomMap:
    """An occupancy grid: ``occupied`` (ny, nx) bool, row 0 at the map's lowest y; cell (i, j) covers
    map-frame x in [j r, (j + 1) r), y in [i r, (i + 1) r), r = ``resolution`` m; the map frame is
    ``origin`` (x, y, yaw: m, m, rad) in the world. ``source``: the YAML's path (messages)."""

    occupied: np.ndarray
    resolution: float
    origin: tuple[float, float, float]
    source: str = "<room>"

    @property
    def shape(self) -> tuple[int, int]:
        return self.occupied.shape

    def to_map(self, x, y, yaw=None):
        """World (x, y[, yaw]) to the map frame (arrays, m and rad)."""
        ox, oy, oth = self.origin
        c, s = math.cos(oth), math.sin(oth)
        dx, dy = np.asarray(x, float) - ox, np.asarray(y, float) - oy
        mx, my = c * dx + s * dy, -s * dx + c * dy
        return (mx, my) if yaw is None else (mx, my, np.asarray(yaw, float) - oth)

    def to_world(self, mx, my, myaw=None):
        """Map frame (x, y[, yaw]) to the world (arrays, m and rad)."""
        ox, oy, oth = self.origin
        c, s = math.cos(oth), math.sin(oth)
        mx, my = np.asarray(mx, float), np.asarray(my, float)
        x, y = ox + c * mx - s * my, oy + s * mx + c * my
        return (x, y) if myaw is None else (x, y, wrap(np.asarray(myaw, float) + oth))

    def extent_world(self) -> np.ndarray:
        """The map's four corners in the world (4, 2), m."""
        h, w = self.shape
        r = self.resolution
        mx, my = np.array([0, w * r, w * r, 0]), np.array([0, 0, h * r, h * r])
        return np.stack(self.to_world(mx, my), -1)


# ------------------------------------------------------------------------------------------------
# Reading the map
# ------------------------------------------------------------------------------------------------

def _read_pgm(path: Path) -> np.ndarray:
    """A PGM image (P5 binary or P2 text, 8 or 16 bit) as (h, w) float in [0, 255]."""
    data = path.read_bytes()
    magic = data[:2]
    if magic not in (b"P5", b"P2"):
        raise ValueError("not a PGM file (no P5/P2 header)")
    # header: magic, width, height, maxval, separated by whitespace, '#' comments to the end of a line
    fields: list[int] = []
    pos = 2
    while len(fields) < 3:
        while pos < len(data) and data[pos:pos + 1].isspace():
            pos += 1
        if data[pos:pos + 1] == b"#":
            while pos < len(data) and data[pos:pos + 1] not in (b"\n", b"\r"):
                pos += 1
            continue
        start = pos
        while pos < len(data) and not data[pos:pos + 1].isspace() and data[pos:pos + 1] != b"#":
            pos += 1
        if start == pos:
            raise ValueError("truncated PGM header")
        fields.append(int(data[start:pos]))
    w, h, maxval = fields
    if w <= 0 or h <= 0 or not 0 < maxval < 65536:
        raise ValueError(f"bad PGM size or maxval ({w} x {h}, {maxval})")
    if magic == b"P2":
        vals = np.array(data[pos:].split(), dtype=np.int64)
        if vals.size < w * h:
            raise ValueError(f"truncated PGM data ({vals.size} of {w * h} values)")
        img = vals[:w * h].reshape(h, w).astype(float)
    else:
        pos += 1  # the single whitespace after maxval
        dtype = np.dtype(">u2") if maxval > 255 else np.dtype("u1")
        n = w * h * dtype.itemsize
        if len(data) - pos < n:
            raise ValueError(f"truncated PGM data ({len(data) - pos} of {n} bytes)")
        img = np.frombuffer(data, dtype=dtype, count=w * h, offset=pos).reshape(h, w).astype(float)
    return img * (255.0 / maxval)


def _read_image(path: Path) -> tuple[np.ndarray, np.ndarray | None]:
    """(value (h, w) float in [0, 255], alpha (h, w) or None) of a PGM or PNG (or any Pillow image)."""
    with open(path, "rb") as f:
        head = f.read(2)
    if head in (b"P5", b"P2"):
        return _read_pgm(path), None
    from PIL import Image

    with Image.open(path) as im:
        im.load()
        alpha = None
        if im.mode in ("RGBA", "LA", "PA") or (im.mode == "P" and "transparency" in im.info):
            im = im.convert("RGBA")
            a = np.asarray(im, dtype=float)
            alpha = a[..., 3]
            v = a[..., :3].mean(axis=2)
        elif im.mode in ("I;16", "I;16B", "I"):
            a = np.asarray(im, dtype=float)
            v = a * (255.0 / max(1.0, float(a.max()) if a.max() > 255 else 255.0))
        else:
            v = np.asarray(im.convert("L"), dtype=float) if im.mode != "L" else np.asarray(im, dtype=float)
            if im.mode not in ("L", "1", "P"):
                v = np.asarray(im.convert("RGB"), dtype=float).mean(axis=2)
    return v, alpha


#: The fields of a Nav2 map's YAML (``mode`` optional, the others required, as Nav2's map_server reads them).
MAP_FIELDS = ("image", "mode", "resolution", "origin", "negate", "occupied_thresh", "free_thresh")


def _number(meta: dict, key: str, source: str, default=None) -> float:
    v = meta.get(key, default)
    if v is None:
        raise RoomMapError(f"{source}: {key}: field required")
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise RoomMapError(f"{source}: {key}: must be a number (got {v!r})")
    return float(v)


@cached("room._load_cached", 8, "a room map (its occupancy grid) per file, mtime and size")
def _load_cached(path: str, mtime_ns: int, size: int) -> RoomMap:
    import yaml

    source = path
    try:
        with open(path, encoding="utf-8") as f:
            meta = yaml.safe_load(f)
    except (OSError, UnicodeDecodeError) as exc:
        raise RoomMapError(f"{source}: cannot read the map file ({getattr(exc, 'strerror', None) or exc})") from None
    except yaml.YAMLError as exc:
        raise RoomMapError(f"{source}: not YAML ({' '.join(str(exc).split())})") from None
    if not isinstance(meta, dict):
        raise RoomMapError(f"{source}: must be a mapping with image, resolution, origin, ... (Nav2 map format)")
    for key in meta:  # a misspelt field is named, not read as its default; other keys are ignored, as Nav2 does
        if key not in MAP_FIELDS:  # (servers built on it add their own: elevation_image, min_height, ...)
            import difflib

            near = difflib.get_close_matches(str(key), MAP_FIELDS, n=1, cutoff=0.75)
            if near:
                raise RoomMapError(f"{source}: {key}: unknown field (a misspelling of {near[0]}?); a Nav2 map's "
                                   f"fields are {', '.join(MAP_FIELDS)}")
    image = meta.get("image")
    if not isinstance(image, str) or not image:
        raise RoomMapError(f"{source}: image: field required (the PGM or PNG file, relative to the YAML)")
    res = _number(meta, "resolution", source)
    if res <= 0:
        raise RoomMapError(f"{source}: resolution: must be > 0 m per cell (got {res:g})")
    origin = meta.get("origin")
    if (not isinstance(origin, (list, tuple)) or len(origin) != 3
            or any(isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) for v in origin)):
        raise RoomMapError(f"{source}: origin: must be [x, y, yaw] (m, m, rad) (got {origin!r})")
    origin = (float(origin[0]), float(origin[1]), float(origin[2]))
    if "negate" not in meta:
        raise RoomMapError(f"{source}: negate: field required (0, or 1 where white is occupied: Nav2 map format)")
    negate = meta["negate"]
    if negate not in (0, 1, True, False):
        raise RoomMapError(f"{source}: negate: must be 0 or 1 (got {negate!r})")
    occ_t = _number(meta, "occupied_thresh", source)
    free_t = _number(meta, "free_thresh", source)
    if not (0 <= free_t <= occ_t <= 1):
        raise RoomMapError(f"{source}: free_thresh, occupied_thresh: need 0 <= free_thresh <= occupied_thresh <= 1 "
                           f"(got {free_t:g}, {occ_t:g})")
    mode = meta.get("mode", "trinary")
    if mode not in ("trinary", "scale", "raw"):
        raise RoomMapError(f"{source}: mode: must be trinary, scale or raw (got {mode!r})")
    img_path = Path(image) if os.path.isabs(image) else Path(path).parent / image
    try:
        v, alpha = _read_image(img_path)
    except FileNotFoundError:
        raise RoomMapError(f"{source}: image: no such file {os.fspath(img_path)}") from None
    except Exception as exc:  # noqa: BLE001 - any unreadable image is the user's file
        raise RoomMapError(f"{source}: image: cannot read {os.fspath(img_path)} "
                           f"({' '.join(str(exc).split()) or type(exc).__name__})") from None
    if v.ndim != 2 or v.size == 0:
        raise RoomMapError(f"{source}: image: {os.fspath(img_path)} is empty")
    if mode == "raw":
        p = v / 100.0
        unknown = v > 100
    else:
        p = v / 255.0 if negate else (255.0 - v) / 255.0
        unknown = np.zeros(v.shape, dtype=bool)
    if alpha is not None:
        unknown |= alpha <= 0
    free = (p < free_t) & ~unknown
    occupied = np.ascontiguousarray(~free[::-1])  # row 0 at the bottom
    occupied.setflags(write=False)
    return RoomMap(occupied, res, origin, source)


def load_room_map(path: str | os.PathLike[str]) -> RoomMap:
    """Read a Nav2 map (its YAML) into a :class:`RoomMap`; :class:`RoomMapError` (one line naming the
    file and the field) for a file that cannot be read. Cached by path, mtime and size."""
    p = os.fspath(path)
    try:
        st = os.stat(p)
    except OSError as exc:
        raise RoomMapError(f"{p}: cannot read the map file ({exc.strerror or exc})") from None
    return _load_cached(os.path.abspath(p), st.st_mtime_ns, st.st_size)


def free_room_map(x_range: tuple[float, float], y_range: tuple[float, float],
                  resolution: float = LATTICE_STEP) -> RoomMap:
    """A map with every cell free over world ``x_range`` x ``y_range`` (m): the floor of a scene with a
    start pose and no room map (beyond it, as beyond any map, the floor counts as occupied)."""
    nx = max(1, int(math.ceil((x_range[1] - x_range[0]) / resolution)))
    ny = max(1, int(math.ceil((y_range[1] - y_range[0]) / resolution)))
    occ = np.zeros((ny, nx), dtype=bool)
    occ.setflags(write=False)
    return RoomMap(occ, resolution, (float(x_range[0]), float(y_range[0]), 0.0), "<free floor>")


# ------------------------------------------------------------------------------------------------
# The exact footprint test against cells
# ------------------------------------------------------------------------------------------------

def rect_square_overlap(cx, cy, yaw, hx, hy, sx, sy, h) -> np.ndarray:
    """Whether rectangles (centre (cx, cy), heading ``yaw``, half sizes hx, hy) and axis-aligned squares
    (centre (sx, sy), half side h) overlap (arrays broadcast; m, rad). Strict: touching is no overlap.
    The separating-axis test on the square's two axes and the rectangle's two."""
    c, s = np.abs(np.cos(yaw)), np.abs(np.sin(yaw))
    dx, dy = np.asarray(sx, float) - cx, np.asarray(sy, float) - cy
    sep = (np.abs(dx) >= h + hx * c + hy * s) | (np.abs(dy) >= h + hx * s + hy * c)
    cu, su = np.cos(yaw), np.sin(yaw)
    du, dv = dx * cu + dy * su, -dx * su + dy * cu
    sep |= (np.abs(du) >= hx + h * (c + s)) | (np.abs(dv) >= hy + h * (c + s))
    return ~sep


class CellChecker:
    """The exact test of one rectangle (half sizes hx, hy m) against the occupied cells of ``occupied``
    (row 0 at y = 0, cells of ``resolution`` m; every cell outside the grid counts as occupied), at
    many map-frame poses. A pose whose centre is in an occupied cell hits; one whose centre is farther
    from every occupied cell than the rectangle's circumradius (the cells' distance transform) is free
    without looking at its cells; the others test every occupied cell next to a free one within that
    radius (:func:`rect_square_overlap`)."""

    def __init__(self, occupied: np.ndarray, resolution: float, hx: float, hy: float) -> None:
        from scipy.ndimage import distance_transform_edt

        self.r = float(resolution)
        self.hx, self.hy = float(hx), float(hy)
        rho = math.hypot(hx, hy)
        self.m = m = int(math.ceil(rho / self.r)) + 1  # cells each side of the centre's cell
        self.H, self.W = occupied.shape
        from scipy.ndimage import binary_dilation

        self.pad = np.pad(np.asarray(occupied, dtype=bool), m + 1, constant_values=True)
        # distance (m) from each cell centre of the padded grid to the nearest occupied cell centre
        self.clear = distance_transform_edt(~self.pad) * self.r
        # the occupied cells next to a free one (8 neighbours): a rectangle whose centre is in a free cell
        # and which overlaps an occupied cell overlaps one of these (the first occupied cell on the segment
        # from its centre to a point of the overlap)
        self.edge = self.pad & binary_dilation(~self.pad, structure=np.ones((3, 3), dtype=bool))
        self.safe = rho + self.r * math.sqrt(2)  # a centre this far from every occupied centre is free
        off = np.arange(-m, m + 1)
        DI, DJ = np.meshgrid(off, off, indexing="ij")
        self.DI, self.DJ = DI.ravel(), DJ.ravel()

    def hits(self, mx, my, myaw, chunk: int = 2048) -> np.ndarray:
        """(n,) whether the rectangle at map-frame poses (mx, my, myaw) (n,) overlaps an occupied cell."""
        mx, my, myaw = (np.atleast_1d(np.asarray(a, float)).ravel() for a in np.broadcast_arrays(mx, my, myaw))
        if len(mx) == 0:
            return np.zeros(0, dtype=bool)
        r, m = self.r, self.m
        ci = np.clip(np.floor(my / r).astype(np.int64), -1, self.H)
        cj = np.clip(np.floor(mx / r).astype(np.int64), -1, self.W)
        out = self.pad[ci + m + 1, cj + m + 1]  # the centre in an occupied cell (or off the grid)
        near = np.nonzero(~out & (self.clear[ci + m + 1, cj + m + 1] <= self.safe))[0]
        if len(near):
            near = self._screen(near, mx, my, myaw, out)
        for a in range(0, len(near), chunk):
            sel = near[a:a + chunk]
            Ii = ci[sel, None] + self.DI[None, :]
            Jj = cj[sel, None] + self.DJ[None, :]
            k, q = np.nonzero(self.edge[Ii + m + 1, Jj + m + 1])
            if len(k) == 0:
                continue
            s = sel[k]
            hit = rect_square_overlap(mx[s], my[s], myaw[s], self.hx, self.hy, (Jj[k, q] + 0.5) * r,
                                      (Ii[k, q] + 0.5) * r, r / 2)
            out[s[hit]] = True
        return out


    def _cell_of(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Padded-grid indices of the cells holding map-frame points (clipped into the padding)."""
        m = self.m
        i = np.clip(np.floor(y / self.r).astype(np.int64), -m - 1, self.H + m) + m + 1
        j = np.clip(np.floor(x / self.r).astype(np.int64), -m - 1, self.W + m) + m + 1
        return i, j

    def _screen(self, near: np.ndarray, mx, my, myaw, out: np.ndarray) -> np.ndarray:
        """Of the poses ``near``, set ``out`` for those with a point of the rectangle's outline strictly
        inside an occupied cell (a hit for sure), and return those still undecided after three discs
        covering the rectangle are found clear by the distance transform (then free for sure)."""
        x, y, t = mx[near], my[near], myaw[near]
        c, s = np.cos(t), np.sin(t)
        hx, hy, r = self.hx, self.hy, self.r
        hit = np.zeros(len(near), dtype=bool)
        for u, v in ((hx, hy), (-hx, hy), (-hx, -hy), (hx, -hy), (hx, 0), (-hx, 0), (0, hy), (0, -hy)):
            px, py = x + c * u - s * v, y + s * u + c * v
            fx, fy = px / r, py / r
            strict = (fx != np.floor(fx)) & (fy != np.floor(fy))  # not on a cell's edge
            i, j = self._cell_of(px, py)
            hit |= strict & self.pad[i, j]
        out[near[hit]] = True
        rest = ~hit
        rad = math.hypot(hx / 3, hy)
        clear = np.ones(len(near), dtype=bool)
        for u in (-2 * hx / 3, 0.0, 2 * hx / 3):
            i, j = self._cell_of(x + c * u, y + s * u)
            clear &= self.clear[i, j] > rad + r * math.sqrt(2)
        return near[rest & ~clear]


class _TwoLevelChecker:
    """:class:`CellChecker` of a fine map, asked first of its 5 cm blocks (occupied when any of their
    cells is): a pose free of the blocks is free of the cells; the others are tested on the cells."""

    def __init__(self, room: "RoomMap", hx: float, hy: float) -> None:
        self.fine = CellChecker(room.occupied, room.resolution, hx, hy)
        self.coarse = CellChecker(_coarse_occupancy(room, LATTICE_STEP), LATTICE_STEP, hx, hy)

    def hits(self, mx, my, myaw) -> np.ndarray:
        mx, my, myaw = (np.atleast_1d(np.asarray(a, float)).ravel() for a in np.broadcast_arrays(mx, my, myaw))
        out = self.coarse.hits(mx, my, myaw)
        sel = np.nonzero(out)[0]
        if len(sel):
            out[sel] = self.fine.hits(mx[sel], my[sel], myaw[sel])
        return out


def room_checker(room: "RoomMap", hx: float, hy: float):
    """The exact test of the rectangle (half sizes hx, hy m) against ``room``'s occupied cells at
    map-frame poses (``.hits(mx, my, myaw)``): a :class:`CellChecker`, on a map finer than 2.5 cm
    asked of its 5 cm blocks first."""
    if room.resolution < LATTICE_STEP / 2:
        return _TwoLevelChecker(room, hx, hy)
    return CellChecker(room.occupied, room.resolution, hx, hy)


def footprint_hits_cells(occupied: np.ndarray, resolution: float, mx, my, myaw, hx: float, hy: float) -> np.ndarray:
    """(n,) whether the rectangle of half sizes (hx, hy) m at map-frame poses (mx, my, myaw) (n,) overlaps
    an occupied cell of ``occupied`` (row 0 at y = 0; every cell outside the grid counts as occupied)."""
    return CellChecker(occupied, resolution, hx, hy).hits(mx, my, myaw)


def interpolate_path(poses: np.ndarray, step: float, turn: float) -> np.ndarray:
    """The poses (n, 3) (x, y, yaw; m, rad) with each segment split into equal parts of at most ``step``
    m and ``turn`` rad (the yaw the short way round): the intermediate poses of a turn on the spot or a
    straight drive, which is what every segment of a drive path is."""
    P = np.asarray(poses, dtype=float).reshape(-1, 3)
    if len(P) < 2:
        return P.copy()
    d = np.hypot(np.diff(P[:, 0]), np.diff(P[:, 1]))
    dth = wrap(np.diff(P[:, 2]))
    k = np.maximum(1, np.ceil(np.maximum(d / step, np.abs(dth) / turn) - 1e-9).astype(int))
    out = [P[:1]]
    for i in range(len(P) - 1):
        f = np.arange(1, k[i] + 1)[:, None] / k[i]
        seg = P[i] + f * np.array([P[i + 1, 0] - P[i, 0], P[i + 1, 1] - P[i, 1], dth[i]])
        seg[-1] = P[i + 1]
        out.append(seg)
    Q = np.concatenate(out)
    Q[:, 2] = wrap(Q[:, 2])
    return Q


def _turn_drive_turn(x0, y0, t0, x1, y1, t1) -> tuple[np.ndarray, float, float]:
    """The differential-drive join from (x0, y0, t0) to (x1, y1, t1): turn to face the goal (or away from
    it, driving backward, whichever turns less), drive straight, turn to t1. (poses (k, 3) corner poses,
    distance driven m, turned rad)."""
    dx, dy = x1 - x0, y1 - y0
    d = math.hypot(dx, dy)
    if d < 1e-9:
        return np.array([[x0, y0, t0], [x1, y1, t1]]), 0.0, abs(float(wrap(t1 - t0)))
    f = math.atan2(dy, dx)
    best = None
    for phi in (f, f + math.pi):
        turn = abs(float(wrap(phi - t0))) + abs(float(wrap(t1 - phi)))
        if best is None or turn < best[1]:
            best = (phi, turn)
    phi, turn = best
    phi0 = t0 + float(wrap(phi - t0))
    return np.array([[x0, y0, t0], [x0, y0, phi0], [x1, y1, phi0], [x1, y1, t1]]), d, turn


# ------------------------------------------------------------------------------------------------
# The drive search
# ------------------------------------------------------------------------------------------------

_DRIVE_DIRS = [(-1, 0), (-1, -1), (0, -1), (1, -1), (1, 0), (1, 1), (0, 1), (-1, 1)]  # (dj, di) of layer a


@dataclass
class Join:
    """A join between a lattice pose and a start or parking pose: ``layer`` (a start's join: the driving
    layer 0..7 it leaves from; a parking pose's: the lattice heading index 0..YAWS-1 it leaves from),
    the cell (i, j), the corner poses (map frame) from the lattice pose out to the pose, and the cost
    (m; a parking pose's: from the start)."""

    layer: int
    cell: tuple[int, int]
    poses: np.ndarray
    cost: float


@dataclass
class DriveSpace:
    """The drive search of one scene from its start pose (see the module's docstring): build it with
    :func:`drive_space`; :meth:`approx_cost` ranks candidate poses, :meth:`join` checks one exactly,
    :meth:`path` gives the path to one."""

    room: RoomMap
    occupied: np.ndarray  # (H, W) the lattice's cells, conservative (any map cell under it occupied)
    hx: float  # the footprint's half sizes, grown by the clearance (m)
    hy: float
    delta: float  # the lattice's extra margin (m)
    free: np.ndarray  # (YAWS, H, W) lattice poses free (a turn or a drive from or to them is)
    turn: np.ndarray  # (YAWS, H, W) the turn on the spot from heading k to k + 1 free
    dist: np.ndarray  # (8, H, W) cost from the start (m), inf where unreachable
    pred: np.ndarray  # (8 * H * W,) Dijkstra's predecessors (-9999: none; the virtual start node = 8 H W)
    start: tuple[float, float, float]  # world
    start_joins: list[Join]
    pose_free_world: object = field(repr=False)  # callable (x, y, yaw) world -> (n,) free (map + table + obstacles)
    seconds: float = 0.0
    _goal_cost: dict = field(default_factory=dict, repr=False)
    _joins: dict = field(default_factory=dict, repr=False)

    def lattice_yaw(self, k) -> np.ndarray:
        """Map-frame heading of lattice heading index k (rad)."""
        return -np.pi + 2 * np.pi * np.asarray(k) / YAWS

    def cell_xy(self, i, j) -> tuple[np.ndarray, np.ndarray]:
        """Map-frame centre of lattice cell (i, j) (m)."""
        return (np.asarray(j) + 0.5) * LATTICE_STEP, (np.asarray(i) + 0.5) * LATTICE_STEP

    def yaw_index(self, myaw) -> np.ndarray:
        """The nearest lattice heading index of map-frame headings (rad)."""
        return np.rint((wrap(myaw) + np.pi) / (2 * np.pi / YAWS)).astype(int) % YAWS

    def goal_cost(self, k: int) -> np.ndarray:
        """(H, W) cost from the start (m) of lattice pose (cell, heading k): the cheaper of the two driving
        headings either side of k, then the turn on the spot to k (every heading between them free)."""
        if k in self._goal_cost:
            return self._goal_cost[k]
        per = YAWS // 8
        lo = k // per
        out = np.full(self.free.shape[1:], np.inf)
        for a, (k0, k1) in ((lo, (lo * per, k)), ((lo + 1) % 8, (k, (lo + 1) * per))):
            turn = abs(float(wrap(self.lattice_yaw(k) - self.lattice_yaw(a * per))))
            out = np.minimum(out, np.where(self.chain(k0, k1), self.dist[a] + TURN_COST * turn, np.inf))
        self._goal_cost[k] = out
        return out

    def chain(self, k0: int, k1: int) -> np.ndarray:
        """(H, W) every turn on the spot from heading index k0 up to k1 (k0 <= k1, taken mod YAWS) free;
        k0 == k1: the lattice pose free."""
        if k0 == k1:
            return self.free[k0 % YAWS]
        ok = np.ones(self.free.shape[1:], dtype=bool)
        for kk in range(k0, k1):
            ok &= self.turn[kk % YAWS]
        return ok

    @functools.cached_property
    def _window_min(self) -> dict:
        return {}

    def approx_cost(self, x, y, yaw) -> np.ndarray:
        """(n,) a lower bound of the drive cost (m) to world poses (x, y, yaw) (their headings lattice
        headings): the cheapest lattice pose of that heading within :data:`JOIN_REACH` cells; inf when
        none is reachable (the pose is then certainly not, by this search)."""
        from scipy.ndimage import minimum_filter

        mx, my, myaw = self.room.to_map(x, y, yaw)
        mx, my, myaw = np.atleast_1d(mx).ravel(), np.atleast_1d(my).ravel(), np.atleast_1d(myaw).ravel()
        k = self.yaw_index(myaw)
        H, W = self.free.shape[1:]
        i = np.floor(my / LATTICE_STEP).astype(int)
        j = np.floor(mx / LATTICE_STEP).astype(int)
        inside = (i >= 0) & (i < H) & (j >= 0) & (j < W)
        out = np.full(len(mx), np.inf)
        for kk in np.unique(k[inside]):
            if kk not in self._window_min:
                self._window_min[kk] = minimum_filter(self.goal_cost(int(kk)), size=2 * JOIN_REACH + 1,
                                                      mode="constant", cval=np.inf)
            sel = inside & (k == kk)
            out[sel] = self._window_min[kk][i[sel], j[sel]]
        return out

    def _check(self, poses_map: np.ndarray) -> bool:
        """Whether every pose of the corner poses (map frame), at the exact test's steps, is free."""
        Q = interpolate_path(poses_map, CHECK_STEP, CHECK_TURN)
        x, y, t = self.room.to_world(Q[:, 0], Q[:, 1], Q[:, 2])
        return bool(np.all(self.pose_free_world(x, y, t)))

    def _check_many(self, corner_poses: list[np.ndarray]) -> np.ndarray:
        """(n,) :meth:`_check` of each of n corner-pose arrays, in one batch."""
        if not corner_poses:
            return np.zeros(0, dtype=bool)
        Qs = [interpolate_path(P, CHECK_STEP, CHECK_TURN) for P in corner_poses]
        Q = np.concatenate(Qs)
        x, y, t = self.room.to_world(Q[:, 0], Q[:, 1], Q[:, 2])
        ok = self.pose_free_world(x, y, t)
        bounds = np.cumsum([0] + [len(q) for q in Qs])
        return np.logical_and.reduceat(ok, bounds[:-1])

    def _candidate_joins(self, mx: float, my: float, myaw: float, k: int, cost: np.ndarray | None):
        """The joins of map-frame pose (mx, my, myaw) to lattice poses (cell, heading k), cheapest first:
        (total cost, cell (i, j), corner poses from the lattice pose out to the pose). A join turns at the
        lattice cell, drives straight to a point q, turns to the pose's heading and drives along it to the
        pose: q the pose itself (cells within CONNECT_CELLS), or :data:`JOIN_LEGS` m before or behind it
        along its heading (cells within 2 of q), which backs out of a spot too tight to turn in."""
        H, W = self.free.shape[1:]
        tk = float(self.lattice_yaw(k))
        c, s = math.cos(myaw), math.sin(myaw)
        cands = []
        seen = set()
        for leg in (0.0, *JOIN_LEGS, *(-v for v in JOIN_LEGS)):
            qx, qy = mx - leg * c, my - leg * s  # leg > 0: q behind the pose (the chair drives forward into it)
            reach = CONNECT_CELLS if leg == 0.0 else 2
            ci, cj = int(math.floor(qy / LATTICE_STEP)), int(math.floor(qx / LATTICE_STEP))
            for i in range(ci - reach, ci + reach + 1):
                for j in range(cj - reach, cj + reach + 1):
                    if (i, j, leg) in seen or not (0 <= i < H and 0 <= j < W) or not self.free[k, i, j]:
                        continue
                    seen.add((i, j, leg))
                    base = 0.0 if cost is None else float(cost[i, j])
                    if not np.isfinite(base):
                        continue
                    px, py = self.cell_xy(i, j)
                    P, d, turn = _turn_drive_turn(float(px), float(py), tk, qx, qy, myaw)
                    if leg != 0.0:
                        P = np.concatenate([P, [[mx, my, P[-1, 2]]]])
                    cands.append((base + d + abs(leg) + TURN_COST * turn, (i, j), P))
        cands.sort(key=lambda c: c[0])
        return cands

    def join(self, x: float, y: float, yaw: float) -> Join | None:
        """The cheapest exact join of the lattice (reachable from the start) to the world pose (x, y, yaw)
        (its heading a lattice heading), or None: the pose is unreachable by this search. Cached."""
        key = (round(x, 9), round(y, 9), round(float(wrap(yaw)), 9))
        if key in self._joins:
            return self._joins[key]
        mx, my, myaw = (float(v) for v in self.room.to_map(x, y, yaw))
        k = int(self.yaw_index(myaw))
        out = None
        if bool(self.pose_free_world(np.array([x]), np.array([y]), np.array([yaw]))[0]):
            cands = self._candidate_joins(mx, my, myaw, k, self.goal_cost(k))
            for a in range(0, min(len(cands), MAX_JOINS), 16):  # the cheapest first, checked 16 at a time
                ok = self._check_many([P for _t, _c, P in cands[a:a + 16]])
                hit = np.nonzero(ok)[0]
                if len(hit):
                    total, cell, P = cands[a + int(hit[0])]
                    out = Join(k, cell, P, total)  # layer: here the heading index of the lattice pose
                    break
        self._joins[key] = out
        return out

    def path(self, x: float, y: float, yaw: float) -> tuple[np.ndarray, float, float]:
        """(poses (n, 3) world x, y, yaw from the start to the pose, at most PATH_STEP m and PATH_TURN rad
        apart; length driven, m; turned, rad). :class:`ErsError` if the pose is unreachable."""
        j = self.join(x, y, yaw)
        if j is None:
            raise ErsError(f"room: the pose ({x:.3f}, {y:.3f}, {yaw:.3f}) is not reachable from wheelchair.start")
        per = YAWS // 8
        H, W = self.free.shape[1:]
        k = j.layer
        i0, j0 = j.cell
        # the lattice pose (cell, heading k): which driving layer it came from
        lo = k // per
        best = None
        for a, (k0, k1) in ((lo, (lo * per, k)), ((lo + 1) % 8, (k, (lo + 1) * per))):
            if self.chain(k0, k1)[i0, j0]:
                c = self.dist[a, i0, j0] + TURN_COST * abs(float(wrap(self.lattice_yaw(k) - self.lattice_yaw(a * per))))
                if np.isfinite(c) and (best is None or c < best[0]):
                    best = (c, a)
        if best is None:
            raise RuntimeError("room: a joined lattice pose has no reachable layer")
        a_end = best[1]
        # walk the predecessors back to the virtual start node
        nodes = []
        node = (a_end * H + i0) * W + j0
        virtual = 8 * H * W
        while node != virtual:
            nodes.append(node)
            node = int(self.pred[node])
            if node < 0:
                raise RuntimeError("room: broken predecessor chain")
        nodes.reverse()
        lay, rem = np.divmod(np.array(nodes), H * W)
        ii, jj = np.divmod(rem, W)
        # the start's join (the start -> its lattice pose), the lattice path, the goal's join
        first = next((s for s in self.start_joins if s.layer == lay[0] and s.cell == (ii[0], jj[0])), None)
        if first is None:
            raise RuntimeError("room: the lattice path does not begin at a start join")
        corners = [first.poses[::-1]]
        px, py = self.cell_xy(ii, jj)
        heading = self.lattice_yaw(lay * per)
        # unwrap the headings so each turn goes the short way (one layer = 45°)
        lat = np.stack([px, py, heading], -1)
        corners.append(lat)
        # from the last lattice pose (driving heading) to heading k, then the goal's join
        corners.append(np.array([[px[-1], py[-1], float(self.lattice_yaw(k))]]))
        corners.append(j.poses)
        P = np.concatenate(corners)
        # rotations between layers: every 45° turn passes through its 5° headings (interpolated)
        out = interpolate_path(P, PATH_STEP, PATH_TURN)
        # drop repeated poses
        keep = np.ones(len(out), dtype=bool)
        keep[1:] = (np.abs(np.diff(out[:, 0])) > 1e-12) | (np.abs(np.diff(out[:, 1])) > 1e-12) | \
                   (np.abs(wrap(np.diff(out[:, 2]))) > 1e-12)
        out = out[keep]
        if not self._check(out):
            raise RuntimeError("room: the drive path failed its exact check")
        wx, wy, wt = self.room.to_world(out[:, 0], out[:, 1], out[:, 2])
        world = np.stack([wx, wy, wt], -1)
        world[0] = self.start
        world[-1] = (x, y, float(wrap(yaw)))
        length = float(np.hypot(np.diff(out[:, 0]), np.diff(out[:, 1])).sum())
        turned = float(np.abs(wrap(np.diff(out[:, 2]))).sum())
        return world, length, turned


def _coarse_occupancy(room: RoomMap, step: float) -> np.ndarray:
    """The room's occupancy on a grid of ``step`` m cells from the map's origin: a cell is occupied when
    any map cell it overlaps is (cells reaching past the map are left out)."""
    r = room.resolution
    H, W = room.shape
    nh, nw = int(math.floor(H * r / step + 1e-9)), int(math.floor(W * r / step + 1e-9))
    occ = room.occupied.astype(np.int32)
    cs = np.zeros((H + 1, W + 1), dtype=np.int64)
    cs[1:, 1:] = occ.cumsum(0).cumsum(1)
    lo_i = np.floor(np.arange(nh) * step / r + 1e-9).astype(int)
    hi_i = np.minimum(H, np.ceil((np.arange(nh) + 1) * step / r - 1e-9).astype(int))
    lo_j = np.floor(np.arange(nw) * step / r + 1e-9).astype(int)
    hi_j = np.minimum(W, np.ceil((np.arange(nw) + 1) * step / r - 1e-9).astype(int))
    tot = cs[hi_i][:, hi_j] - cs[lo_i][:, hi_j] - cs[hi_i][:, lo_j] + cs[lo_i][:, lo_j]
    return tot > 0


def _kernels(hx: float, hy: float, step: float, sub: int = 0) -> np.ndarray:
    """(YAWS, m, m) the lattice cells (offsets -h..h, h = (m - 1) / 2) a rectangle of half sizes (hx, hy)
    centred on a cell centre overlaps, at each lattice heading; with ``sub`` > 0, the cells it overlaps
    at any of the ``sub`` + 1 headings from there to the next lattice heading (equal steps): a turn's."""
    h = int(math.ceil(math.hypot(hx, hy) / step)) + 1
    off = np.arange(-h, h + 1) * step
    SX, SY = np.meshgrid(off, off)  # [a, b] = offset (di = a - h, dj = b - h): x = dj, y = di
    yaws = -np.pi + 2 * np.pi * np.arange(YAWS) / YAWS
    out = np.zeros((YAWS, 2 * h + 1, 2 * h + 1), dtype=bool)
    for f in np.arange(sub + 1) / max(sub, 1):
        out |= rect_square_overlap(0.0, 0.0, yaws[:, None, None] + f * 2 * np.pi / YAWS, hx, hy, SX[None], SY[None],
                                   step / 2)
    return out


def _drive_kernels(hx: float, hy: float, step: float) -> np.ndarray:
    """(8, m, m) the lattice cells the rectangle sweeps over while it drives one step from a cell centre
    to the neighbouring cell of driving layer a (heading index a YAWS / 8, direction ``_DRIVE_DIRS[a]``):
    the rectangle lengthened by the step, centred half-way."""
    h = int(math.ceil((math.hypot(hx, hy) + step * math.sqrt(2)) / step)) + 1
    off = np.arange(-h, h + 1) * step
    SX, SY = np.meshgrid(off, off)
    out = np.zeros((8, 2 * h + 1, 2 * h + 1), dtype=bool)
    for a, (dj, di) in enumerate(_DRIVE_DIRS):
        yaw = -np.pi + 2 * np.pi * a / 8
        length = step * math.hypot(di, dj)
        out[a] = rect_square_overlap(dj * step / 2, di * step / 2, yaw, hx + length / 2, hy, SX, SY, step / 2)
    return out


def _room_free(occ: np.ndarray, kernels: np.ndarray) -> np.ndarray:
    """(YAWS, H, W) lattice poses whose kernel covers no occupied cell (outside the grid occupied): the
    correlation of the occupancy with each kernel, by FFT."""
    from scipy import fft

    K, m, _ = kernels.shape
    h = (m - 1) // 2
    H, W = occ.shape
    pad = np.pad(occ.astype(np.float32), h, constant_values=1.0)  # (H + 2h, W + 2h)
    S = (fft.next_fast_len(pad.shape[0] + m - 1, real=True), fft.next_fast_len(pad.shape[1] + m - 1, real=True))
    X = fft.rfft2(pad, s=S, workers=2)
    out = np.empty((K, H, W), dtype=bool)
    for a in range(0, K, 12):
        kf = fft.rfft2(kernels[a:a + 12, ::-1, ::-1].astype(np.float32), s=S, axes=(1, 2), workers=2)
        full = fft.irfft2(X[None] * kf, s=S, axes=(1, 2), workers=2)
        out[a:a + 12] = full[:, m - 1:m - 1 + H, m - 1:m - 1 + W] < 0.5
    return out


def drive_space(scene, clearance: float, search_radius: float = 1.0, pose_is_free=None) -> DriveSpace:
    """The drive search of ``scene`` (its ``room.map``, or a free floor around the scene when it has only
    ``wheelchair.start``) from ``wheelchair.start``, for the footprint grown by ``clearance`` m;
    ``pose_is_free(scene, x, y, yaw, grow)`` the exact test of the footprint against the table and the
    obstacles (:func:`ease_of_reach.placement.pose_is_free`); ``search_radius`` (m) sizes the free floor.

    :class:`ErsError` (one line) when the start pose's footprint is not free."""
    import time

    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import dijkstra

    if pose_is_free is None:
        raise TypeError("drive_space: pose_is_free (scene, x, y, yaw, grow) -> (n,) bool is required")

    t0 = time.perf_counter()
    start = scene.wheelchair.start
    if start is None:
        raise ErsError("wheelchair.start: required for a drive path (the wheelchair's pose [x, y, yaw], m, rad)")
    sx, sy, syaw = (float(v) for v in start)
    L, Wd = scene.wheelchair.size
    hx, hy = L / 2 + clearance, Wd / 2 + clearance
    rho = math.hypot(hx, hy)
    if scene.room is not None:
        room = load_room_map(scene.room.map)
    else:
        pts = np.array([[sx, sy], *[t.position for t in scene.targets]])
        m = search_radius + rho + FREE_FLOOR_MARGIN
        room = free_room_map((pts[:, 0].min() - m, pts[:, 0].max() + m), (pts[:, 1].min() - m, pts[:, 1].max() + m))
    step = LATTICE_STEP
    delta = max(step * math.sqrt(2) / 2, rho * math.sin(math.pi / YAWS)) + 1e-6

    cells = room_checker(room, hx, hy)

    def pose_free_world(x, y, t) -> np.ndarray:
        mx, my, mt = room.to_map(x, y, t)
        ok = ~cells.hits(mx, my, mt)
        sel = np.nonzero(ok)[0]
        if len(sel):
            ok[sel] = pose_is_free(scene, np.asarray(x)[sel], np.asarray(y)[sel], np.asarray(t)[sel], clearance)
        return ok

    if not pose_free_world(np.array([sx]), np.array([sy]), np.array([syaw]))[0]:
        if not pose_is_free(scene, np.array([sx]), np.array([sy]), np.array([syaw]), clearance)[0]:
            where = "the table or an obstacle"
        elif scene.room is not None:
            where = f"occupied or unknown cells of room.map {room.source} (or leaves the map)"
        else:
            where = "the edge of the free floor around the scene"
        raise ErsError(f"wheelchair.start: the wheelchair at ({sx:g}, {sy:g}, {syaw:g}) (its footprint grown by "
                       f"the clearance {clearance:g} m) overlaps {where}")
    occ = _coarse_occupancy(room, step)
    H, W = occ.shape
    if H < 1 or W < 1:
        raise ErsError(f"{room.source}: the map is smaller than one {step:g} m cell")
    per = YAWS // 8
    # the map's part, exact at the lattice poses (the footprint grown by the clearance only): a turn by one
    # heading step (the footprint at CHECK_TURN or finer steps of it) and a drive by one cell (its sweep)
    nsub = int(math.ceil((2 * math.pi / YAWS) / CHECK_TURN - 1e-9))
    turn = _room_free(occ, _kernels(hx, hy, step, nsub))
    drive = _room_free(occ, _drive_kernels(hx, hy, step))
    # the table and the obstacles, exactly, at the lattice poses near them, for the footprint grown by
    # delta besides (every pose of a turn or a drive between two such poses is then free of them)
    shapes = []
    fp = scene.table.footprint
    if fp is not None:
        shapes.append((fp.center, math.hypot(*fp.size) / 2))
    for o in scene.primitive_obstacles:
        shapes.append((o.position, o.footprint_radius))
    if shapes:
        ii, jj = np.meshgrid(np.arange(H), np.arange(W), indexing="ij")
        cx, cy = room.to_world((jj + 0.5) * step, (ii + 0.5) * step)
        near = np.zeros((H, W), dtype=bool)
        for (px, py), rad in shapes:
            near |= np.hypot(cx - px, cy - py) < rad + rho + delta + 2 * step
        ni, nj = np.nonzero(near)
        yaws = -np.pi + 2 * np.pi * np.arange(YAWS) / YAWS
        table_ok = np.ones((YAWS, H, W), dtype=bool)
        for k in range(YAWS):
            sel = turn[k, ni, nj] | turn[k - 1, ni, nj]
            if k % per == 0:
                sel |= drive[k // per, ni, nj]
            if not sel.any():
                continue
            a, b = ni[sel], nj[sel]
            table_ok[k, a, b] = pose_is_free(scene, cx[a, b], cy[a, b], np.full(len(a), yaws[k] + room.origin[2]),
                                             clearance + delta)
            table_ok[k, ni[~sel], nj[~sel]] = False
        turn &= table_ok & np.roll(table_ok, -1, axis=0)
    else:
        table_ok = None
    for a, (dj, di) in enumerate(_DRIVE_DIRS):  # a drive ends in the lattice, at a pose free of the table
        end = np.zeros((H, W), dtype=bool)
        i0, i1 = max(0, -di), H - max(0, di)
        j0, j1 = max(0, -dj), W - max(0, dj)
        end[i0:i1, j0:j1] = True if table_ok is None else (
            table_ok[a * per, i0:i1, j0:j1] & table_ok[a * per, i0 + di:i1 + di, j0 + dj:j1 + dj])
        drive[a] &= end
    # lattice poses free (a filter of the joins' lattice ends): a turn or a drive from or to them is
    free = turn | np.roll(turn, 1, axis=0)
    for a, (dj, di) in enumerate(_DRIVE_DIRS):
        free[a * per] |= drive[a] | np.roll(drive[a], (di, dj), axis=(0, 1))
    # the graph: 8 driving layers (heading index 9 a), drives within a layer, turns between layers
    N = 8 * H * W
    idx = np.arange(H * W).reshape(H, W)
    rows, cols, wts = [], [], []
    for a, (dj, di) in enumerate(_DRIVE_DIRS):
        i0, i1 = max(0, -di), H - max(0, di)
        j0, j1 = max(0, -dj), W - max(0, dj)
        ok = drive[a, i0:i1, j0:j1]
        u = idx[i0:i1, j0:j1][ok] + a * H * W
        v = idx[i0 + di:i1 + di, j0 + dj:j1 + dj][ok] + a * H * W
        w = step * math.hypot(di, dj)
        rows += [u, v]
        cols += [v, u]
        wts += [np.full(len(u), w), np.full(len(u), w)]
        sector = np.ones((H, W), dtype=bool)
        for kk in range(a * per, (a + 1) * per):
            sector &= turn[kk % YAWS]
        u = idx[sector] + a * H * W
        v = idx[sector] + ((a + 1) % 8) * H * W
        w = TURN_COST * 2 * math.pi / 8
        rows += [u, v]
        cols += [v, u]
        wts += [np.full(len(u), w), np.full(len(u), w)]
    # the start's joins, from a virtual node N
    ds = DriveSpace(room, occ, hx, hy, delta, free, turn, np.empty(0), np.empty(0), (sx, sy, float(wrap(syaw))), [],
                    pose_free_world)
    mx, my, myaw = (float(v) for v in room.to_map(sx, sy, syaw))
    ks = int(ds.yaw_index(myaw))
    joins: list[Join] = []
    lo = ks // per
    layered = []  # (cost, cell, corner poses from the driving layer's pose, layer): the lattice's part free
    for total, (ci, cj), P in ds._candidate_joins(mx, my, myaw, ks, None):
        for a, (k0, k1) in ((lo, (lo * per, ks)), ((lo + 1) % 8, (ks, (lo + 1) * per))):
            if ds.chain(k0, k1)[ci, cj]:
                turn = abs(float(wrap(ds.lattice_yaw(ks) - ds.lattice_yaw(a * per))))
                Pa = np.concatenate([[[*ds.cell_xy(ci, cj), float(ds.lattice_yaw(a * per))]], P])
                layered.append((total + TURN_COST * turn, (ci, cj), Pa, a))
    layered.sort(key=lambda c: c[0])
    # the cheapest START_JOINS that pass the exact check (checked 32 at a time)
    for b in range(0, len(layered), 32):
        chunk = layered[b:b + 32]
        ok = ds._check_many([c[2] for c in chunk])
        joins += [Join(a, cell, Pa, cost) for (cost, cell, Pa, a), o in zip(chunk, ok) if o]
        if len(joins) >= START_JOINS:
            break
    for jn in joins:
        rows.append(np.array([N]))
        cols.append(np.array([(jn.layer * H + jn.cell[0]) * W + jn.cell[1]]))
        wts.append(np.array([max(jn.cost, 1e-9)]))
    r = np.concatenate(rows) if rows else np.zeros(0, int)
    c = np.concatenate(cols) if cols else np.zeros(0, int)
    w = np.concatenate(wts) if wts else np.zeros(0)
    G = coo_matrix((w, (r, c)), shape=(N + 1, N + 1)).tocsr()
    if joins:
        dist, pred = dijkstra(G, directed=True, indices=N, return_predecessors=True)
    else:
        dist, pred = np.full(N + 1, np.inf), np.full(N + 1, -9999)
    ds.dist = dist[:N].reshape(8, H, W)
    ds.pred = pred
    ds.start_joins = joins
    ds.seconds = time.perf_counter() - t0
    return ds
