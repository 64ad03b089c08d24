"""``ers view``: an interactive 3-D page of a scene, served by viser on a loopback address.

What the page shows (world frame, z up, metres):

* the table top (a thin box at ``table.height`` over the table's footprint, or a 2 m square centred on
  the cup when the footprint is unknown), the cup (cylinder) and the obstacles (boxes, cylinders and
  meshes, draggable; point clouds as their points, fixed where the scan saw them);
* the ERS estimate over the scene's grid of arm base positions, as a coloured mesh of cells on the
  table plane (colormap ``jet``: blue low, red high);
* the wheelchair footprint at the pose chosen by :func:`ease_of_reach.placement.place` (a translucent
  flat box on the floor and its outline at the arm base height), and the arm base;
* the scene's arm with its real visual meshes (``.dae`` loaded by trimesh + pycollada) at the arm base, in the
  pre-grasp configuration of each feasible direction (computed once at start-up by the exact engine,
  in a background thread), with a dropdown to step through them;
* the 17 approach directions as arrows at the cup, coloured after an exact check (green ok, red not).

Every obstacle has a transform gizmo (drag it on the table) and number inputs (position, size, yaw);
on a change the estimate and the placement are recomputed (about a millisecond and some tens of
milliseconds) and the heat map and the wheelchair are updated live. The "Exact check" button runs the
exact engine at the current arm base and lists each direction's status.

:func:`serve` refuses to listen beyond loopback unless ``allow_remote=True``, and checks every request's
handshake (:class:`_Gate`): on loopback the ``Host`` must name the loopback address and port it serves
(no DNS rebinding), and a websocket's ``Origin``, when the browser sends one, must be that same address
(no other web page the user opens can drive the viewer); with ``allow_remote`` the websocket must also
carry the token printed at start (``?token=`` in the page's address, kept as a cookie by the page).
"""

from __future__ import annotations

import ipaddress
import socket
import threading
import time
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from .errors import ErsError

__all__ = ["serve", "Viewer", "page_url", "is_loopback_host", "jet_colors"]

TABLE_THICKNESS = 0.03  # m, drawn thickness of the table top
HEATMAP_LIFT = 0.004  # m, the heat map floats this much above the table top (no z-fighting)
ARROW_LENGTH = 0.12  # m, drawn length of the direction arrows

_GREY = (150, 150, 150)
_OK = (40, 190, 60)
_BAD = (220, 40, 40)


def is_loopback_host(host: str) -> bool:
    """True if ``host`` names only loopback addresses (127.0.0.0/8, ::1, or 'localhost')."""
    if host in ("localhost", "localhost.localdomain"):
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        pass
    try:  # a name: every address it resolves to must be loopback
        infos = socket.getaddrinfo(host, None)
    except OSError:
        return False
    addrs = {info[4][0] for info in infos}
    return bool(addrs) and all(ipaddress.ip_address(a.split("%")[0]).is_loopback for a in addrs)


def jet_colors(values: np.ndarray, vmin: float = 0.0, vmax: float = 1.0) -> np.ndarray:
    """RGB uint8 colours (..., 3) of ``values`` under matplotlib's ``jet`` colormap over [vmin, vmax]."""
    from matplotlib import colormaps

    v = np.clip((np.asarray(values, float) - vmin) / max(vmax - vmin, 1e-12), 0.0, 1.0)
    return (colormaps["jet"](v)[..., :3] * 255).round().astype(np.uint8)


def _wxyz_z(yaw: float) -> tuple[float, float, float, float]:
    """Quaternion (w, x, y, z) of a rotation by ``yaw`` about world z."""
    return (float(np.cos(yaw / 2)), 0.0, 0.0, float(np.sin(yaw / 2)))


def _yaw_of(wxyz) -> float:
    w, x, y, z = (float(v) for v in wxyz)
    return float(np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)))


def _rot_to_wxyz(R: np.ndarray) -> tuple[float, float, float, float]:
    import pinocchio as pin

    q = pin.Quaternion(np.asarray(R, float))  # coeffs are (x, y, z, w)
    return (float(q.w), float(q.x), float(q.y), float(q.z))


def heatmap_mesh(x: np.ndarray, y: np.ndarray, ers: np.ndarray, z: float):
    """A trimesh of one quad per grid cell at height ``z``, each coloured by its ERS (jet, 0..1)."""
    import trimesh

    dx = float(np.median(np.diff(x))) if len(x) > 1 else 0.1
    dy = float(np.median(np.diff(y))) if len(y) > 1 else 0.1
    X, Y = np.meshgrid(x, y)  # (ny, nx), matching ers[iy, ix]
    cx, cy = X.ravel(), Y.ravel()
    n = cx.size
    hx, hy = dx / 2, dy / 2
    corners = np.stack([np.stack([cx - hx, cy - hy], -1), np.stack([cx + hx, cy - hy], -1),
                        np.stack([cx + hx, cy + hy], -1), np.stack([cx - hx, cy + hy], -1)], 1)  # (n, 4, 2)
    verts = np.concatenate([corners.reshape(-1, 2), np.full((4 * n, 1), z)], 1)
    base = 4 * np.arange(n)[:, None]
    faces = np.concatenate([base + [0, 1, 2], base + [0, 2, 3]], 0)
    colors = jet_colors(np.asarray(ers, float).ravel())
    vcol = np.concatenate([np.repeat(colors, 4, axis=0), np.full((4 * n, 1), 255, np.uint8)], 1)
    mesh = trimesh.Trimesh(vertices=verts, faces=faces, process=False)
    mesh.visual = trimesh.visual.ColorVisuals(mesh, vertex_colors=vcol)
    return mesh


@dataclass
class _ArmVisual:
    """An arm's visual meshes (vertices in their geometry frame) and the pinocchio objects to pose them."""

    model: Any
    data: Any
    geom: Any
    gdata: Any
    meshes: list[tuple[str, np.ndarray, np.ndarray, tuple[int, int, int]]] = field(default_factory=list)

    @classmethod
    def load(cls, arm_name: str | None = None) -> "_ArmVisual":
        """The visual meshes of the arm ``arm_name`` (a scene's ``arm.name``; None: the default arm)."""
        import coal
        import pinocchio as pin
        import trimesh

        from .arm.model import get_arm

        arm = get_arm(arm_name)
        model = arm.kinematic_model
        geom = arm.geometry("visual")
        out = cls(model, model.createData(), geom, pin.GeometryData(geom))
        for i, go in enumerate(geom.geometryObjects):
            g = go.geometry
            if isinstance(g, coal.Box):  # primitives (e.g. a gripper's plates) have no mesh file
                tm = trimesh.creation.box(extents=2 * np.asarray(g.halfSide, float))
            elif isinstance(g, coal.Cylinder):
                tm = trimesh.creation.cylinder(radius=g.radius, height=2 * g.halfLength)
            elif isinstance(g, coal.Sphere):
                tm = trimesh.creation.icosphere(radius=g.radius)
            else:
                try:
                    tm = trimesh.load(go.meshPath, force="mesh")
                except Exception as exc:  # noqa: BLE001 - a mesh that trimesh cannot read
                    raise ErsError(f"{go.meshPath}: cannot load the arm's visual mesh ({exc}); "
                                   f"is pycollada installed?") from None
                tm.vertices = np.asarray(tm.vertices, float) * np.asarray(go.meshScale, float)
            v = np.asarray(tm.vertices, float)
            c = np.asarray(go.meshColor, float)[:3]
            c = tuple(int(round(255 * (0.25 + 0.75 * float(ci)))) for ci in c)  # a little lighter
            out.meshes.append((f"g{i:02d}_{go.name}", v.astype(np.float32), np.asarray(tm.faces, np.uint32), c))
        return out

    def poses(self, q: np.ndarray, base_world: np.ndarray) -> list[tuple[tuple, tuple]]:
        """World (wxyz, position) of every visual geometry at configuration ``q``."""
        import pinocchio as pin

        pin.forwardKinematics(self.model, self.data, np.asarray(q, float))
        pin.updateGeometryPlacements(self.model, self.data, self.geom, self.gdata)
        out = []
        for M in self.gdata.oMg:
            out.append((_rot_to_wxyz(M.rotation), tuple(float(v) for v in (M.translation + base_world))))
        return out


class Viewer:
    """The state behind one served page: the scene, the viser handles, and the callbacks."""

    def __init__(self, server, scene, seed: int = 0, exact_at_start: bool = True,
                 log: Callable[[str], None] | None = None, model=None):
        """``model``: the estimator (or model file's estimator) of the heat map and the placement
        (default: the one shipped for the scene's arm)."""
        from .estimate import estimator

        self.server = server
        self.scene = scene
        self.model = estimator(model, scene=scene)
        self.seed = seed
        self.log = log or (lambda msg: None)
        self.lock = threading.RLock()
        self.node_names: set[str] = set()
        self.clients_seen = 0
        self.camera_updates = 0
        self.updates = 0  # how many estimate/placement rounds were drawn on the page
        self.edits = 0  # how many obstacle changes were accepted
        self.placement = None
        self.ers_map = None
        #: a scene of several targets: the maps the "Map" dropdown offers, by its labels (else None)
        self.target_maps: dict | None = None
        self.base_world: np.ndarray | None = None
        self.records: list | None = None  # GraspRecords of the last exact run
        self.exact_scene = None  # the scene those records belong to
        self.exact_done = threading.Event()
        self.arm_ready = threading.Event()
        self.arm: _ArmVisual | None = None
        self.arm_handles: list = []
        self._shown = 0  # the value of ``edits`` whose scene the page shows
        self._changed = threading.Condition(self.lock)  # notified on an edit, a drawn round, close()
        self._closed = False
        self._syncing = False  # True while GUI values are set programmatically
        self.obstacle_gui: list[dict[str, Any]] = []
        self.gizmos: list = []
        self.obstacle_handles: list = []

        server.on_client_connect(self._on_connect)
        self._build_static()
        self._build_obstacles()
        self._build_gui()
        self.recompute()
        self._worker = threading.Thread(target=self._update_loop, name="ers-view-update", daemon=True)
        self._worker.start()
        self._arm_thread = threading.Thread(target=self._load_arm_and_exact, args=(exact_at_start,),
                                            name="ers-view-arm", daemon=True)
        self._arm_thread.start()

    # -- bookkeeping ---------------------------------------------------------------------------------
    def _name(self, name: str) -> str:
        self.node_names.add(name)
        return name

    def _on_connect(self, client) -> None:
        with self.lock:
            self.clients_seen += 1
        self.log(f"client connected ({self.clients_seen} so far)")

        @client.camera.on_update
        def _(_cam) -> None:
            with self.lock:
                first = self.camera_updates == 0
                self.camera_updates += 1
            if first:
                self.log("client camera reported (the 3-D view is live)")


    # -- static geometry ------------------------------------------------------------------------------
    def _build_static(self) -> None:
        s = self.server.scene
        s.set_up_direction("+z")
        sc = self.scene
        # A good first view: from behind and beside the arm's side of the table, looking at the cup.
        look = np.array([sc.target.position[0], sc.target.position[1], sc.table.height])
        cam = self.server.initial_camera
        cam.up = (0.0, 0.0, 1.0)
        cam.look_at = tuple(float(v) for v in look)
        cam.position = tuple(float(v) for v in look + np.array([-1.5, -1.3, 1.1]))
        h = sc.table.height
        s.add_grid(self._name("/floor"), width=4.0, height=4.0, cell_size=0.25,
                   position=(float(sc.target.position[0]), float(sc.target.position[1]), 0.0))
        fp = sc.table.footprint
        if fp is not None:
            center, size, yaw = fp.center, fp.size, fp.yaw
        else:
            center, size, yaw = sc.target.position, (2.0, 2.0), 0.0
        s.add_box(self._name("/table"), color=(196, 160, 120),
                  dimensions=(float(size[0]), float(size[1]), TABLE_THICKNESS),
                  position=(float(center[0]), float(center[1]), h - TABLE_THICKNESS / 2), wxyz=_wxyz_z(yaw))
        for k, t in enumerate(sc.targets):  # the primary is /cup, the others /targets/<k>
            name = self._name("/cup" if k == 0 else f"/targets/{k}")
            if t.shape == "box":
                s.add_box(name, color=(250, 250, 250), dimensions=tuple(float(v) for v in t.size),
                          position=(float(t.position[0]), float(t.position[1]), h + t.height / 2), wxyz=_wxyz_z(t.yaw))
            else:
                s.add_cylinder(name, radius=float(t.radius), height=float(t.height), color=(250, 250, 250),
                               position=(float(t.position[0]), float(t.position[1]), h + t.height / 2))
        self._draw_arrows(None)
        self._draw_room()

    def _draw_room(self, max_points: int = 20000) -> None:
        """The room map's walls (its occupied cells next to a free one, as points on the floor, every n-th
        of a large map) and the start's footprint, for a scene with a room or a start pose."""
        sc = self.scene
        if sc.room is not None:
            from scipy.ndimage import binary_dilation

            from .room import load_room_map

            room = load_room_map(sc.room.map)
            occ = np.asarray(room.occupied, dtype=bool)
            edge = occ & binary_dilation(~occ, structure=np.ones((3, 3), dtype=bool))
            i, j = np.nonzero(edge)
            step = max(1, int(np.ceil(len(i) / max_points)))
            x, y = room.to_world((j[::step] + 0.5) * room.resolution, (i[::step] + 0.5) * room.resolution)
            pts = np.column_stack([x, y, np.full(len(x), 0.02)]).astype(np.float32)
            self.server.scene.add_point_cloud(self._name("/room/walls"), points=pts, colors=(90, 90, 90),
                                              point_size=float(room.resolution))
        if sc.wheelchair.start is not None:
            from .placement import footprint_corners

            c = footprint_corners(sc, *sc.wheelchair.start)[0]
            loop = np.array([[[*c[k], 0.02], [*c[(k + 1) % 4], 0.02]] for k in range(4)], np.float32)
            self.server.scene.add_line_segments(self._name("/room/start"), loop, colors=(255, 140, 0), thickness=0.01)

    def _draw_path(self, path) -> None:
        """The drive path (n, 3) from the start to the chosen pose on the floor, or none."""
        s = self.server.scene
        if path is None or len(path) < 2:
            try:
                s.remove_by_name(self._name("/room/path"))
            except Exception:  # noqa: BLE001 - nothing drawn yet
                pass
            return
        P = np.column_stack([np.asarray(path)[:, :2], np.full(len(path), 0.03)]).astype(np.float32)
        s.add_line_segments(self._name("/room/path"), np.stack([P[:-1], P[1:]], 1), colors=(255, 140, 0),
                            thickness=0.02)

    def _draw_arrows(self, statuses: list[str] | None, scene=None) -> None:
        """The approach directions at ``scene``'s target (default: the primary), coloured by ``statuses``."""
        from .grasps import approach_directions, grasp_point

        scene = scene or self.scene
        t = scene.target
        p = grasp_point(scene)
        d = approach_directions()
        start = p - d * (t.footprint_radius + 0.02 + ARROW_LENGTH)
        end = p - d * (t.footprint_radius + 0.02)
        pts = np.stack([start, end], 1).astype(np.float32)
        if statuses is None:
            colors = np.tile(np.array(_GREY, np.uint8), (len(d), 1))
        else:
            colors = np.array([_OK if st == "ok" else _BAD for st in statuses], np.uint8)
        self.server.scene.add_arrows(self._name("/directions"), points=pts, colors=colors,
                                     shaft_radius=0.006, head_radius=0.014, head_length=0.03)

    def _build_obstacles(self) -> None:
        for i, _ in enumerate(self.scene.obstacles):
            self._draw_obstacle(i)
            ob = self.scene.obstacles[i]
            if ob.shape == "points":  # a scan is where the camera saw it: not draggable
                self.gizmos.append(None)
                continue
            gz = self.server.scene.add_transform_controls(
                self._name(f"/gizmo/{i}"), scale=0.25, active_axes=(True, True, False),
                disable_rotations=ob.shape not in ("box", "mesh"), disable_sliders=False,
                position=(float(ob.position[0]), float(ob.position[1]), self.scene.table.height + 0.005),
                wxyz=_wxyz_z(getattr(ob, "yaw", 0.0)))
            gz.on_update(lambda _e, i=i: self._on_gizmo(i))
            self.gizmos.append(gz)

    def _draw_obstacle(self, i: int) -> None:
        ob = self.scene.obstacles[i]
        h = self.scene.table.height
        s = self.server.scene
        name = self._name(f"/obstacles/{i}")
        if ob.shape == "box":
            handle = s.add_box(name, color=(70, 110, 200), dimensions=tuple(float(v) for v in ob.size),
                               position=(float(ob.position[0]), float(ob.position[1]), h + ob.size[2] / 2),
                               wxyz=_wxyz_z(ob.yaw))
        elif ob.shape == "cylinder":
            handle = s.add_cylinder(name, radius=float(ob.radius), height=float(ob.height), color=(230, 150, 40),
                                    position=(float(ob.position[0]), float(ob.position[1]), h + ob.height / 2))
        elif ob.shape == "mesh":
            g = ob.geometry()
            handle = s.add_mesh_simple(name, vertices=g.vertices.astype(np.float32), faces=g.faces.astype(np.uint32),
                                       color=(120, 170, 90), position=(float(ob.position[0]), float(ob.position[1]), h),
                                       wxyz=_wxyz_z(ob.yaw))
        else:
            pts = ob.geometry(h).points
            pts = pts[:: max(1, len(pts) // 50000)].astype(np.float32)
            handle = s.add_point_cloud(name, points=pts, colors=(150, 90, 200),
                                       point_size=float(ob.resolution) * 0.6)
        if i < len(self.obstacle_handles):
            self.obstacle_handles[i] = handle
        else:
            self.obstacle_handles.append(handle)

    # -- GUI -----------------------------------------------------------------------------------------
    def _build_gui(self) -> None:
        gui = self.server.gui
        self.status_md = gui.add_markdown("**ERS viewer** — computing the placement…")
        self.map_dropdown = None
        if len(self.scene.targets) > 1:  # which map the heat map shows; the exact check is that target's
            labels = ("combined", "minimum", *(f"target {k}" for k in range(len(self.scene.targets))))
            self.map_dropdown = gui.add_dropdown("Map", options=labels, initial_value="combined")
            self.map_dropdown.on_update(lambda _e: self._show_map())
        with gui.add_folder("Arm pre-grasp"):
            self.dir_dropdown = gui.add_dropdown("Direction", options=("home",), initial_value="home")
            self.dir_dropdown.on_update(lambda _e: self._show_selected())
            self.exact_button = gui.add_button("Exact check")
            self.exact_button.on_click(lambda _e: self.start_exact())
            self.exact_md = gui.add_markdown("_exact engine: running at start-up…_")
        with gui.add_folder("Obstacles"):
            for i, ob in enumerate(self.scene.obstacles):
                with gui.add_folder(f"#{i} {ob.shape}"):
                    inputs: dict[str, Any] = {} if ob.shape == "points" else {
                        "x": gui.add_number("x (m)", float(ob.position[0]), step=0.01),
                        "y": gui.add_number("y (m)", float(ob.position[1]), step=0.01),
                    }
                    if ob.shape == "points":
                        g = ob.geometry(self.scene.table.height)
                        gui.add_markdown(f"{len(g.points)} points, {len(g.clusters)} clusters (where the scan "
                                         f"saw them: fixed)")
                        self.obstacle_gui.append({})
                        continue
                    if ob.shape == "mesh":
                        inputs["yaw"] = gui.add_number("yaw (rad)", float(ob.yaw), step=0.05)
                    elif ob.shape == "box":
                        for k, label in enumerate(("size x (m)", "size y (m)", "size z (m)")):
                            inputs[f"s{k}"] = gui.add_number(label, float(ob.size[k]), min=0.01, step=0.01)
                        inputs["yaw"] = gui.add_number("yaw (rad)", float(ob.yaw), step=0.05)
                    else:
                        inputs["radius"] = gui.add_number("radius (m)", float(ob.radius), min=0.005, step=0.005)
                        inputs["height"] = gui.add_number("height (m)", float(ob.height), min=0.01, step=0.01)
                    for handle in inputs.values():
                        handle.on_update(lambda _e, i=i: self._on_inputs(i))
                    self.obstacle_gui.append(inputs)

    # -- obstacle edits --------------------------------------------------------------------------------
    def _replace_obstacle(self, i: int, changes: dict) -> bool:
        """Swap obstacle i for a changed copy; False (and a notice) if the new scene is invalid."""
        with self.lock:
            obs = [o.model_dump(mode="json") for o in self.scene.obstacles]
            obs[i].update(changes)
            try:
                new_scene = self.scene.with_obstacles(obs)
            except Exception as exc:  # noqa: BLE001 - pydantic / ErsError: an overlap or a bad size
                msg = " ".join(str(exc).split())[:200]
                self.status_md.content = f"**Rejected change of obstacle #{i}:** {msg}"
                self.log(f"rejected change of obstacle #{i}: {msg}")
                return False
            self.scene = new_scene
            self.edits += 1
            self._changed.notify_all()
        self._draw_obstacle(i)
        return True

    def set_obstacle(self, i: int, **changes) -> bool:
        """Change obstacle ``i`` (``position=[x, y]``, ``size=[..]``, ``yaw``, ``radius``, ``height``) as the
        GUI would, and sync the gizmo and the inputs. Returns False if the change was rejected."""
        ok = self._replace_obstacle(i, changes)
        self._sync_controls(i)
        return ok

    def _on_gizmo(self, i: int) -> None:
        if self._syncing:
            return
        gz = self.gizmos[i]
        ob = self.scene.obstacles[i]
        changes: dict[str, Any] = {"position": [float(gz.position[0]), float(gz.position[1])]}
        if ob.shape in ("box", "mesh"):
            changes["yaw"] = _yaw_of(gz.wxyz)
        self._replace_obstacle(i, changes)
        self._sync_controls(i, gizmo=False)

    def _on_inputs(self, i: int) -> None:
        if self._syncing:
            return
        g = self.obstacle_gui[i]
        ob = self.scene.obstacles[i]
        changes: dict[str, Any] = {"position": [float(g["x"].value), float(g["y"].value)]}
        if ob.shape == "box":
            changes["size"] = [float(g["s0"].value), float(g["s1"].value), float(g["s2"].value)]
            changes["yaw"] = float(g["yaw"].value)
        elif ob.shape == "mesh":
            changes["yaw"] = float(g["yaw"].value)
        else:
            changes["radius"] = float(g["radius"].value)
            changes["height"] = float(g["height"].value)
        self._replace_obstacle(i, changes)
        self._sync_controls(i, inputs=False)

    def _sync_controls(self, i: int, gizmo: bool = True, inputs: bool = True) -> None:
        """Show obstacle i's current (accepted) values in its gizmo and its number inputs."""
        ob = self.scene.obstacles[i]
        if ob.shape == "points":
            return
        self._syncing = True
        try:
            if gizmo:
                self.gizmos[i].position = (float(ob.position[0]), float(ob.position[1]),
                                           self.scene.table.height + 0.005)
                self.gizmos[i].wxyz = _wxyz_z(getattr(ob, "yaw", 0.0))
            if inputs:
                g = self.obstacle_gui[i]
                g["x"].value, g["y"].value = float(ob.position[0]), float(ob.position[1])
                if ob.shape == "box":
                    g["s0"].value, g["s1"].value, g["s2"].value = (float(v) for v in ob.size)
                    g["yaw"].value = float(ob.yaw)
                elif ob.shape == "mesh":
                    g["yaw"].value = float(ob.yaw)
                else:
                    g["radius"].value, g["height"].value = float(ob.radius), float(ob.height)
        finally:
            self._syncing = False

    def _update_loop(self) -> None:
        """Recompute after edits, latest wins (a drag sends many updates; each recompute uses the newest)."""
        while True:
            with self._changed:
                self._changed.wait_for(lambda: self._closed or self._shown < self.edits)
                if self._closed:
                    return
                edit = self.edits
            try:
                self.recompute()
            except Exception as exc:  # noqa: BLE001 - keep the page alive
                with self._changed:
                    self.status_md.content = f"**Update failed:** {' '.join(str(exc).split())[:200]}"
                    self._mark_shown(edit)

    def _mark_shown(self, edit: int) -> None:
        """The page is done with the scene of ``edit`` (call with the lock held): wake :meth:`wait_idle`."""
        self._shown = max(self._shown, edit)
        self._changed.notify_all()

    def wait_idle(self, timeout: float | None = None) -> bool:
        """Wait until the page shows the estimate and placement of the last accepted obstacle change
        (heat map, wheelchair and status line all drawn); False if ``timeout`` s pass first."""
        with self._changed:
            return self._changed.wait_for(lambda: self._shown >= self.edits, timeout)

    # -- estimate + placement --------------------------------------------------------------------------
    def recompute(self) -> None:
        """Re-run the estimate and the placement on the current scene and redraw heat map and wheelchair."""
        from .estimate import estimate
        from .placement import footprint_corners, place

        with self.lock:
            scene, edit = self.scene, self.edits
        t0 = time.perf_counter()
        maps = None
        if len(scene.targets) > 1:
            from dataclasses import replace

            from .targets import estimate_targets

            tm = estimate_targets(scene, self.model)
            m = tm.combined
            maps = {"combined": m, "minimum": replace(m, ers=tm.minimum),
                    **{f"target {k}": mk for k, mk in enumerate(tm.maps)}}
        else:
            m = estimate(scene, self.model)
        result = place(scene, model=self.model)
        seconds = time.perf_counter() - t0
        with self.lock:
            if edit != self.edits:
                return  # outdated: the next round draws the newer scene
            self.ers_map, self.placement, self.target_maps = m, result, maps
        s = self.server.scene
        self._show_map()
        self._draw_path(result.path)
        b = result.best
        if b is None:
            for name in ("/wheelchair/footprint", "/wheelchair/outline", "/arm_base"):
                try:
                    s.remove_by_name(name)
                except Exception:  # noqa: BLE001
                    pass
            with self._changed:
                self.updates += 1
                what = ("No pose the wheelchair can drive to reaches the cup" if result.drive is not None
                        else "No wheelchair pose can reach the cup")
                self.status_md.content = (f"**{what}** (estimate + placement "
                                          f"{seconds * 1e3:.0f} ms). Max ERS_est {float(m.ers.max()):.2f}.")
                self._mark_shown(edit)
            return
        L, W = scene.wheelchair.size
        s.add_box(self._name("/wheelchair/footprint"), color=(60, 60, 60), dimensions=(float(L), float(W), 0.02),
                  opacity=0.5, position=(b.x, b.y, 0.01), wxyz=_wxyz_z(b.yaw))
        c = footprint_corners(scene, b.x, b.y, b.yaw)[0]
        zc = scene.base_height + 0.01
        loop = np.array([[[*c[k], zc], [*c[(k + 1) % 4], zc]] for k in range(4)], np.float32)
        s.add_line_segments(self._name("/wheelchair/outline"), loop, colors=(20, 20, 20), thickness=0.012)
        base = np.array([b.base_xy[0], b.base_xy[1], scene.base_height])
        s.add_icosphere(self._name("/arm_base"), radius=0.03, color=(255, 0, 255), position=tuple(base))
        moved = self.base_world is not None and not np.allclose(self.base_world, base)
        self.base_world = base
        if moved and self.arm_ready.is_set():
            self.exact_md.content = "_the arm base moved: press **Exact check** to re-run the exact engine_"
            self._show_selected()
        with self._changed:  # counted once drawn: a reader who waits for it sees this round's page
            self.updates += 1
            self.status_md.content = (
                f"**Wheelchair** at x = {b.x:.3f} m, y = {b.y:.3f} m, yaw = {np.degrees(b.yaw):.0f}°  \n"
                f"arm base ({b.base_xy[0]:.3f}, {b.base_xy[1]:.3f}) m, ERS_est {b.ers:.2f} "
                f"(robust {b.robust_ers:.2f})  \n"
                + _targets_line(b)
                + (f"drive from the start: {result.path_length:.2f} m  \n" if result.path_length is not None else "")
                + f"estimate + placement: {seconds * 1e3:.0f} ms (update #{self.updates})")
            self._mark_shown(edit)

    def _selected_target(self) -> int:
        """The target the "Map" dropdown shows (0 for the combined and minimum maps, and for one target)."""
        v = self.map_dropdown.value if self.map_dropdown is not None else ""
        return int(v.split()[1]) if v.startswith("target ") else 0

    def _show_map(self) -> None:
        """Draw the heat map of the map picked in the "Map" dropdown (the only map for one target)."""
        with self.lock:
            m, maps, scene = self.ers_map, self.target_maps, self.scene
            if maps is not None and self.map_dropdown is not None:
                m = maps.get(self.map_dropdown.value, m)
        if m is None:
            return
        mesh = heatmap_mesh(m.x, m.y, m.ers, scene.table.height + HEATMAP_LIFT)
        self.server.scene.add_mesh_trimesh(self._name("/heatmap"), mesh)

    # -- arm -----------------------------------------------------------------------------------------
    def _load_arm_and_exact(self, run_exact: bool) -> None:
        try:
            self.arm = _ArmVisual.load(self.scene.arm.name)
            for name, v, f, color in self.arm.meshes:
                self.arm_handles.append(self.server.scene.add_mesh_simple(
                    self._name(f"/arm/{name}"), v, f, color=color, flat_shading=False))
            self.arm_ready.set()
            self._show_selected()
            self.log(f"arm meshes loaded ({len(self.arm.meshes)} visual geometries)")
        except Exception as exc:  # noqa: BLE001
            self.exact_md.content = f"**Arm meshes failed:** {' '.join(str(exc).split())[:200]}"
            self.log(f"arm meshes failed: {exc}")
        if run_exact:
            self.run_exact()

    def start_exact(self) -> threading.Thread:
        """Run :meth:`run_exact` in a background thread (the button's action)."""
        th = threading.Thread(target=self.run_exact, name="ers-view-exact", daemon=True)
        th.start()
        return th

    def run_exact(self) -> list | None:
        """The exact engine at the current arm base: statuses in the panel, arrows coloured, configs kept."""
        from .exact import STATUSES, check_bases

        with self.lock:
            scene, base = self.scene, self.base_world
        k = self._selected_target()
        scene = scene.for_target(k)  # several targets: the one the map shows (the others as obstacles)
        if base is None:
            self.exact_md.content = "_no arm base (no feasible placement): nothing to check_"
            return None
        self.exact_button.disabled = True
        self.exact_md.content = f"_exact engine running at ({base[0]:.3f}, {base[1]:.3f})…_"
        t0 = time.perf_counter()
        try:
            check = check_bases(scene, [base[:2]], self.seed)[0]  # in this process, default ExactOptions
        except Exception as exc:  # noqa: BLE001
            self.exact_md.content = f"**Exact check failed:** {' '.join(str(exc).split())[:200]}"
            self.exact_button.disabled = False
            return None
        seconds = time.perf_counter() - t0
        recs, home = check.records, check.home
        statuses = [STATUSES[r.status] for r in recs]
        with self.lock:
            self.records, self.exact_scene, self.exact_base, self.home_q = recs, scene, base, home
        n_ok = sum(st == "ok" for st in statuses)
        rows = "\n".join(f"| {r.direction} | {'**ok**' if st == 'ok' else st} |" for r, st in zip(recs, statuses))
        which = f" of target {k}" if len(self.scene.targets) > 1 else ""
        self.exact_md.content = (f"**Exact check**{which} at ({base[0]:.3f}, {base[1]:.3f}) m: "
                                 f"{n_ok} of {len(recs)} directions ok ({seconds:.1f} s)\n\n"
                                 f"| dir | status |\n|---|---|\n{rows}")
        self._draw_arrows(statuses, scene)
        options = ["home"] + [f"direction {r.direction}" for r in recs if r.status == 0 and r.q is not None]
        current = self.dir_dropdown.value
        self.dir_dropdown.options = tuple(options)
        self.dir_dropdown.value = (current if current in options and current != "home"
                                   else (options[1] if len(options) > 1 else "home"))
        self._show_selected()
        self.exact_button.disabled = False
        self.exact_done.set()
        self.log(f"exact check: {n_ok} of {len(recs)} directions ok in {seconds:.1f} s")
        return recs

    def _show_selected(self) -> None:
        """Pose the arm meshes in the configuration picked in the dropdown (home if none)."""
        from .arm.model import get_arm

        if not self.arm_ready.is_set() or self.arm is None:
            return
        with self.lock:
            recs = self.records
            base = getattr(self, "exact_base", None)
            home = getattr(self, "home_q", None)
            if base is None:
                base = self.base_world
        if base is None:
            return
        q = home if home is not None else get_arm(self.scene.arm.name).home_q
        choice = self.dir_dropdown.value
        if recs is not None and choice.startswith("direction "):
            k = int(choice.split()[1])
            for r in recs:
                if r.direction == k and r.q is not None:
                    q = r.q
        for handle, (wxyz, pos) in zip(self.arm_handles, self.arm.poses(q, np.asarray(base, float))):
            handle.wxyz = wxyz
            handle.position = pos

    def close(self) -> None:
        """Stop the update thread (the server itself is stopped by ``server.stop()``)."""
        with self._changed:
            self._closed = True
            self._changed.notify_all()


def _targets_line(pose) -> str:
    """The status line of a scene of several targets: each target's ERS_est at the base ('' for one)."""
    if not pose.per_target:
        return ""
    each = ", ".join(f"{t['ers']:.2f}" for t in pose.per_target["targets"])
    return (f"targets' ERS_est: {each} (weighted {pose.per_target['ers_weighted']:.2f}, "
            f"min {pose.per_target['ers_min']:.2f})  \n")


class _Gate:
    """The check of every HTTP request and websocket handshake of the viewer's port (see the module
    docstring): ``process_request`` answers 403 to a refused one, ``process_response`` gives the page
    opened with the right ``?token=`` its cookie."""

    LOOPBACK_NAMES = ("127.0.0.1", "localhost", "[::1]")

    def __init__(self, host: str, allow_remote: bool, token: str | None) -> None:
        self.host = f"[{host}]" if ":" in host and not host.startswith("[") else host
        self.allow_remote = allow_remote
        self.token = token
        self.installed = False

    def cookie_name(self, port: int) -> str:
        return f"ers_view_token_{port}"

    def _token_ok(self, request, port: int) -> bool:
        import hmac
        from http.cookies import SimpleCookie
        from urllib.parse import parse_qs, urlsplit

        given = parse_qs(urlsplit(request.path).query).get("token", [])
        cookie = SimpleCookie()
        try:
            cookie.load(request.headers.get("Cookie", ""))
        except Exception:  # a malformed Cookie header: no token from it
            cookie = SimpleCookie()
        if self.cookie_name(port) in cookie:
            given.append(cookie[self.cookie_name(port)].value)
        return any(hmac.compare_digest(g.encode(), self.token.encode()) for g in given)

    def refusal(self, connection, request) -> str | None:
        """Why ``request`` is refused, or None."""
        from urllib.parse import urlsplit

        port = connection.local_address[1]
        host = request.headers.get("Host", "").strip().lower()
        if not self.allow_remote:
            allowed = {f"{h}:{port}" for h in (*self.LOOPBACK_NAMES, self.host.lower())}
            if host not in allowed:
                return f"Host {host or '(none)'!r} is not this viewer's address"
        if request.headers.get("Upgrade", "").lower() != "websocket":
            return None  # the page's static files
        origin = request.headers.get("Origin")
        if origin is not None:
            o = urlsplit(origin.strip())
            if o.scheme not in ("http", "https") or o.netloc.lower() != host:
                return f"Origin {origin!r} is not this viewer's page"
        if self.allow_remote and not self._token_ok(request, port):
            return "no valid token (open the address printed at start, with its ?token=)"
        return None

    def process_request(self, connection, request):
        import http

        why = self.refusal(connection, request)
        if why is not None:
            return connection.respond(http.HTTPStatus.FORBIDDEN, f"ers view: refused: {why}\n")
        return None

    def process_response(self, connection, request, response):
        port = connection.local_address[1]
        if self.allow_remote and response is not None and response.status_code == 200 \
                and "token=" in request.path and self._token_ok(request, port):
            response.headers["Set-Cookie"] = (f"{self.cookie_name(port)}={self.token}; Path=/; HttpOnly; "
                                              "SameSite=Strict")
        return response

    def serve_with_gate(self, serve):
        """``websockets.asyncio.server.serve`` with this gate before (and after) its own hooks."""

        def gated(handler, *args, process_request=None, process_response=None, **kw):
            def request_hook(connection, request):
                refused = self.process_request(connection, request)
                if refused is not None:
                    return refused
                return process_request(connection, request) if process_request is not None else None

            def response_hook(connection, request, response):
                if process_response is not None:
                    response = process_response(connection, request, response) or response
                return self.process_response(connection, request, response)

            self.installed = True
            return serve(handler, *args, process_request=request_hook, process_response=response_hook, **kw)

        return gated


_GATE_LOCK = threading.Lock()


def _gated_server(host: str, port: int, gate: _Gate):
    """A ``viser.ViserServer`` on ``host:port`` whose websocket server has ``gate`` in its handshake.

    viser (1.x) offers no hook into it: it calls ``websockets.asyncio.server.serve`` once, in its own
    thread, before its constructor returns, so that function is wrapped for the constructor's duration.
    If this viser no longer calls it so, the server is stopped and an :class:`ErsError` raised (never
    a viewer without the check)."""
    import viser
    import websockets.asyncio.server as ws_server

    with _GATE_LOCK:
        original = ws_server.serve
        ws_server.serve = gate.serve_with_gate(original)
        try:
            server = viser.ViserServer(host=host, port=port, verbose=False)
        finally:
            ws_server.serve = original
    if not gate.installed:
        server.stop()
        raise ErsError(f"viser {viser.__version__}: cannot install the viewer's origin check (viser no longer "
                       "calls websockets.asyncio.server.serve); not serving")
    return server


def page_url(server) -> str:
    """The page's address, ``http://host:port/`` (an IPv6 host in brackets)."""
    host = server.get_host()
    return f"http://{f'[{host}]' if ':' in host else host}:{server.get_port()}/"


def serve(scene, host: str = "127.0.0.1", port: int = 8080, block: bool = True, *, allow_remote: bool = False,
          seed: int = 0, exact_at_start: bool = True, duration: float | None = None,
          log: Callable[[str], None] | None = None, model=None):
    """Serve the interactive page of ``scene`` on ``http://host:port``; returns the viser server.

    ``block``: wait until Ctrl-C (or ``duration`` seconds), then stop the server. With ``block=False``
    it returns at once (the server runs in its own threads; call ``server.ers_viewer.close()`` and
    ``server.stop()``). The :class:`Viewer` is ``server.ers_viewer``. ``log`` receives one line per
    event, the first ``serving http://host:port/ (Ctrl-C to stop)``. A non-loopback ``host`` raises
    :class:`ErsError` unless ``allow_remote``, and so does a ``model`` (default: the one shipped for
    the scene's arm) that is missing or of another arm, before anything listens. Every handshake is
    checked (:class:`_Gate`); with ``allow_remote`` the websocket needs the token in ``server.ers_token``,
    printed in the first log line's address.
    """
    from .estimate import estimator

    try:
        import viser  # noqa: F401
    except ImportError:  # pragma: no cover - the extra is installed by make test and CI
        raise ErsError("ers view needs viser: pip install 'ease_of_reach[view]' (in a checkout: make extras)") from None
    model = estimator(model, scene=scene)
    import logging

    if not allow_remote and not is_loopback_host(host):
        raise ErsError(f"--host {host}: not a loopback address; the viewer listens on loopback only "
                       f"(give --allow-remote to listen on {host})")
    logging.getLogger("websockets").setLevel(logging.ERROR)
    import secrets

    gate = _Gate(host, allow_remote, secrets.token_urlsafe(24) if allow_remote else None)
    try:
        server = _gated_server(host, port, gate)
    except OSError as exc:
        raise ErsError(f"--port {port}: cannot listen on {host}: {exc.strerror or exc}") from None
    actual = server.get_port()
    if actual != port:  # viser silently moves to the next free port; be explicit about it
        server.stop()
        raise ErsError(f"--port {port}: already in use on {host}")
    viewer = Viewer(server, scene, seed=seed, exact_at_start=exact_at_start, log=log, model=model)
    server.ers_viewer = viewer  # type: ignore[attr-defined]
    server.ers_token = gate.token  # type: ignore[attr-defined]
    if log is not None:
        url = page_url(server) + (f"?token={gate.token}" if gate.token else "")
        log(f"serving {url} (Ctrl-C to stop)" + (" (the token is required: share this address only)" if gate.token else ""))
    if block:
        try:
            if duration is None:
                while True:
                    time.sleep(3600)
            else:
                time.sleep(duration)
        finally:
            viewer.close()
            server.stop()
    return server
