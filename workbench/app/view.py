"""A plan outcome → the arrays the scene, plots and playback draw (numpy only, no viser).

Built once per result on the replanner's worker thread, so GUI callbacks and the
playback clock only index arrays. Coordinates: a task point ``(x, z, pitch)``
lies at ``(x, 0, z)`` in the base frame (the arm's plane is its x–z plane).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from workbench.dynamics import ArmDynamics
from workbench.kinematics import PlanarArm, bucket_point
from workbench.planner.pipeline import PlanOutcome
from workbench.robot import JointLimits, RobotModel

PATH_POINTS = 240
"""Points of the bucket-tip polyline."""

PLOT_KINDS = ("velocity", "acceleration", "jerk", "effort")


def task_to_world(waypoints: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """Task points (W, 3) of ``(x, z, pitch)`` → base-frame positions (W, 3) ``(x, 0, z)``."""
    wp = np.atleast_2d(np.asarray(waypoints, float))
    return np.stack([wp[:, 0], np.zeros(len(wp)), wp[:, 1]], axis=1)


def world_to_task(position: npt.ArrayLike) -> tuple[float, float]:
    """A base-frame position (3,) → ``(x, z)`` in the arm's plane (the y offset is dropped)."""
    p = np.asarray(position, float)
    return float(p[0]), float(p[2])


def bucket_length(robot: RobotModel) -> float:
    """Distance from the bucket joint to the teeth (m)."""
    return float(np.linalg.norm(PlanarArm.from_robot(robot).vectors[2]))


def pitch_segment(pitch: float, length: float) -> npt.NDArray[np.float64]:
    """(2, 3) segment from a waypoint back to where the bucket joint would be, relative to the waypoint.

    The bucket pitch is the angle of the bucket's x axis (joint → teeth) above the horizontal.
    """
    back = -length * np.array([np.cos(pitch), 0.0, np.sin(pitch)])
    return np.stack([np.zeros(3), back])


@dataclass(frozen=True)
class PlanView:
    """What is drawn of one plan.

    Attributes:
        outcome: the plan (status OK, with samples).
        t: (K,) sample times (s), uniform at ``rate_hz``.
        q: (K, n) joint angles (rad), for ``ViserUrdf.update_cfg``.
        tip: (K, 3) bucket-tip position in the base frame (m).
        path: (M, 3) the planned bucket-tip curve in the base frame (m).
        series: {kind: (K, n)} joint velocity (rad/s), acceleration (rad/s²),
            jerk (rad/s³) and torque (N·m; τ − g when gravity is compensated).
        limits: {kind: (n,)} the limits the plan respects, same kinds.
        duration: plan duration T (s).
        energy: ∫Σ(τ/τ̄)² dt (s).
        rate_hz: sample rate.
        preview: planned at the coarse grid while dragging.
    """

    outcome: PlanOutcome
    t: npt.NDArray[np.float64]
    q: npt.NDArray[np.float64]
    tip: npt.NDArray[np.float64]
    path: npt.NDArray[np.float64]
    series: dict[str, npt.NDArray[np.float64]]
    limits: dict[str, npt.NDArray[np.float64]]
    duration: float
    energy: float
    rate_hz: float
    preview: bool = False

    def index_at(self, t: float) -> int:
        """Index of the sample at time ``t`` (s), clamped to the plan."""
        return int(np.clip(round(t * self.rate_hz), 0, len(self.t) - 1))

    @property
    def start_q(self) -> npt.NDArray[np.float64]:
        return self.q[0]

    @property
    def end_q(self) -> npt.NDArray[np.float64]:
        return self.q[-1]


def plan_view(outcome: PlanOutcome, robot: RobotModel, preview: bool = False) -> PlanView:
    """The drawable arrays of a planned outcome (it must hold samples)."""
    sm = outcome.samples
    if sm is None or outcome.path is None or outcome.limits is None:
        raise ValueError(f"nothing to draw: {outcome.message}")
    tip = bucket_point(robot, sm.q, robot.tip)
    path = task_to_world(outcome.path.cartesian(np.linspace(0.0, 1.0, PATH_POINTS)))
    torque = sm.tau
    if outcome.request.gravity == "compensated":
        zero = np.zeros_like(sm.q)
        torque = torque - ArmDynamics(robot, outcome.request.payload_kg).inverse_dynamics(sm.q, zero, zero)
    series = {"velocity": sm.qd, "acceleration": sm.qdd, "jerk": sm.qddd, "effort": torque}
    limits: JointLimits = outcome.limits
    return PlanView(
        outcome=outcome,
        t=sm.t,
        q=sm.q,
        tip=tip,
        path=path,
        series=series,
        limits={kind: np.asarray(getattr(limits, kind), float) for kind in PLOT_KINDS},
        duration=float(outcome.time_s),
        energy=float(outcome.energy),
        rate_hz=float(sm.rate_hz),
        preview=preview,
    )
