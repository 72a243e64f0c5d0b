"""The 3D scene: the excavator, start/end ghosts, ground, planned path, tip marker and waypoint handles.

Only viser handles live here. The arm is drawn by :class:`viser.extras.ViserUrdf`
from its own ``yourdfpy`` objects (``update_cfg`` mutates them; the planner has its
own model from :func:`workbench.robot.load_robot`). Waypoint ``[x, z, pitch]`` is
the gizmo at ``(x, 0, z)``, which moves in the base frame's x–z plane only.
"""

from __future__ import annotations

import threading
from collections.abc import Awaitable, Callable
from pathlib import Path

import numpy as np
import numpy.typing as npt
import viser
import yourdfpy
from viser.extras import ViserUrdf

from workbench.app.view import PlanView, pitch_segment, task_to_world

ARM_LINKS = ("boom", "arm", "bucket")
WAYPOINT_COLOR = (250, 190, 20)
SELECTED_COLOR = (255, 255, 255)
FAULT_COLOR = (230, 30, 40)
PATH_COLOR = (20, 110, 230)
TIP_COLOR = (220, 20, 60)
GHOST_START = (0.30, 0.55, 1.00, 0.22)
GHOST_END = (1.00, 0.45, 0.15, 0.22)

DragCallback = Callable[[int, npt.NDArray[np.float64], str, "viser.ClientHandle | None"], Awaitable[None] | None]
SelectCallback = Callable[[int, "viser.ClientHandle | None"], None]


def load_urdf(urdf_path: Path, links: tuple[str, ...] | None = None) -> yourdfpy.URDF:
    """A fresh ``yourdfpy`` model for drawing; with ``links``, only those links keep their visuals."""
    urdf = yourdfpy.URDF.load(
        str(urdf_path),
        load_meshes=True,
        build_scene_graph=links is None,
        filename_handler=lambda name: str(Path(urdf_path).parent / name),
    )
    if links is None:
        return urdf
    robot = urdf.robot
    for link in robot.links:
        if link.name not in links:
            link.visuals = []
    return yourdfpy.URDF(
        robot=robot,
        build_scene_graph=True,
        load_meshes=True,
        filename_handler=lambda name: str(Path(urdf_path).parent / name),
    )


class _Urdf:
    """A ViserUrdf fed with joint angles in the planner's joint order."""

    def __init__(
        self,
        server: viser.ViserServer,
        urdf: yourdfpy.URDF,
        root: str,
        joint_names: tuple[str, ...],
        color: tuple[float, float, float, float] | None = None,
    ):
        server.scene.add_frame(root, show_axes=False)
        self.viser_urdf = ViserUrdf(server, urdf, root_node_name=root, mesh_color_override=color)
        names = self.viser_urdf.get_actuated_joint_names()
        missing = set(names) - set(joint_names)
        if missing:
            raise ValueError(f"URDF has actuated joints the planner does not know: {sorted(missing)}")
        self._order = [joint_names.index(n) for n in names]
        self.root = root
        self._q: npt.NDArray[np.float64] | None = None

    def update_cfg(self, q: npt.NDArray[np.float64]) -> None:
        """Pose the arm at q (n,) (rad). The same pose again (to 1e-9 rad: a new plan's end pose differs
        by rounding) costs nothing; viser's update does every link's kinematics first (~1.7 ms)."""
        q = np.asarray(q, float)
        if self._q is not None and np.abs(q - self._q).max() < 1e-9:
            return
        self._q = q.copy()
        self.viser_urdf.update_cfg(q[self._order])


class _WaypointHandle:
    """Gizmo + dot + number label + pitch stick of one waypoint."""

    def __init__(
        self,
        server: viser.ViserServer,
        name: str,
        k: int,
        position: npt.NDArray[np.float64],
        pitch: float,
        bucket_length: float,
        on_drag: DragCallback,
        on_select: SelectCallback,
    ):
        self.k = k
        self.gizmo = server.scene.add_transform_controls(
            name,
            scale=0.32,
            line_width=3.0,
            active_axes=(True, False, True),
            disable_rotations=True,
            depth_test=False,
            position=position,
        )
        self.dot = server.scene.add_icosphere(f"{name}/dot", radius=0.05, color=WAYPOINT_COLOR)
        self.label = server.scene.add_label(f"{name}/label", str(k + 1), position=(0.06, 0.0, 0.06))
        self.stick = server.scene.add_line_segments(
            f"{name}/pitch",
            pitch_segment(pitch, bucket_length)[None],
            colors=WAYPOINT_COLOR,
            thickness=0.012,
        )
        self._bucket_length = bucket_length
        self._look = (pitch, WAYPOINT_COLOR, str(k + 1))  # as last shown: (pitch, color, label)

        async def dragged(event: viser.TransformControlsEvent) -> None:
            result = on_drag(k, np.asarray(event.target.position, float), event.phase, event.client)
            if result is not None:
                await result

        def clicked(event: viser.SceneNodePointerEvent) -> None:
            on_select(k, event.client)

        self.gizmo.on_update(dragged)
        self.dot.on_click(clicked)

    def show(
        self, position: npt.NDArray[np.float64] | None, pitch: float, color: tuple[int, int, int], label: str
    ) -> None:
        if position is not None:
            self.gizmo.position = position
        if (pitch, color, label) == self._look:  # every edit and result syncs all handles: most are as they were
            return
        self._look = (pitch, color, label)
        self.dot.color = color
        self.label.text = label
        self.stick.points = pitch_segment(pitch, self._bucket_length)[None]
        self.stick.colors = np.broadcast_to(np.asarray(color, np.uint8), (1, 2, 3)).copy()

    def remove(self) -> None:
        self.gizmo.remove()


class SceneView:
    """Everything in the 3D view.

    Args:
        server: the viser server.
        urdf_path: the excavator URDF (meshes, if any, relative to it).
        joint_names: the planner's joint order (of the q it is given).
        bucket_length: joint-to-teeth length (m), for the pitch sticks.
        on_drag: ``(k, position (3,), phase, client)`` when waypoint ``k``'s gizmo moves.
        on_select: ``(k, client)`` when waypoint ``k``'s dot is clicked.
    """

    def __init__(
        self,
        server: viser.ViserServer,
        urdf_path: Path,
        joint_names: tuple[str, ...],
        bucket_length: float,
        on_drag: DragCallback,
        on_select: SelectCallback,
    ):
        self.server = server
        self._lock = threading.RLock()
        self._on_drag, self._on_select = on_drag, on_select
        self._bucket_length = bucket_length
        scene = server.scene
        scene.set_up_direction("+z")
        # No shadow maps: viser's default light renders 3 cascaded 1024² shadow maps every frame
        # and samples them per pixel. In headless Chromium (software WebGL, 1600×900) a frame went
        # 250–280 → 110–140 ms, and the page applies a new plan only after the frame in flight
        # (drag step → preview on the page 256/263 → 155/168 ms). The ground shadow was faint.
        scene.configure_default_lights(cast_shadow=False)
        scene.add_grid(
            "/ground",
            width=24.0,
            height=24.0,
            plane="xy",
            position=(1.0, 0.0, 0.0),
            cell_size=0.25,
            section_size=1.0,
            plane_color=(150, 130, 100),
            plane_opacity=0.25,
            fade_distance=25.0,
        )
        self.robot = _Urdf(server, load_urdf(urdf_path), "/excavator", joint_names)
        self.ghost_start = _Urdf(server, load_urdf(urdf_path, ARM_LINKS), "/ghost_start", joint_names, GHOST_START)
        self.ghost_end = _Urdf(server, load_urdf(urdf_path, ARM_LINKS), "/ghost_end", joint_names, GHOST_END)
        self.tip = scene.add_icosphere("/tip_marker", radius=0.04, color=TIP_COLOR, cast_shadow=False)
        self.path: viser.LineSegmentsHandle | None = None
        self._handles: list[_WaypointHandle] = []
        self._generation = 0
        server.initial_camera.position = (0.8, -4.4, 1.0)
        server.initial_camera.look_at = (0.8, 0.0, 0.55)
        server.initial_camera.up = (0.0, 0.0, 1.0)

    # -- waypoints --------------------------------------------------------------------------

    def set_waypoints(
        self, waypoints: npt.NDArray[np.float64], selected: int, faulty: frozenset[int], dragging: int | None = None
    ) -> None:
        """Show the waypoints (W, 3) ``(x, z, pitch)``; the one being dragged keeps its gizmo where the hand is."""
        waypoints = np.asarray(waypoints, float)
        positions = task_to_world(waypoints)
        with self._lock, self.server.atomic():
            if len(self._handles) != len(waypoints):
                for handle in self._handles:
                    handle.remove()
                self._generation += 1
                self._handles = [
                    _WaypointHandle(
                        self.server,
                        f"/waypoints/g{self._generation}_{k}",
                        k,
                        positions[k],
                        waypoints[k, 2],
                        self._bucket_length,
                        self._on_drag,
                        self._on_select,
                    )
                    for k in range(len(waypoints))
                ]
            for k, handle in enumerate(self._handles):
                color = FAULT_COLOR if k in faulty else SELECTED_COLOR if k == selected else WAYPOINT_COLOR
                label = f"⚠ {k + 1}" if k in faulty else str(k + 1)
                handle.show(None if k == dragging else positions[k], waypoints[k, 2], color, label)

    def waypoint_positions(self) -> npt.NDArray[np.float64]:
        """(W, 3) gizmo positions as the server knows them."""
        with self._lock:
            return np.array([h.gizmo.position for h in self._handles])

    def gizmo_names(self) -> list[str]:
        with self._lock:
            return [h.gizmo.name for h in self._handles]

    # -- the plan ---------------------------------------------------------------------------

    def show_plan(self, view: PlanView) -> None:
        """Path polyline and start/end ghosts of a new plan."""
        segments = np.stack([view.path[:-1], view.path[1:]], axis=1)
        with self._lock, self.server.atomic():
            if self.path is None:
                self.path = self.server.scene.add_line_segments(
                    "/planned_path", segments, colors=PATH_COLOR, thickness=0.018
                )
            else:
                self.path.points = segments
            self.ghost_start.update_cfg(view.start_q)
            self.ghost_end.update_cfg(view.end_q)

    def set_frame(self, q: npt.NDArray[np.float64], tip: npt.NDArray[np.float64]) -> None:
        """Pose the excavator at joint angles q (n,) and the marker at the tip (3,)."""
        with self.server.atomic():
            self.robot.update_cfg(q)
            self.tip.position = tip
