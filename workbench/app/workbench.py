"""The controller: what every GUI callback calls, and where plan results are published.

Edits (from any tab, any callback thread; :mod:`workbench.app.edits`) go through
:class:`~workbench.app.state.AppState` under its lock, are mirrored into the shared widgets
and handles, and submit a plan to the :class:`~workbench.app.replanner.Replanner`. Results
arrive on the replanner's thread:
a good plan replaces the one on screen (scene, plots, readout, playback); a failed one
leaves it alone, marks the culprit and notifies the tab that made the edit.

The public methods double as the test interface: tests call them as the GUI would.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import viser

from workbench.app.analysis import Analyst
from workbench.app.analysis_process import ProcessPlanner
from workbench.app.drag import DRAG_STALE_S, DragTracker
from workbench.app.edits import Edits
from workbench.app.exports import export_file
from workbench.app.history import History
from workbench.app.jerk_view import JerkComparison
from workbench.app.notify import Notifier
from workbench.app.page_guard import QUIET_S, TYPING_PAUSE_S, WriteBacks, guard_updates
from workbench.app.panel_handles import Panels
from workbench.app.panels import build_panels
from workbench.app.playback import Clock, Player
from workbench.app.readout import Fault, locate_fault, readout_markdown, status_markdown
from workbench.app.record_tab import RecordSession
from workbench.app.replanner import Job, Replanner
from workbench.app.scene import SceneView
from workbench.app.score_tab import ScoreSession
from workbench.app.settle import Debounce
from workbench.app.state import (
    COARSE_GRID,
    AppState,
    effective_limits,
)
from workbench.app.view import PlanView, bucket_length, cylinder_pressure, fault_segment, plan_view
from workbench.model.dynamics import holdable_payload_kg
from workbench.model.robot import DEFAULT_URDF, RobotModel, load_robot, machine_of
from workbench.planner import BACKENDS, DEFAULT_BACKEND
from workbench.planner.outcome import CycleOutcome, PlanOutcome, cycle_metrics
from workbench.planner.pipeline import WarmPlanner
from workbench.studies import tradeoff
from workbench.studies.tradeoff import Front, PayloadFronts
from workbench.task.request import PlanRequest

CURSOR_PERIOD_S = 0.25
"""How often the plots' time cursor follows playback (each move resends the plot data)."""

SETTLE_S = 0.25
"""This long after the last update from a page, every tab is sent the planned request's values."""

class Workbench(Edits):
    """The browser workbench on a viser server.

    Args:
        server: the viser server to draw on.
        request: the scenario to start with (planned by :meth:`start`).
        robot: the robot model (default: :func:`load_robot` of ``urdf_path``); the workbench plans on its
            four-joint machine (:func:`~workbench.model.robot.machine_of`: the swing, then the arm), and a
            scenario's ``(x, z, pitch)`` waypoints become ``(x, 0, z, pitch)`` (one code path for all).
        urdf_path: the URDF drawn in the scene (its own yourdfpy instances).
        backend: planner back end name (``plan(..., backend=...)``), a setting of the state;
            None: the planner's default (``pipeline.DEFAULT_BACKEND``).
        coarse_grid: grid of the preview plans while a waypoint is dragged.
        plan_fn: the planner ``(request, backend) -> PlanOutcome`` (tests may wrap it); default a
            :class:`WarmPlanner`, each plan warm-started from the last one on its grid.
        fps: playback frame rate.
        analysis: compute the trade-off fronts and the jerk comparison after each full plan
            (in the background, with their own planner calls; ``analysis_fn``, default the real planner
            in a separate process, :class:`ProcessPlanner`).
        front_payloads: the Trade-off tab's payload axis for a plan's payload (kg → payloads, kg);
            default :func:`~workbench.studies.tradeoff.front_payloads` with the robot's rated payload.
        typing_pause_s: a value typed into a box (or a slider's move) is taken once its tab has sent nothing
            newer for this long (s; see :mod:`workbench.app.page_guard`).
    """

    def __init__(
        self,
        server: viser.ViserServer,
        request: PlanRequest,
        robot: RobotModel | None = None,
        urdf_path: Path = DEFAULT_URDF,
        backend: str | None = None,
        coarse_grid: int = COARSE_GRID,
        plan_fn: Callable[[PlanRequest, str], PlanOutcome] | None = None,
        fps: float = 30.0,
        analysis: bool = True,
        analysis_fn: Callable[[PlanRequest, str], PlanOutcome] | None = None,
        front_payloads: Callable[[float], tuple[float, ...]] | None = None,
        typing_pause_s: float = TYPING_PAUSE_S,
    ):
        self.server = server
        self.robot = machine_of(robot if robot is not None else load_robot(urdf_path))  # swing, boom, arm, bucket
        self.joint_labels = tuple(n.removesuffix("_joint") for n in self.robot.joint_names)
        backend = backend or DEFAULT_BACKEND
        self.backends = BACKENDS if backend in BACKENDS else (backend, *BACKENDS)
        self.state = AppState(request, backend, coarse_grid)
        request = self.state.request  # (x, y, z, pitch) waypoints
        self.history = History(request)
        self.view: PlanView | None = None  # the plan on screen (always a good one)
        self.full_view: PlanView | None = None  # the last good plan on the full grid (not a drag's preview)
        self.reference: PlanView | None = None
        self.fault: Fault | None = None  # why the newest request has no plan, if it has none
        self.last_job: Job | None = None  # job of the last result published
        self.last_publish_s = 0.0  # time to draw it (view arrays, scene, plots, readout)
        self.last_published_at = 0.0  # time.time() when it was drawn (comparable with a browser's clock)
        self.published = 0
        self._published = threading.Condition()
        self.drag = DragTracker()
        self._busy_text: str | None = None
        self._last_cursor = 0.0
        self._first_preview: tuple[int, int] | None = None  # (job id, revision) of the coarse plan at start
        planner = WarmPlanner(self.robot)
        self._plan_fn = plan_fn or planner
        # With the session's own planner, a warm-started plan is settled: replanned afresh once the edits stop.
        self._settle_plan = None if plan_fn else (lambda job, out: planner.settle(job.request, job.backend, out))
        self.notes = Notifier(server)

        server.gui.configure_theme(control_width="medium", show_share_button=False, brand_color=(232, 89, 12))
        server.gui.set_panel_label("Excavator workbench")
        self.scene = SceneView(
            server,
            urdf_path,
            self.robot.joint_names,
            bucket_length(self.robot),
            self.drag_waypoint,
            self.select_waypoint,
            cylinders=self.robot.hydraulics.cylinders if self.robot.hydraulics is not None else (),
        )
        self.panels: Panels = build_panels(
            server,
            self,
            request,
            effective_limits(request, self.robot.limits, self.robot.joint_names),
            self.robot.joint_names,
            self.backends,
            backend,
            self.robot.hydraulics,
            self.robot.rated_payload_kg,
        )
        self.plots = self.panels.plots
        self.refusals = 0  # values from a page refused (bad type or range, or an invalid request)
        self.write_backs = WriteBacks()
        self.settle = Debounce(SETTLE_S, self._write_back)  # every tab to the planned request
        self.sweep = Debounce(QUIET_S, lambda: self._sync(force=True))  # ... the tabs it spared too
        self.typing = guard_updates(server, self.panels.inputs(), self._refused_from_page,
                                    lambda client_id, label: self.settle.poke(), self.write_backs,
                                    held=self.panels.typed_inputs(), pause_s=typing_pause_s)
        self.clock = Clock()
        self.player = Player(self.clock, self._frame, fps)
        self.replanner = Replanner(self._plan_fn, self._on_result, self._on_busy, settle=self._settle_plan)
        self.analyst: Analyst | None = None
        self.analysis_planner = ProcessPlanner(resume_after_s=DRAG_STALE_S)  # a lost "drag ended" lets it go on
        if analysis:
            rated = self.robot.rated_payload_kg
            self.analyst = Analyst(
                analysis_fn or self.analysis_planner,
                self._on_front,
                self._on_jerk,
                busy=self._user_busy,
                coarse_grid=coarse_grid,
                payloads=front_payloads or (lambda kg: tradeoff.front_payloads(kg, rated)),
            )
        self.scoring = ScoreSession(
            server, self.panels.score_tab, self.robot, urdf_path, lambda: self.state.request, self.scene.show_machine,
            lambda client, title, body, color: self.notes.notify(client, title, body, color=color, keep=False),
        )
        self.recorder = RecordSession(
            server, self.panels.record_tab, self.scoring, self.robot, urdf_path, self._record_start,
            self.scene.show_machine,
            lambda client, title, body, color: self.notes.notify(client, title, body, color=color, keep=False),
        )
        server.on_client_connect(self._greet)
        server.on_client_disconnect(self.notes.forget)
        self._sync()
        self.write_backs.shown(self.panels.inputs().values())

    # -- lifecycle and waiting (tests, benchmarks, snapshots) --------------------------------

    def start(self) -> None:
        """Start playback and plan the scenario: a coarse plan first (seen within a second or so), then the full one."""
        self.player.start()
        with self.state.lock:
            full = self.state.request.grid <= self.state.coarse_grid
            job = self._submit(preview=not full, change=None, client=None)
            if not full:
                self._first_preview = (job.id, self.state.revision)

    def _record_start(self) -> np.ndarray:
        """(n,) joint angles (rad) a recorded run starts from: the plan on screen's start, else the machine at 0."""
        view = self.view
        return np.zeros(self.robot.dof) if view is None else view.start_q

    def close(self) -> None:
        """Stop everything the workbench runs and wait for its threads: the plan under way is finished first
        (its solver cannot be cut short), the analysis process is ended."""
        self.typing.close()
        self.recorder.close()
        self.scoring.close()
        self.settle.close()
        self.sweep.close()
        self.player.stop()
        self.replanner.close()
        # The analyst stops first, so the solve its process is cut short in is not published.
        if self.analyst is not None:
            self.analyst.stop()
        self.analysis_planner.close()
        if self.analyst is not None:
            self.analyst.close(timeout=None)

    def wait_idle(self, timeout: float | None = None) -> bool:
        """Block until no typed value is held and no plan is pending or running, counting an edit being applied:
        an edit changes the request and then submits its plan, both under the state's lock, so the lock is
        taken first."""
        deadline = None if timeout is None else time.monotonic() + timeout
        while self.typing.pending:  # its pause ends within TYPING_PAUSE_S of the last key press
            if deadline is not None and time.monotonic() > deadline:
                return False
            time.sleep(0.02)
        with self.state.lock:
            pass
        remaining = None if deadline is None else max(0.0, deadline - time.monotonic())
        return self.replanner.wait_idle(remaining)

    def wait_analysis(self, timeout: float | None = None) -> bool:
        """Block until the trade-off fronts and the jerk comparison of the newest full plan are done."""
        return self.analyst is None or self.analyst.wait_idle(timeout)

    def wait_published(self, count: int, timeout: float | None = None) -> bool:
        """Block until at least ``count`` results have been published in total."""
        with self._published:
            return self._published.wait_for(lambda: self.published >= count, timeout)

    @property
    def fronts(self) -> PayloadFronts | None:
        """The trade-off fronts on screen, one per payload (None before the first full plan)."""
        return self.panels.tradeoff.fronts

    @property
    def front(self) -> Front | None:
        """The front at the plan's payload."""
        return self.panels.tradeoff.front

    @property
    def jerk_comparison(self) -> JerkComparison | None:
        """The jerk-limited / jerk-free comparison on screen."""
        return self.panels.jerk_tab.comparison

    # -- playback ---------------------------------------------------------------------------

    def toggle_play(self) -> None:
        self.player.update(Clock.toggle)
        self.panels.set_playback(self.clock.playing, self.clock.duration)

    def seek(self, t: float) -> None:
        """Jump to ``t`` (s) and pause there."""

        def change(clock: Clock) -> None:
            clock.seek(t)
            clock.playing = False

        self.player.update(change)
        self.panels.set_playback(False, self.clock.duration)

    def set_speed(self, speed: float) -> None:
        self.player.update(lambda clock: setattr(clock, "speed", float(speed)))

    def set_loop(self, loop: bool) -> None:
        self.player.update(lambda clock: setattr(clock, "loop", bool(loop)))

    # -- reference and files ----------------------------------------------------------------

    def keep_reference(self) -> None:
        """Pin the plan on screen: ghost traces in the plots, ΔT and ΔE in the readout."""
        with self.state.lock:
            if self.view is None:
                return
            self.reference = self.view
            self._show_view()
            self.panels.buttons["clear_reference"].visible = True

    def clear_reference(self) -> None:
        with self.state.lock:
            self.reference = None
            if self.view is not None:
                self._show_view()
            self.panels.buttons["clear_reference"].visible = False

    def export_file(self, kind: str) -> tuple[str, bytes]:
        """``(filename, content)`` of the plan on screen (``json``, ``csv``, ``replay`` HTML) or the scenario."""
        with self.state.lock:
            request = self.state.request
        return export_file(kind, self.view, request, self.robot)

    def download(self, kind: str, client: viser.ClientHandle | None) -> None:
        """Send an export to the browser tab that asked for it."""
        try:
            name, content = self.export_file(kind)
        except ValueError as exc:
            self.notes.notify(client, "Nothing to export", str(exc), color="yellow", keep=False)
            return
        if client is not None:
            client.send_file_download(name, content, save_immediately=True)
        if kind != "scenario" and self.fault is not None:
            self.notes.notify(
                client,
                "Exported the last good plan",
                "The current settings have no plan; the file holds the plan on screen.",
                color="yellow",
                auto_close_seconds=6.0,
                keep=False,
            )

    # -- internals: results -----------------------------------------------------------------

    def _on_busy(self, job: Job | None) -> None:
        if job is None:
            self._busy_text = None
        else:
            kind = "preview while dragging" if job.preview else "full plan"
            self._busy_text = f"Planning… (grid {job.request.grid}, {kind}, back end {job.backend})"
        self.panels.busy.visible = job is not None
        self._show_status()

    def _on_result(self, job: Job, outcome: PlanOutcome) -> None:
        """Publish a result (replanner thread)."""
        began = time.perf_counter()
        if outcome.ok:
            # A preview at the full grid (small grids) is the full plan.
            view = plan_view(outcome, self.robot, preview=job.preview and job.request.grid < self.state.request.grid)
            with self.state.lock:
                self.view, self.fault = view, None
                if not view.preview:
                    self.full_view = view
                    self.panels.set_payload_held(self._holdable_kg(outcome))
                self.scene.show_fault(None)
                self._show_view()
                self.player.update(lambda clock: clock.set_duration(view.duration))
                self.panels.set_playback(self.clock.playing, view.duration)
                self.notes.clear()
                self._sync()
            if self.analyst is not None and not view.preview:
                self.analysis_planner.resume()
                self.analyst.submit(outcome, job.backend)
        else:
            fault = locate_fault(outcome, job.change, self.fault)
            with self.state.lock:
                self.fault = fault
                if not job.preview and self.view is not None and self.view.preview and self.full_view is not None:
                    self._restore_full_view()  # a refused drag's end: not its last coarse preview
                self.scene.show_fault(fault_segment(outcome))  # over the last good plan's curve, which stays
                self._sync()
                if not job.preview:  # while dragging, the red handle says enough
                    self.notes.notify(job.client_id, fault.title, fault.body(), color="red")
        self._show_status()
        with self.state.lock:
            if self._first_preview is not None and self._first_preview[0] == job.id:
                if self.state.revision == self._first_preview[1]:  # nobody asked for anything else yet
                    self._submit(preview=False, change=None, client=None)
                self._first_preview = None
        with self._published:
            self.last_job = job
            self.last_publish_s = time.perf_counter() - began
            self.last_published_at = time.time()
            self.published += 1
            self._published.notify_all()

    def _holdable_kg(self, outcome: PlanOutcome) -> float | None:
        """With gravity included, the heaviest payload (kg) the arm holds still at every pose of a plan's path that
        carries it (a cycle's return leg does not); None otherwise (no static limit on τ − g)."""
        limits = outcome.limits
        if outcome.request.gravity != "included" or limits is None or outcome.samples is None:
            return None
        # A cycle's legs that carry the payload: the loaded leg and the dump (a dig takes its soil in as it goes).
        metrics = cycle_metrics(outcome)
        loaded = [] if metrics is None or not isinstance(outcome, CycleOutcome) else [
            leg.samples.q for leg, name in zip(outcome.legs, metrics.leg_names)
            if name in ("loaded", "dump") and leg.samples is not None]
        q = np.concatenate(loaded) if loaded else outcome.samples.q
        return holdable_payload_kg(outcome.robot or self.robot, q, limits.effort)

    def _restore_full_view(self) -> None:
        """Show the last good full plan again (under the state lock)."""
        view = self.full_view
        assert view is not None
        self.view = view
        self._show_view()
        self.player.update(lambda clock: clock.set_duration(view.duration))
        self.panels.set_playback(self.clock.playing, view.duration)

    def _show_view(self) -> None:
        view = self.view
        assert view is not None, "shown once a plan is published"
        self.scene.show_plan(view)
        if self.plots is not None:
            self.plots.show(view, self.reference, self.clock.t)
        self.panels.readout.content = readout_markdown(view, self.joint_labels, self.reference)

    def _user_busy(self) -> bool:
        """The analyses wait: a plan is under way, or a waypoint is being dragged."""
        return self.replanner.busy or self.drag.active

    def _on_front(self, fronts: PayloadFronts) -> None:
        """New or grown trade-off fronts (analyst thread)."""
        view = self.view
        self.panels.tradeoff.show(fronts, view.outcome.request.grid if view is not None else None)

    def _on_jerk(self, comparison: JerkComparison | None, pending: bool) -> None:
        self.panels.jerk_tab.show(comparison, pending)

    def _show_status(self) -> None:
        self.panels.status.content = status_markdown(self._busy_text, self.fault, self.view is not None)

    def _frame(self, t: float) -> None:
        """One playback frame (player thread): pose, tip marker, time slider and plot cursor."""
        view = self.view
        if view is None:
            return
        k = view.index_at(t)
        self.scene.set_frame(
            view.q[k],
            view.tip[k],
            None if view.pins is None else view.pins[k],
            cylinder_pressure(view, k),
        )
        now = time.perf_counter()
        if now - self._last_cursor >= CURSOR_PERIOD_S or not self.clock.playing:
            self._last_cursor = now
            # viser's slider handle has a value setter, but mypy takes its Props dataclass's read-only one.
            self.panels.time.value = round(t, 2)  # type: ignore[misc]
            # While dragging, each preview redraws the plots with the cursor; moving it in between
            # would resend all four plots' data (~0.25 MB) 4 times a second on top. (If the previews
            # stop, e.g. the gizmo is held still, the cursor waits: for DRAG_STALE_S at the most.)
            if self.plots is not None and not self.drag.active:
                self.plots.set_cursor(t)

    def _greet(self, client: viser.ClientHandle) -> None:
        """A tab that connects while the newest request has no plan is told why at once."""
        fault = self.fault
        if fault is not None:
            self.notes.notify(client, fault.title, fault.body(), color="red")
