"""The scored run in the 3D view: the run's machine, the optimum as a translucent ghost machine beside
it on the same clock, the run's bucket-tip path coloured by phase, and a red marker where each limit
was broken.

Only viser handles live here (drawn from :class:`~workbench.app.score_view.ScoreView`'s arrays). The
two machines are made the first time a run is shown (a session that scores nothing pays nothing).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import numpy.typing as npt
import viser
from viser.extras import ViserUrdf

from workbench.app.score_view import ScoreView
from workbench.outputs.look import load_urdf

GHOST_COLOR = (0.20, 0.60, 1.00, 0.45)
"""The optimum's machine: light blue, translucent."""
PHASE_COLORS = {"dig": (140, 90, 40), "loaded": (217, 95, 2), "dump": (117, 112, 179), "return": (27, 158, 119), "path": (31, 120, 180)}
VIOLATION_COLOR = (230, 30, 40)
ROOT = "/score"


class _Machine:
    """A ViserUrdf posed with joint angles in ``joint_names`` order."""

    def __init__(self, server: viser.ViserServer, urdf_path: Path, root: str, joint_names: tuple[str, ...],
                 color: tuple[float, float, float, float] | None = None):
        self.frame = server.scene.add_frame(root, show_axes=False)
        self.urdf = ViserUrdf(server, load_urdf(urdf_path), root_node_name=root, mesh_color_override=color)
        names = self.urdf.get_actuated_joint_names()
        self._order = [joint_names.index(n) for n in names]

    def pose(self, q: npt.NDArray[np.float64]) -> None:
        self.urdf.update_cfg(np.asarray(q, float)[self._order])


class ScoreScene:
    """The scored run's handles in the scene.

    Args:
        server: the viser server.
        urdf_path: the excavator URDF.
        joint_names: the order of the joint angles it is given (swing, boom, arm, bucket).
    """

    def __init__(self, server: viser.ViserServer, urdf_path: Path, joint_names: tuple[str, ...]):
        self.server = server
        self._urdf_path = urdf_path
        self._joint_names = joint_names
        self.run: _Machine | None = None
        self.optimum: _Machine | None = None
        self.path: viser.LineSegmentsHandle | None = None
        self.markers: list[viser.SceneNodeHandle] = []

    def show(self, view: ScoreView) -> None:
        """Draw a new scored run: its path by phase, its violations, both machines at t = 0."""
        with self.server.atomic():
            if self.run is None or self.optimum is None:
                self.run = _Machine(self.server, self._urdf_path, f"{ROOT}/run", self._joint_names)
                self.optimum = _Machine(self.server, self._urdf_path, f"{ROOT}/optimum", self._joint_names,
                                        GHOST_COLOR)
            self.run.frame.visible = self.optimum.frame.visible = True
            if self.path is not None:
                self.path.remove()
            tip = view.run_tip
            segments = np.stack([tip[:-1], tip[1:]], axis=1)
            colors = np.empty((len(segments), 2, 3), np.uint8)
            for p in view.score.phases:
                colors[p.phase.start : p.phase.end] = PHASE_COLORS.get(p.phase.name, (120, 120, 120))
            self.path = self.server.scene.add_line_segments(f"{ROOT}/path", segments, colors=colors, thickness=0.014)
            for marker in self.markers:
                marker.remove()
            self.markers = []
            for k, (point, label) in enumerate(zip(view.violation_tip, view.violation_labels)):
                self.markers.append(self.server.scene.add_icosphere(
                    f"{ROOT}/violations/{k}", radius=0.035, color=VIOLATION_COLOR, position=point, cast_shadow=False))
                self.markers.append(self.server.scene.add_label(
                    f"{ROOT}/violations/{k}/label", label, position=(0.0, 0.0, 0.06)))
            self.set_frame(view, 0.0)

    def set_frame(self, view: ScoreView, t: float) -> None:
        """Pose the run's machine and the optimum's ghost at time t (s) of their one clock."""
        if self.run is None or self.optimum is None:
            return
        with self.server.atomic():
            self.run.pose(view.run_q[view.run_at(t)])
            self.optimum.pose(view.optimum_q[view.optimum_at(t)])

    def hide(self) -> None:
        """Take the scored run out of view (its handles stay for the next one)."""
        with self.server.atomic():
            if self.run is not None and self.optimum is not None:
                self.run.frame.visible = self.optimum.frame.visible = False
            for handle in (self.path, *self.markers):
                if handle is not None:
                    handle.remove()
            self.path, self.markers = None, []
