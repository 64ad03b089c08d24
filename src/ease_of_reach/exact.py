"""Brute-force CDGT and ERS_act over a grid of arm base positions (the paper's ground truth).

For a base position p and each of the 17 approach directions (:mod:`ease_of_reach.grasps`), the
direction counts toward CDGT(p) when, for some IK branch:

1. the pre-grasp pose has an IK solution within the joint limits (else ``unreachable``);
2. that configuration collides with nothing, the cup included (else ``in_collision``);
3. the straight approach from pre-grasp to grasp (IK every ``approach_step`` m, same branch) collides
   with nothing but the cup (else ``approach_blocked``);
4. RRT-Connect (OMPL) connects the home configuration to the pre-grasp configuration within the
   planning budget (else ``no_path``).

A direction is counted once however many branches succeed: "distinct" grasps are the paper's
approach directions π/4 apart, not IK branches. Branches are tried nearest-to-home first; at most
``max_plan_attempts`` of them are planned for, because a failed query costs its whole budget.

Speed, without changing the answer:

* IK is closed-form and batched over all directions and approach steps of a cell.
* Before calling RRT-Connect the straight joint-space segment home → pre-grasp is checked; when it is
  free it is the path (RRT-Connect's first connection attempt would return the same segment's
  endpoints).
* The paper's Eq. 1 (obstacles only remove grasps): the empty scene's map, with every ``ok`` record's
  configuration and path, is computed once per arm/grid/settings and cached. In a scene with obstacles
  a direction that failed in the empty scene fails again, and one whose cached pre-grasp, approach and
  path stay collision-free among the obstacles is ``ok`` with that path, with no new planning. Only the
  remaining (cell, direction) pairs are evaluated from scratch.

Determinism: every (cell, direction, attempt) seeds OMPL from ``(seed, ix, iy, k, attempt)``, and a
query's budget is a number of RRT-Connect iterations (``planning_iterations``; the wall-clock
``planning_time`` is only a safety net), so the map depends neither on the number of workers, nor on
the order of evaluation, nor on how loaded the machine is.

Lengths are metres, angles radians.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import zipfile
import zlib
from dataclasses import asdict, dataclass, field
from typing import Iterable

import numpy as np

from .arm.collision import CollisionChecker, env_objects
from .arm.ik import AnalyticIK
from .arm.model import HOME_Q, ArmModel, load_arm
from .arm.spheres import SphereCover, SphereScene, SweptSpheres, segments_clear, swept_aabb, sweep_bounds
from .grasps import N_DIRECTIONS, approach_directions, approach_offsets, grasp_poses
from .planning import Planner, PlannerOptions

#: Status of one (cell, direction), as written to ``grasps.jsonl``.
STATUSES = ("ok", "unreachable", "in_collision", "approach_blocked", "no_path")
OK, UNREACHABLE, IN_COLLISION, APPROACH_BLOCKED, NO_PATH = range(5)
#: Bump when the engine's answer for the same inputs changes: it invalidates cached empty maps.
ENGINE_VERSION = 3


@dataclass(frozen=True)
class ExactOptions:
    """Settings of the exact engine; every length in metres, every angle in radians."""

    standoff: float = 0.10  # m, pre-grasp distance back along the approach direction
    approach_step: float = 0.01  # m, spacing of the IK/collision checks along the straight approach
    padding: float = 0.01  # m, safety margin added to every environment object
    max_approach_joint_step: float = 0.25  # rad, largest joint jump between approach steps (else a branch switch)
    home_ee_xyz: tuple[float, float, float] = (0.30, 0.0, 0.42)  # m, home EE position, base frame turned toward the cup
    planning_iterations: int = 1500  # RRT-Connect iterations of one query (the deterministic budget)
    planning_time: float = 5.0  # s, wall-clock cap of one query (a safety net; the iteration budget binds first)
    max_joint_step: float = 0.01  # rad, joint-space distance between two validity checks along a motion
    max_plan_attempts: int = 2  # IK branches planned for per direction
    straight_line_first: bool = True  # try the straight joint-space segment before RRT-Connect
    continuous_window: float = 2 * np.pi  # rad, planning range of joints 1, 4, 6 (±2π in the URDF), centred on home; 0 = full range

    def planner(self) -> PlannerOptions:
        """The OMPL settings these options imply."""
        return PlannerOptions(planning_time=self.planning_time, max_joint_step=self.max_joint_step,
                              max_iterations=self.planning_iterations)

    def to_dict(self) -> dict:
        """Plain JSON-able dict."""
        d = asdict(self)
        d["home_ee_xyz"] = list(self.home_ee_xyz)
        return d


@dataclass
class GraspRecord:
    """The outcome of one (cell, direction): status, pre-grasp configuration and path (``ok`` only)."""

    ix: int
    iy: int
    direction: int
    status: int
    q: np.ndarray | None = None
    path: np.ndarray | None = None
    approach: np.ndarray | None = None  # (ok only) configurations along the straight approach, pre-grasp first

    def to_json(self, base_world: Iterable[float]) -> dict:
        """The ``grasps.jsonl`` line."""
        out = {
            "ix": self.ix,
            "iy": self.iy,
            "base_world": [round(float(v), 6) for v in base_world],
            "direction": self.direction,
            "status": STATUSES[self.status],
        }
        if self.status == OK:
            out["q"] = [float(v) for v in self.q]
            out["path"] = [[float(v) for v in row] for row in self.path]
        return out


@functools.lru_cache(maxsize=1)
def shared_arm() -> ArmModel:
    """One arm model per process (building the convex hulls takes ~0.6 s); checkers copy its geometry."""
    return load_arm()


def task_seed(seed: int, ix: int, iy: int, k: int, attempt: int) -> int:
    """Seed of one planning query, independent of worker count and evaluation order."""
    ss = np.random.SeedSequence([int(seed) & 0xFFFFFFFF, ix, iy, k, attempt])
    return int(ss.generate_state(1)[0])


def _rz(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


class CellEvaluator:
    """Evaluates the 17 directions at any base position of one scene (one per worker process)."""

    def __init__(self, scene, options: ExactOptions = ExactOptions(), arm: ArmModel | None = None):
        self.scene = scene
        self.options = options
        self.arm = arm if arm is not None else shared_arm()
        self.ik = AnalyticIK(self.arm.model, self.arm.ee_frame_id)
        objects = env_objects(scene, options.padding)
        self.checker = CollisionChecker(self.arm, objects)
        # For re-checking cached empty-scene motions: the obstacles alone (self, table and cup were
        # already checked in the empty scene), swept spheres first, coal only near contact.
        self.obstacle_objects = [o for o in objects if o.kind == "obstacle"]
        self.obstacle_checker = CollisionChecker(self.arm, self.obstacle_objects, self_collision=False)
        self.cover = SphereCover.from_arm(self.arm)
        self.sweep_L = sweep_bounds(self.cover, self.arm.model)
        self.objects = objects
        self.set_base(np.array([0.0, 0.0, scene.base_height]))
        self.planner = Planner(self.checker.is_valid, self.arm.lower, self.arm.upper, options.planner())
        self._planner_home: np.ndarray | None = None
        t = scene.target
        self.p_grasp_world = np.array([t.position[0], t.position[1], scene.table.height + t.height / 2])
        self.approach_offsets = approach_offsets(options.standoff, options.approach_step)

    # -- geometry ------------------------------------------------------------------------------------
    def set_base(self, p_base_world: np.ndarray) -> None:
        """Put the arm base at ``p_base_world`` (m) for every checker of this evaluator."""
        self.checker.set_base(p_base_world)
        self.obstacle_checker.set_base(p_base_world)
        W = self.checker.world_T_base
        j = self.cover.joint
        self.swept_obstacles = SweptSpheres(self.cover, self.sweep_L,
                                            SphereScene.from_objects(self.obstacle_objects, W, j))

    def base_world(self, x: float, y: float) -> np.ndarray:
        """World position (m) of the arm base at grid cell centre (x, y)."""
        return np.array([x, y, self.scene.base_height])

    def bearing_to_base(self, p_base_world: np.ndarray) -> float:
        """Azimuth (rad) of the base seen from the cup."""
        d = p_base_world[:2] - self.p_grasp_world[:2]
        return float(np.arctan2(d[1], d[0]))

    def home(self, p_base_world: np.ndarray) -> np.ndarray | None:
        """The home configuration at this base: upper arm up, forearm toward the cup, hand pointing down.

        Defined by its EE pose in the base frame turned toward the cup, so that the map is invariant
        under rotations about the cup; the IK branch with the upper arm nearest vertical that is
        collision-free. None if every branch collides (e.g. an obstacle on the base).
        """
        if not np.array_equal(self.checker.world_T_base.translation, p_base_world):
            self.set_base(p_base_world)
        d = self.p_grasp_world[:2] - p_base_world[:2]
        yaw = float(np.arctan2(d[1], d[0]))
        Rz = _rz(yaw)
        T = np.eye(4)
        R_down = np.column_stack([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])
        T[:3, :3] = Rz @ R_down
        T[:3, 3] = Rz @ np.asarray(self.options.home_ee_xyz)
        sol = self.ik.solve(T, q_ref=HOME_Q)
        order = np.argsort(np.abs(sol.q[0, :, 1] - np.pi) + 0.01 * np.abs(sol.q[0, :, 2] - HOME_Q[2]))
        for b in order:
            if sol.ok[0, b] and not self.checker.in_collision(sol.q[0, b]):
                return sol.q[0, b].copy()
        return None

    # -- the four checks -------------------------------------------------------------------------------
    def approach_configs(self, sol_q: np.ndarray, sol_ok: np.ndarray, k: int, b: int) -> np.ndarray | None:
        """Configurations along the approach of direction k, following branch b (None if it breaks)."""
        q_prev = sol_q[k, 0, b]
        out = [q_prev]
        for s in range(1, sol_q.shape[1]):
            cand = sol_ok[k, s]
            if not cand.any():
                return None
            dist = np.where(cand, np.linalg.norm(sol_q[k, s] - q_prev, axis=-1), np.inf)
            j = int(np.argmin(dist))
            if dist[j] > self.options.max_approach_joint_step:
                return None
            q_prev = sol_q[k, s, j]
            out.append(q_prev)
        return np.array(out)

    def approach_free(self, configs: np.ndarray) -> bool:
        """The straight approach (all but the pre-grasp itself) touches nothing but the cup."""
        return not any(self.checker.in_collision(q, ignore_target=True) for q in configs[1:])

    def segment_free(self, a: np.ndarray, b: np.ndarray) -> bool:
        """The straight joint-space segment a → b (ends excluded) is collision-free every ``max_joint_step``.

        Single configurations go to coal directly: for one segment at a time the NumPy sphere test
        costs more than it saves (measured); it pays off when many motions are checked at once
        (:meth:`recheck`).
        """
        n = max(1, int(np.ceil(np.linalg.norm(b - a) / self.options.max_joint_step)))
        for t in np.linspace(0.0, 1.0, n + 1)[1:-1]:
            if self.checker.in_collision(a + t * (b - a)):
                return False
        return True

    def solve_cell(self, p_base_world: np.ndarray, home: np.ndarray | None = None):
        """IK of the pre-grasp and every approach step of all 17 directions: (q, ok) arrays.

        Wide joints take the value nearest ``home`` (default :data:`HOME_Q`)."""
        T_world = grasp_poses(self.p_grasp_world, self.bearing_to_base(p_base_world), self.options.standoff,
                              self.approach_offsets)
        T_base = T_world.copy()
        T_base[..., :3, 3] -= p_base_world
        sol = self.ik.solve(T_base.reshape(-1, 4, 4), q_ref=HOME_Q if home is None else home)
        shape = (N_DIRECTIONS, len(self.approach_offsets))
        return sol.q.reshape(*shape, -1, 6), sol.ok.reshape(*shape, -1)

    def evaluate(self, ix: int, iy: int, p_base_world: np.ndarray, seed: int,
                 directions: Iterable[int] | None = None, home: np.ndarray | None = None) -> list[GraspRecord]:
        """Evaluate ``directions`` (default all 17) from scratch at this base."""
        self.set_base(p_base_world)
        ks = list(range(N_DIRECTIONS)) if directions is None else list(directions)
        home = self.home(p_base_world) if home is None else home
        sol_q, sol_ok = self.solve_cell(p_base_world, home)
        records = []
        for k in ks:
            records.append(self._evaluate_direction(ix, iy, k, sol_q, sol_ok, home, seed))
        return records

    def _evaluate_direction(self, ix, iy, k, sol_q, sol_ok, home, seed) -> GraspRecord:
        branches = np.nonzero(sol_ok[k, 0])[0]
        if len(branches) == 0:
            return GraspRecord(ix, iy, k, UNREACHABLE)
        ref = home if home is not None else HOME_Q
        branches = sorted(branches, key=lambda b: float(np.linalg.norm(sol_q[k, 0, b] - ref)))
        status = IN_COLLISION
        attempts = 0
        for b in branches:
            q_pre = sol_q[k, 0, b]
            if self.checker.in_collision(q_pre):
                continue
            status = max(status, APPROACH_BLOCKED)
            configs = self.approach_configs(sol_q, sol_ok, k, b)
            if configs is None or not self.approach_free(configs):
                continue
            status = NO_PATH
            if home is None or attempts >= self.options.max_plan_attempts:
                continue
            if self.options.straight_line_first and self.segment_free(home, q_pre):
                return GraspRecord(ix, iy, k, OK, q_pre.copy(), np.array([home, q_pre]), configs)
            path = self._planner_for(home).plan(home, q_pre, seed=task_seed(seed, ix, iy, k, attempts))
            attempts += 1
            if path is not None:
                return GraspRecord(ix, iy, k, OK, q_pre.copy(), path, configs)
        return GraspRecord(ix, iy, k, status)

    def planning_bounds(self, home: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Joint bounds (rad) of the planning space: the URDF limits, with the wide joints (1, 4, 6)
        narrowed to ``continuous_window`` around ``home`` (IK returns their values nearest home)."""
        lo, hi = self.arm.lower.copy(), self.arm.upper.copy()
        w = self.options.continuous_window
        if w > 0:
            wide = (hi - lo) > w
            lo[wide] = np.maximum(lo[wide], home[wide] - w / 2)
            hi[wide] = np.minimum(hi[wide], home[wide] + w / 2)
        return lo, hi

    def _planner_for(self, home: np.ndarray) -> Planner:
        if self._planner_home is None or not np.array_equal(self._planner_home, home):
            self.planner.close()
            lo, hi = self.planning_bounds(home)
            self.planner = Planner(self.checker.is_valid, lo, hi, self.options.planner())
            self._planner_home = home.copy()
        return self.planner

    def recheck(self, ix: int, iy: int, p_base_world: np.ndarray, cached: list[GraspRecord], seed: int) -> list[GraspRecord]:
        """Evaluate a cell given its empty-scene records (Eq. 1): failures stay, surviving paths are reused.

        A cached ``ok`` survives when its pre-grasp, its approach configurations and its path (at
        ``max_joint_step`` resolution) stay clear of the obstacles; the rest is evaluated from scratch.
        The cached home (every path's first configuration) is the home here too unless an obstacle
        touches it: the branches :meth:`home` tried before it collided in the empty scene already.
        """
        self.set_base(p_base_world)
        oks = [r for r in cached if r.status == OK]
        home_here = None
        if oks:
            cached_home = oks[0].path[0]
            home_here = cached_home if not self.obstacle_checker.in_collision(cached_home) else self.home(p_base_world)
        out: list[GraspRecord | None] = [None] * len(cached)
        todo, redo = [], []
        for i, rec in enumerate(cached):
            if rec.status != OK:
                out[i] = GraspRecord(ix, iy, rec.direction, rec.status)
            elif home_here is None:
                out[i] = GraspRecord(ix, iy, rec.direction, NO_PATH)
            elif not np.array_equal(rec.path[0], home_here):
                redo.append(i)  # another home here: evaluate afresh
            else:
                todo.append(i)
        if todo:
            seg_a, seg_b, owner = [], [], []
            boxes = self.swept_obstacles.scene.aabbs()
            for i in todo:
                rec = cached[i]
                if not self._may_meet(rec, boxes):
                    out[i] = GraspRecord(ix, iy, rec.direction, OK, rec.q, rec.path, rec.approach)
                    continue  # the motion's swept box misses every obstacle's box: clear
                pts = np.vstack([rec.approach, rec.path])
                seg_a += [pts, rec.path[:-1]]
                seg_b += [pts, rec.path[1:]]
                owner += [i] * (len(pts) + len(rec.path) - 1)
            if owner:
                clear = segments_clear(np.vstack(seg_a), np.vstack(seg_b), self.swept_obstacles.maybe_hit,
                                       self.options.max_joint_step, self.obstacle_checker.in_collision)
                owner = np.array(owner)
                for i in sorted(set(owner.tolist())):
                    if clear[owner == i].all():
                        rec = cached[i]
                        out[i] = GraspRecord(ix, iy, rec.direction, OK, rec.q, rec.path, rec.approach)
                    else:
                        redo.append(i)
        if redo:
            redo.sort()
            fresh = self.evaluate(ix, iy, p_base_world, seed, [cached[i].direction for i in redo], home=home_here)
            for i, rec in zip(redo, fresh):
                out[i] = rec
        return out  # type: ignore[return-value]

    def _may_meet(self, rec: GraspRecord, boxes: np.ndarray) -> bool:
        """Whether the box swept by the record's motions (approach and path) meets an obstacle's box.

        The swept box depends only on the (cached) motion, so it is kept per record object.
        """
        box = getattr(rec, "_swept_box", None)
        if box is None:
            pts = np.vstack([rec.approach, rec.path])
            box = swept_aabb(self.cover, self.sweep_L, np.vstack([pts, rec.path[:-1]]), np.vstack([pts, rec.path[1:]]))
            object.__setattr__(rec, "_swept_box", box)
        return bool(np.any(np.all((box[0] <= boxes[:, 1]) & (boxes[:, 0] <= box[1]), axis=1)))

    def close(self) -> None:
        """Release OMPL objects."""
        self.planner.close()


# ---------------------------------------------------------------------------------------------------
# The map: every cell, in parallel, with the empty-scene cache.
# ---------------------------------------------------------------------------------------------------

def reach_bound(ik: AnalyticIK, standoff: float) -> float:
    """An upper bound (m) on the distance from the shoulder point to a reachable grasp point."""
    w3, r3 = ik.axes[2], ik.points[2]
    u = ik.p_wrist0 - r3
    v = ik.p_shoulder - r3
    arm = np.linalg.norm(u - (u @ w3) * w3) + np.linalg.norm(v - (v @ w3) * w3) + abs((u - v) @ w3)
    return float(arm + np.linalg.norm(ik.wrist_in_ee) + standoff + 1e-3)


@dataclass
class ExactResult:
    """An exact map, its per-(cell, direction) records and where its empty-scene reference came from."""

    map: "ErsMap"
    records: list[GraspRecord]
    empty_cdgt: np.ndarray
    empty_from_cache: bool
    base_z: float

    def grasps_jsonl(self) -> str:
        """The ``grasps.jsonl`` text: one line per evaluated (cell, direction)."""
        x, y = self.map.x, self.map.y
        lines = [json.dumps(r.to_json((x[r.ix], y[r.iy], self.base_z)), separators=(",", ":")) for r in self.records]
        return "\n".join(lines) + ("\n" if lines else "")


_WORKER: dict = {}


def die_with_parent() -> None:
    """In a worker process: ask Linux to end it when its parent dies (a ``kill -9`` of the main
    process would otherwise leave the workers running, orphaned). A no-op elsewhere."""
    import signal
    import sys

    if not sys.platform.startswith("linux"):
        return
    try:
        import ctypes

        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        libc.prctl(1, int(signal.SIGKILL), 0, 0, 0)  # PR_SET_PDEATHSIG
    except OSError:
        return
    if os.getppid() == 1:  # the parent died before the request took effect
        os._exit(1)


def _worker_init(scene_dict: dict, options_dict: dict, in_pool: bool = False) -> None:
    from .planning import set_ompl_log_level

    if in_pool:
        die_with_parent()
    from .scene import scene_from_dict

    set_ompl_log_level("none")
    opts = dict(options_dict)
    opts["home_ee_xyz"] = tuple(opts["home_ee_xyz"])
    _WORKER["ev"] = CellEvaluator(scene_from_dict(scene_dict), ExactOptions(**opts))


def _worker_cell(task):
    ix, iy, x, y, seed, cached = task
    ev: CellEvaluator = _WORKER["ev"]
    p = ev.base_world(x, y)
    recs = ev.evaluate(ix, iy, p, seed) if cached is None else ev.recheck(ix, iy, p, cached, seed)
    return ix, iy, recs


def _run_cells(scene, options: ExactOptions, tasks: list, workers: int, progress, desc: str) -> dict:
    """Run ``tasks`` (see ``_worker_cell``) on ``workers`` processes; {(ix, iy): [records]}."""
    from tqdm import tqdm

    out: dict = {}
    bar = tqdm(total=len(tasks), desc=desc, unit="cell", disable=not progress, file=__import__("sys").stderr,
               dynamic_ncols=True, leave=False)
    try:
        if workers <= 1 or len(tasks) <= 1:
            _worker_init(scene.to_dict(), options.to_dict())
            try:
                for t in tasks:
                    ix, iy, recs = _worker_cell(t)
                    out[(ix, iy)] = recs
                    bar.update()
            finally:
                _WORKER.pop("ev").close()
        else:
            import multiprocessing as mp
            from concurrent.futures import ProcessPoolExecutor

            with ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn"),
                                     initializer=_worker_init,
                                     initargs=(scene.to_dict(), options.to_dict(), True)) as pool:
                for ix, iy, recs in pool.map(_worker_cell, tasks, chunksize=1):
                    out[(ix, iy)] = recs
                    bar.update()
    finally:
        bar.close()
    return out


def default_cache_dir() -> "os.PathLike":
    """Where computed empty-scene maps are kept: ``$ERS_CACHE_DIR`` or ``~/.cache/ease_of_reach``."""
    from pathlib import Path

    env = os.environ.get("ERS_CACHE_DIR")
    return Path(env) if env else Path.home() / ".cache" / "ease_of_reach"


def empty_key(scene, options: ExactOptions, seed: int) -> str:
    """Identity of an empty-scene map: what it depends on, hashed (target-relative, so position-free)."""
    from .arm.model import urdf_text

    ident = {
        "engine": ENGINE_VERSION,
        "urdf": hashlib.sha256(urdf_text().encode()).hexdigest(),
        "options": options.to_dict(),
        "grid": {"cells": scene.grid.cells, "spacing": scene.grid.spacing},
        "target": {"radius": scene.target.radius, "height": scene.target.height},
        "base_above_table": round(scene.base_height - scene.table.height, 9),
        "seed": int(seed),
    }
    return hashlib.sha256(json.dumps(ident, sort_keys=True).encode()).hexdigest()[:20]


def _save_empty(path, n: int, recs: dict, key: str) -> None:
    """Write the empty scene's records as ``.npz`` (no objects): statuses, configurations, ragged paths
    and the approach configurations of every ``ok`` record."""
    status = np.full((n, n, N_DIRECTIONS), UNREACHABLE, dtype=np.int8)
    q = np.full((n, n, N_DIRECTIONS, 6), np.nan)
    index = np.zeros((n, n, N_DIRECTIONS, 2), dtype=np.int64)
    aindex = np.zeros((n, n, N_DIRECTIONS, 2), dtype=np.int64)
    chunks, achunks, offset, aoffset = [], [], 0, 0
    for (ix, iy), rows in sorted(recs.items(), key=lambda kv: (kv[0][1], kv[0][0])):
        for r in rows:
            status[iy, ix, r.direction] = r.status
            if r.status == OK:
                q[iy, ix, r.direction] = r.q
                index[iy, ix, r.direction] = (offset, len(r.path))
                chunks.append(r.path)
                offset += len(r.path)
                aindex[iy, ix, r.direction] = (aoffset, len(r.approach))
                achunks.append(r.approach)
                aoffset += len(r.approach)
    paths = np.concatenate(chunks) if chunks else np.zeros((0, 6))
    approach = np.concatenate(achunks) if achunks else np.zeros((0, 6))
    from pathlib import Path

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + f".{os.getpid()}.tmp.npz")
    np.savez_compressed(tmp, key=np.array(key), status=status, q=q, index=index, paths=paths,
                        approach_index=aindex, approach=approach)
    os.replace(tmp, path)


def _load_empty(path, n: int, key: str) -> dict | None:
    """The records written by :func:`_save_empty`, or None if the file is not a valid cache for ``key``."""
    try:
        with np.load(path, allow_pickle=False) as z:
            if str(z["key"]) != key or z["status"].shape != (n, n, N_DIRECTIONS):
                return None
            status, q, index, paths = z["status"], z["q"], z["index"], z["paths"]
            aindex, approach = z["approach_index"], z["approach"]
    except (OSError, KeyError, ValueError, EOFError, zipfile.BadZipFile, zlib.error):
        return None  # a truncated, foreign or older-format file is a cache miss
    out = {}
    for iy in range(n):
        for ix in range(n):
            rows = []
            for k in range(N_DIRECTIONS):
                s = int(status[iy, ix, k])
                if s == OK:
                    a, m = index[iy, ix, k]
                    b, l = aindex[iy, ix, k]
                    rows.append(GraspRecord(ix, iy, k, s, q[iy, ix, k].copy(), paths[a:a + m].copy(),
                                            approach[b:b + l].copy()))
                else:
                    rows.append(GraspRecord(ix, iy, k, s))
            out[(ix, iy)] = rows
    return out


def packaged_empty_dir():
    """The folder of empty-scene maps shipped with the package."""
    from importlib.resources import files

    return files("ease_of_reach") / "data" / "empty"


def empty_records(scene, options: ExactOptions, seed: int, workers: int, progress: bool,
                  cache_dir=None, use_cache: bool = True, packaged: bool = True) -> tuple[dict, bool]:
    """The empty scene's records per cell, from the shipped (``packaged``) or user cache, or computed
    (and then cached)."""
    from pathlib import Path

    n = scene.grid.cells
    key = empty_key(scene, options, seed)
    name = f"empty-{key}.npz"
    if use_cache:
        folders = [Path(str(packaged_empty_dir()))] if packaged else []
        folders.append(Path(cache_dir) if cache_dir else default_cache_dir())
        for folder in folders:
            recs = _load_empty(folder / name, n, key) if (folder / name).is_file() else None
            if recs is not None:
                return recs, True
    empty = scene.empty()
    x, y = empty.grid_xy()
    tasks = _cell_tasks(empty, options, x, y, seed, None)
    recs = _run_cells(empty, options, tasks, workers, progress, "empty scene")
    recs = _fill_unreachable(recs, n)
    if use_cache:
        _save_empty((Path(cache_dir) if cache_dir else default_cache_dir()) / name, n, recs, key)
    return recs, False


def _fill_unreachable(recs: dict, n: int) -> dict:
    for iy in range(n):
        for ix in range(n):
            recs.setdefault((ix, iy), [GraspRecord(ix, iy, k, UNREACHABLE) for k in range(N_DIRECTIONS)])
    return recs


def _cell_tasks(scene, options, x, y, seed, cached: dict | None) -> list:
    """One task per cell that might reach the cup (others are unreachable without IK)."""
    from .arm.model import kinematic_model, EE_FRAME

    model = kinematic_model()
    ik = AnalyticIK(model, model.getFrameId(EE_FRAME))
    bound = reach_bound(ik, options.standoff)
    t = scene.target
    p_grasp = np.array([t.position[0], t.position[1], scene.table.height + t.height / 2])
    tasks = []
    for iy, yy in enumerate(y):
        for ix, xx in enumerate(x):
            shoulder = np.array([xx, yy, scene.base_height]) + ik.p_shoulder
            if np.linalg.norm(p_grasp - shoulder) > bound:
                continue
            rows = None
            if cached is not None:
                rows = cached[(ix, iy)]
                if all(r.status != OK for r in rows):
                    continue  # Eq. 1: nothing to re-check
            tasks.append((ix, iy, float(xx), float(yy), int(seed), rows))
    return tasks


def compute_exact(scene, options: ExactOptions = ExactOptions(), seed: int = 0, workers: int | None = None,
                  progress: bool = False, cache_dir=None, use_cache: bool = True,
                  packaged: bool = True) -> ExactResult:
    """CDGT and ERS_act (Eq. 2) of ``scene`` over its grid; see the module docstring for the method.

    ``workers``: processes (default: all cores); ``progress``: a bar on stderr; ``cache_dir``: where
    empty-scene maps are cached (default :func:`default_cache_dir`); ``use_cache=False`` neither reads
    nor writes a cache; ``packaged=False`` ignores the empty maps shipped with the package.
    """
    import time

    from .grid import ErsMap, ers_from_cdgt

    t0 = time.perf_counter()
    workers = workers or os.cpu_count() or 1
    n = scene.grid.cells
    x, y = scene.grid_xy()
    empty, from_cache = empty_records(scene, options, seed, workers, progress, cache_dir, use_cache, packaged)
    if scene.obstacles:
        tasks = _cell_tasks(scene, options, x, y, seed, empty)
        recs = dict(empty)  # cells with nothing to re-check keep their empty-scene records (Eq. 1)
        recs.update(_run_cells(scene, options, tasks, workers, progress, "scene"))
    else:
        recs = empty
    records = []
    cdgt = np.zeros((n, n), dtype=int)
    empty_cdgt = np.zeros((n, n), dtype=int)
    for iy in range(n):
        for ix in range(n):
            for r in recs[(ix, iy)]:
                records.append(r)
                cdgt[iy, ix] += r.status == OK
            empty_cdgt[iy, ix] = sum(r.status == OK for r in empty[(ix, iy)])
    cmax = int(empty_cdgt.max())
    m = ErsMap(
        kind="exact", x=x, y=y, ers=ers_from_cdgt(cdgt, cmax), cdgt=cdgt, cdgt_max_empty=cmax,
        directions=approach_directions(), seconds=time.perf_counter() - t0,
        meta={"seed": int(seed), "options": options.to_dict(), "scene": scene.to_dict(),
              "statuses": list(STATUSES), "empty_from_cache": from_cache, "workers": workers,
              "engine_version": ENGINE_VERSION},
    )
    return ExactResult(m, records, empty_cdgt, from_cache, scene.base_height)
