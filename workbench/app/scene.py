"""The 3D scene: the excavator, start/end ghosts, ground, planned path, tip marker, waypoint handles
and the work site's obstacles (the dig area, the truck, keep-out boxes of the request's ``scene``), and the
hydraulic cylinders posed between their pins (their handles: :mod:`workbench.outputs.cylinder_look`).

Only viser handles live here. The arm is drawn by :class:`viser.extras.ViserUrdf`
from its own ``yourdfpy`` objects (``update_cfg`` mutates them; the planner has its
own model from :func:`workbench.model.robot.load_robot`). Waypoint ``[x, y, z, pitch]`` is
the gizmo at ``(x, y, z)``, which moves in 3D (its three arrows and three planes: the
horizontal plane and height); its pitch stick lies in the arm's plane swung to the waypoint.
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

from workbench.app.view import PlanView, pitch_segment, swing_of, task_to_world
from workbench.outputs.cylinder_look import CylinderHandle, pressure_color
from workbench.outputs.look import draw_worksite, ground_height, light, load_urdf, path_segments
from workbench.planner.outcome import cycle_metrics
from workbench.task.worksite import Scene

ARM_LINKS = ("boom", "arm", "bucket")
WAYPOINT_COLOR = (250, 190, 20)
SELECTED_COLOR = (255, 255, 255)
FAULT_COLOR = (230, 30, 40)
FAULT_PATH_COLOR = (230, 30, 40)
"""The segment of the path a refused plan names (the last good plan's curve stays as it was)."""
FAULT_PATH_PX = 7.0
"""Its width on screen (px): seen from afar too, and wider than the curve and the gizmos' arrows around it."""
TIP_COLOR = (220, 20, 60)
GHOST_START = (0.30, 0.55, 1.00, 0.22)
GHOST_END = (1.00, 0.45, 0.15, 0.22)
CAMERA_POSITION = (4.6, -3.6, 3.0)
CAMERA_LOOK_AT = (0.6, 0.5, 0.4)

DragCallback = Callable[[int, npt.NDArray[np.float64], str, "viser.ClientHandle | None"], Awaitable[None] | None]
SelectCallback = Callable[[int, "viser.ClientHandle | None"], None]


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
        missing = set(names) - set(joint_names) - {"swing_joint"}  # a swing the planner does not plan stays at 0
        if missing:
            raise ValueError(f"URDF has actuated joints the planner does not know: {sorted(missing)}")
        self._order = [joint_names.index(n) if n in joint_names else len(joint_names) for n in names]
        self.root = root
        self._q: npt.NDArray[np.float64] | None = None

    def update_cfg(self, q: npt.NDArray[np.float64]) -> None:
        """Pose the arm at q (n,) (rad). The same pose again (to 1e-9 rad: a new plan's end pose differs
        by rounding) costs nothing; viser's update does every link's kinematics first (~1.7 ms)."""
        q = np.asarray(q, float)
        if self._q is not None and np.abs(q - self._q).max() < 1e-9:
            return
        self._q = q.copy()
        self.viser_urdf.update_cfg(np.append(q, 0.0)[self._order])  # one value per actuated joint (yourdfpy)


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
            active_axes=(True, True, True),
            disable_rotations=True,
            depth_test=False,
            position=position,
        )
        self.dot = server.scene.add_icosphere(f"{name}/dot", radius=0.05, color=WAYPOINT_COLOR)
        self.label = server.scene.add_label(f"{name}/label", str(k + 1), position=(0.06, 0.0, 0.06))
        self.stick = server.scene.add_line_segments(
            f"{name}/pitch",
            pitch_segment(pitch, bucket_length, swing_of(position[0], position[1]))[None],
            colors=WAYPOINT_COLOR,
            thickness=0.012,
        )
        self._bucket_length = bucket_length
        self._look = (pitch, swing_of(position[0], position[1]), WAYPOINT_COLOR, str(k + 1))  # as last shown

        async def dragged(event: viser.TransformControlsEvent) -> None:
            result = on_drag(k, np.asarray(event.target.position, float), event.phase, event.client)
            if result is not None:
                await result

        def clicked(event: viser.SceneNodePointerEvent) -> None:
            on_select(k, event.client)

        self.gizmo.on_update(dragged)
        self.dot.on_click(clicked)

    def show(
        self, position: npt.NDArray[np.float64] | None, pitch: float, swing: float, color: tuple[int, int, int],
        label: str,
    ) -> None:
        """``swing``: the azimuth (rad) of the waypoint's plan position, the plane its pitch stick is in."""
        if position is not None:
            self.gizmo.position = position
        look = (pitch, swing, color, label)
        if look == self._look:  # every edit and result syncs all handles: most are as they were
            return
        self._look = look
        self.dot.color = color
        self.label.text = label
        self.stick.points = pitch_segment(pitch, self._bucket_length, swing)[None].astype(np.float32)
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
        cylinders: the hydraulic cylinders to draw (``HydraulicModel.cylinders``), or none.
    """

    def __init__(
        self,
        server: viser.ViserServer,
        urdf_path: Path,
        joint_names: tuple[str, ...],
        bucket_length: float,
        on_drag: DragCallback,
        on_select: SelectCallback,
        cylinders: tuple = (),
    ):
        self.server = server
        self._lock = threading.RLock()
        self._on_drag, self._on_select = on_drag, on_select
        self._bucket_length = bucket_length
        scene = server.scene
        scene.set_up_direction("+z")
        light(scene)
        self.ground = scene.add_grid(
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
        self.cylinders = [
            CylinderHandle(server, f"/cylinders/{c.name}", c.bore_m, c.rod_m, c.retracted_m, c.stroke_m)
            for c in cylinders
        ]
        self._cylinder_look: tuple | None = None  # (pins, pressure fractions) as last drawn
        self.path: viser.LineSegmentsHandle | None = None
        self.fault_path: viser.LineSegmentsHandle | None = None  # the refused segment, while there is one
        self._handles: list[_WaypointHandle] = []
        self._generation = 0
        self._scene: Scene | None = None  # the work site as drawn
        self.obstacles: list = []  # its box handles
        # From the front right and above: the arm's plane, the horizontal plane (the swing) and a
        # truck on the machine's left are all in view, and the gizmo's y arrow is not end-on.
        server.initial_camera.position = CAMERA_POSITION
        server.initial_camera.look_at = CAMERA_LOOK_AT
        server.initial_camera.up = (0.0, 0.0, 1.0)

    # -- waypoints --------------------------------------------------------------------------

    def set_waypoints(
        self, waypoints: npt.NDArray[np.float64], selected: int, faulty: frozenset[int], dragging: int | None = None
    ) -> None:
        """Show the waypoints (W, 4) ``(x, y, z, pitch)`` (or (W, 3) ``(x, z, pitch)``); the one being
        dragged keeps its gizmo where the hand is."""
        waypoints = np.asarray(waypoints, float)
        positions = task_to_world(waypoints)
        pitches = waypoints[:, -1]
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
                        pitches[k],
                        self._bucket_length,
                        self._on_drag,
                        self._on_select,
                    )
                    for k in range(len(waypoints))
                ]
            for k, handle in enumerate(self._handles):
                color = FAULT_COLOR if k in faulty else SELECTED_COLOR if k == selected else WAYPOINT_COLOR
                label = f"⚠ {k + 1}" if k in faulty else str(k + 1)
                swing = swing_of(positions[k, 0], positions[k, 1])
                handle.show(None if k == dragging else positions[k], pitches[k], swing, color, label)

    def waypoint_positions(self) -> npt.NDArray[np.float64]:
        """(W, 3) gizmo positions as the server knows them."""
        with self._lock:
            return np.array([h.gizmo.position for h in self._handles])

    # -- the plan ---------------------------------------------------------------------------

    def show_obstacles(self, scene: Scene | None) -> None:
        """Draw the work site: the grid at the ground's height, the dig area as a dark box from the surface
        to its floor, the truck's boxes and the keep-out boxes. The same scene again costs nothing."""
        with self._lock:
            if scene == self._scene:
                return
            self._scene = scene
            with self.server.atomic():
                for handle in self.obstacles:
                    handle.remove()
                self.obstacles = []
                self.ground.position = (1.0, 0.0, ground_height(scene))
                if scene is not None:
                    self.obstacles = draw_worksite(self.server.scene, scene)

    def show_plan(self, view: PlanView) -> None:
        """Path polyline (a cycle's legs in their colours) and start/end ghosts of a new plan (and the work
        site of its request)."""
        self.show_obstacles(view.outcome.request.scene)
        cycle = cycle_metrics(view.outcome)
        segments, colors = path_segments(list(view.paths), () if cycle is None else cycle.leg_names)
        with self._lock, self.server.atomic():
            if self.path is None or len(self.path.points) != len(segments):
                if self.path is not None:
                    self.path.remove()
                self.path = self.server.scene.add_line_segments(
                    "/planned_path", segments, colors=colors, thickness=0.018
                )
            else:
                self.path.points = segments.astype(np.float32)
                self.path.colors = colors.copy()
            self.ghost_start.update_cfg(view.start_q)
            self.ghost_end.update_cfg(view.end_q)

    def show_fault(self, points: npt.NDArray[np.float64] | None) -> None:
        """Mark the refused segment of the path, a polyline (M, 3) in the base frame, in red; None removes it."""
        with self._lock, self.server.atomic():
            if points is None or len(points) < 2:
                if self.fault_path is not None:
                    self.fault_path.remove()
                    self.fault_path = None
                return
            segments = np.stack([points[:-1], points[1:]], axis=1)
            if self.fault_path is not None:
                self.fault_path.remove()
            self.fault_path = self.server.scene.add_line_segments(
                "/fault_segment", segments, colors=FAULT_PATH_COLOR, thickness=FAULT_PATH_PX, thickness_units="screen"
            )

    def set_frame(
        self,
        q: npt.NDArray[np.float64],
        tip: npt.NDArray[np.float64],
        pins: npt.NDArray[np.float64] | None = None,
        pressure: npt.NDArray[np.float64] | None = None,
    ) -> None:
        """Pose the excavator at joint angles q (n,) (the swing too) and the marker at the tip (3,); the
        cylinders between their ``pins`` (C, 2, 3) (base, rod end), barrels coloured by ``pressure`` (C,) / relief."""
        with self.server.atomic():
            self.robot.update_cfg(q)
            self.tip.position = tip
            if pins is not None and self.cylinders:
                self._show_cylinders(np.asarray(pins, float), pressure)

    def _show_cylinders(self, pins: npt.NDArray[np.float64], pressure: npt.NDArray[np.float64] | None) -> None:
        """Skips a frame that looks as the last one (a paused clock redraws the same sample)."""
        colors = None if pressure is None else tuple(pressure_color(f) for f in pressure)
        last = self._cylinder_look
        if last is not None and last[1] == colors and np.abs(last[0] - pins).max() < 1e-9:
            return
        self._cylinder_look = (pins.copy(), colors)
        for c, handle in enumerate(self.cylinders):
            handle.show(pins[c, 0], pins[c, 1], None if pressure is None else float(pressure[c]))

    def cylinder_ends(self) -> npt.NDArray[np.float64]:
        """(C, 2, 3) each cylinder's base pin and rod end as drawn."""
        return np.array([handle.ends() for handle in self.cylinders])

    def show_machine(self, visible: bool) -> None:
        """Show or hide the plan's machine, its start and end ghosts, tip marker and cylinders (the Score tab
        draws a recorded run's machine in their place); the path and the waypoints stay."""
        with self._lock, self.server.atomic():
            for urdf in (self.robot, self.ghost_start, self.ghost_end):
                urdf.viser_urdf.show_visual = visible
            self.tip.visible = visible
            for handle in self.cylinders:
                handle.frame.visible = visible
