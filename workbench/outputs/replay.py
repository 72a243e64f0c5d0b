"""Shareable replays: a plan's animation as one self-contained HTML file.

A private viser server (loopback, free port) builds the scene the workbench shows
— the excavator from the URDF with its hydraulic cylinders (barrels coloured by
their pressure), the ground at the work site's height, the dig area, the truck and
keep-out boxes, the bucket path (a loading cycle's legs in their colours), a tip
marker — and records every pose update with viser's scene serializer, a sleep
between frames. The
serializer's HTML embeds viser's prebuilt client and the recording, so the file
plays (with its own play/scrub bar) in any browser without Python.
"""

from __future__ import annotations

import contextlib
import io
from pathlib import Path

import numpy as np

from workbench.model.kinematics import machine_tip_pose, tip_pose
from workbench.model.robot import RobotModel, has_swing
from workbench.planner.outcome import CycleOutcome, PlanOutcome, cycle_metrics
from workbench.task.request import RequestError

DEFAULT_FPS = 30.0


def check_replay(outcome: PlanOutcome, fps: float) -> None:
    """:class:`RequestError` if ``fps`` is out of range or the replay would have too many frames
    (:func:`workbench.task.work_bounds.check_frames`); called before anything is rendered."""
    from workbench.task.work_bounds import check_frames

    if outcome.samples is None:
        raise ValueError(f"no trajectory to replay: {outcome.message}")
    reason = check_frames(outcome.time_s, fps)
    if reason:
        raise RequestError(reason)


def world_points(pose: np.ndarray) -> np.ndarray:
    """(K, 3) base_link points of tip poses (K, 3) ``(x, z, pitch)`` (the arm's plane) or (K, 4) ``(x, y, z, pitch)``."""
    if pose.shape[1] == 4:
        return pose[:, :3]
    return np.column_stack([pose[:, 0], np.zeros(len(pose)), pose[:, 1]])


def replay_html(outcome: PlanOutcome, robot: RobotModel, fps: float = DEFAULT_FPS) -> str:
    """The animation of ``outcome`` (which must hold samples: a plan, or a loading cycle's legs on one
    clock) as an HTML document; ``robot``: the arm, unless the outcome names the machine it planned on."""
    import viser
    from viser.extras import ViserUrdf

    from workbench.outputs.cylinder_look import CylinderHandle, pressure_fractions, world_pins
    from workbench.outputs.look import draw_worksite, ground_height, light, load_urdf, path_segments

    check_replay(outcome, fps)
    samples = outcome.samples
    paths = [leg.path for leg in outcome.legs] if isinstance(outcome, CycleOutcome) and outcome.legs else [outcome.path]
    if samples is None or any(p is None for p in paths):
        raise ValueError(f"no trajectory to replay: {outcome.message}")
    robot = outcome.robot or robot
    with contextlib.redirect_stdout(io.StringIO()):  # no banner: this server is never visited
        server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        server.scene.set_up_direction("+z")
        light(server.scene)
        worksite = outcome.request.scene
        server.scene.add_grid("/ground", width=24.0, height=24.0, cell_size=0.25, section_size=1.0,
                              plane_color=(150, 130, 100), plane_opacity=0.25, fade_distance=25.0,
                              position=(1.0, 0.0, ground_height(worksite)))
        if worksite is not None:
            draw_worksite(server.scene, worksite)
        urdf = ViserUrdf(server, load_urdf(robot.urdf_path), root_node_name="/excavator")
        # One value per actuated joint, in the URDF's order; a swing the plan does not move stays at 0.
        names = robot.joint_names
        order = [names.index(n) if n in names else len(names) for n in urdf.get_actuated_joint_names()]
        curves = [world_points(path.cartesian(np.linspace(0.0, 1.0, 200))) for path in paths]  # type: ignore[union-attr]
        metrics = cycle_metrics(outcome)
        segments, colors = path_segments(curves, () if metrics is None else metrics.leg_names)
        server.scene.add_line_segments("/path", segments, colors=colors, thickness=3.0, thickness_units="screen")
        tip = server.scene.add_icosphere("/tip", radius=0.04, color=(220, 40, 40))
        from workbench.task.work_bounds import replay_frame_count

        times = np.arange(replay_frame_count(outcome.time_s, fps)) / fps
        # The samples (every 1/rate s) at the frames' times; a frame falls between two samples at most.
        q = np.column_stack([np.interp(times, samples.t, column) for column in samples.q.T])
        swing = has_swing(robot)
        tips = world_points(machine_tip_pose(robot, q) if swing else tip_pose(robot, q))
        model = robot.hydraulics
        cylinders = [] if model is None else [
            CylinderHandle(server, f"/cylinders/{c.name}", c.bore_m, c.rod_m, c.retracted_m, c.stroke_m)
            for c in model.cylinders
        ]
        pins = world_pins(model, q, swing) if model is not None else None
        fractions = pressure_fractions(outcome)
        if fractions is not None:  # the cylinders' columns (after a swing motor's), at the frames' times
            fractions = np.column_stack([np.interp(times, samples.t, column)
                                         for column in fractions[:, fractions.shape[1] - len(cylinders):].T])

        def pose(k: int) -> None:
            urdf.update_cfg(np.append(q[k], 0.0)[order])
            tip.position = tuple(tips[k])
            for c, handle in enumerate(cylinders):
                assert pins is not None
                handle.show(pins[k, c, 0], pins[k, c, 1], None if fractions is None else float(fractions[k, c]))

        pose(0)
        serializer = server.get_scene_serializer()
        for k in range(len(q)):
            pose(k)
            serializer.insert_sleep(1.0 / fps)
        serializer.insert_sleep(1.0)  # hold the final pose before the loop restarts
        return serializer.as_html()
    finally:
        with contextlib.redirect_stdout(io.StringIO()):
            server.stop()


def write_replay(outcome: PlanOutcome, robot: RobotModel, path: str | Path, fps: float = DEFAULT_FPS) -> Path:
    """Write the replay HTML to ``path`` and return it."""
    from workbench.outputs.export import write_text_atomically

    path = Path(path)
    write_text_atomically(path, replay_html(outcome, robot, fps))
    return path
