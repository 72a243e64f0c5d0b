"""What a plan ends as: its status (with the command line's exit code), the solver's report, and the
outcome of one path's plan or of a loading cycle's (with the cycle's metrics)."""

from __future__ import annotations

import enum
from collections.abc import Sequence
from dataclasses import dataclass, field, fields

import numpy as np

from workbench.model.hydraulic_state import HydraulicState, PumpCircuit
from workbench.model.robot import JointLimits, RobotModel
from workbench.planner import scp
from workbench.planner.objective import Reference
from workbench.planner.problem import PlanningProblem
from workbench.planner.trajectory import Samples, TimedTrajectory
from workbench.planner.verify import Verification
from workbench.task.curves import JointPath
from workbench.task.request import PlanRequest


class PlanStatus(enum.Enum):
    """How a plan ended; ``exit_code`` is what ``workbench plan`` returns."""

    OK = "ok"
    INVALID_INPUT = "invalid input"
    UNREACHABLE = "unreachable"
    INFEASIBLE = "infeasible"
    SOLVER_INACCURATE = "solver inaccurate"
    SOLVER_FAILED = "solver failed"
    NOT_VERIFIED = "not verified"

    @property
    def exit_code(self) -> int:
        if self is PlanStatus.OK:
            return 0
        if self in (PlanStatus.INVALID_INPUT, PlanStatus.UNREACHABLE, PlanStatus.INFEASIBLE):
            return 2
        return 1


@dataclass(frozen=True)
class SolverReport:
    """What the solves cost (the ``solver`` block of a trajectory file)."""

    backend: str
    status: str
    iterations: int
    scp_iterations: int
    plan_time_s: float
    solves: int = 0
    history: list[float] = field(default_factory=list)  # objective after each jerk pass
    jerk_method: str = "scp"  # the request's jerk method (:data:`workbench.task.request.JERK_METHODS`)


@dataclass(frozen=True)
class PlanOutcome:
    """Result of :func:`plan`.

    Attributes:
        status: how it ended.
        message: one line for the user; names the waypoint, joint, limit and where.
        request: the request as planned.
        limits: the limits the plan respects.
        path: the joint path, once built.
        problem: the convex problem, once built.
        b: (N+1,) ṡ² on the grid of the last solution.
        trajectory: the timed trajectory.
        samples: the uniform-clock samples.
        verification: the time-domain check of ``samples``.
        solver: solve statistics.
        time_s, energy: duration (s) and energy ∫Σ(τ/τ̄)² dt (s) of the plan.
        waypoint: 0-based index of the unreachable waypoint, if that is the fault.
        segment: 0-based index of the segment (waypoint k → k+1) that leaves the workspace.
        jerk_scale: (N+1, n) factors ≤ 1 on the jerk rows' limits after the last pass
            (below 1 where the time-domain check made the loop tighten them).
        power_scale: the same for the available pump power.
        tightening: what the time-domain check took off the other limits (:class:`scp.Tightening`).
        reference: T_ref and E_ref of the objective and how they were had.
        energies: every energy measure of the plan: ``effort``, ``torque`` (s), ``hydraulic_j`` (J).
        hydraulic: cylinder and pump state at every sample, without a hydraulic model None.
        hydraulic_model: what the pump feeds (the cylinders, on the machine the swing motor too) and the pump
            it was computed with.
        power_w: the available pump power the plan respects (W), or None.
        warm_started: the convex loop started from another plan's profile (``warm`` in :func:`plan`).
        robot: the model it was planned on (the machine with its swing for ``(x, y, z, pitch)`` waypoints).
    """

    status: PlanStatus
    message: str
    request: PlanRequest
    limits: JointLimits | None = None
    path: JointPath | None = None
    problem: PlanningProblem | None = None
    b: np.ndarray | None = None
    trajectory: TimedTrajectory | None = None
    samples: Samples | None = None
    verification: Verification | None = None
    solver: SolverReport | None = None
    time_s: float = float("nan")
    energy: float = float("nan")
    waypoint: int | None = None
    segment: int | None = None
    jerk_scale: np.ndarray | None = None
    power_scale: float = 1.0
    tightening: scp.Tightening = field(default_factory=scp.Tightening)
    reference: Reference | None = None
    energies: dict[str, float] = field(default_factory=dict)
    hydraulic: HydraulicState | None = None
    hydraulic_model: PumpCircuit | None = None
    power_w: float | None = None
    warm_started: bool = False
    robot: RobotModel | None = None

    @property
    def ok(self) -> bool:
        return self.status is PlanStatus.OK


@dataclass(frozen=True)
class CycleOutcome(PlanOutcome):
    """A loading cycle's outcome (:mod:`workbench.planner.cycle`): its samples, verification, hydraulic state,
    duration and energies are the legs' joined on one clock, each leg following the previous one's last
    sample (:meth:`leg_starts_s`, :meth:`leg_rows`).

    Attributes:
        legs: every leg's outcome in order, up to and with the first that failed (none if the request was
            refused before any was planned).
        cycle: the cycle's metrics, None unless every leg was planned.
    """

    legs: tuple[PlanOutcome, ...] = ()
    cycle: CycleMetrics | None = None

    @classmethod
    def of(cls, outcome: PlanOutcome, **changes) -> CycleOutcome:
        """``outcome``'s fields with ``changes`` (a leg's outcome made the cycle's)."""
        return cls(**{f.name: getattr(outcome, f.name) for f in fields(PlanOutcome)} | changes)

    def leg_starts_s(self) -> np.ndarray:
        """(L,) when each leg starts on the joined clock (s)."""
        return leg_starts_s(self.legs)

    def leg_rows(self) -> list[slice]:
        """Each leg's rows of the joined samples."""
        return leg_rows(self.legs)


def cycle_metrics(outcome: PlanOutcome) -> CycleMetrics | None:
    """A planned cycle's metrics; None for one path's outcome, or a cycle stopped at a leg."""
    return outcome.cycle if isinstance(outcome, CycleOutcome) else None


def leg_starts_s(legs: Sequence[PlanOutcome]) -> np.ndarray:
    """(L,) when each planned leg starts on a cycle's joined clock (s): where the one before it ends."""
    return np.cumsum([0.0] + [float(leg.samples.t[-1]) for leg in legs[:-1] if leg.samples is not None])


def leg_rows(legs: Sequence[PlanOutcome]) -> list[slice]:
    """Each planned leg's rows of a cycle's joined samples: every later leg's first sample, the previous leg's
    last pose at rest, is not repeated there."""
    rows, start = [], 0
    for i, leg in enumerate(legs):
        if leg.samples is None:
            raise ValueError("every leg must be planned")
        count = len(leg.samples.t) - (1 if i > 0 else 0)
        rows.append(slice(start, start + count))
        start += count
    return rows


@dataclass(frozen=True)
class CycleMetrics:
    """What a loading cycle yields (the ``cycle`` block of a trajectory file).

    Attributes:
        cycle_time_s: both legs' planned durations (s).
        leg_times_s: each leg's duration (s), in the order of ``leg_names``.
        payload_kg: what one cycle loads (kg): the payload the loaded leg carries (with a dig, what it took in).
        tonnes_per_hour: payload per cycle at this cycle time, repeated without pause (t/h).
        energy_per_tonne: the plan's energy measure over the cycle per tonne loaded (its unit per t);
            None with no payload.
        pump_energy_kj_per_tonne: the pump's energy over the cycle per tonne (kJ/t); None with no
            payload or no hydraulic model.
    """

    cycle_time_s: float
    leg_times_s: tuple[float, ...]
    payload_kg: float
    tonnes_per_hour: float
    energy_per_tonne: float | None
    pump_energy_kj_per_tonne: float | None
    leg_names: tuple[str, ...] = ("loaded", "dump", "return")
    """The legs' names: ``dig`` (with a dig), ``loaded``, ``dump``, ``return``."""
    passes_per_truck: int | None = None
    """Cycles that fill the scene's truck's bed struck level (its volume at the soil's density over what a
    cycle loads); None without a dig that cuts soil, or without a truck."""

    def as_dict(self) -> dict:
        return {f.name: list(v) if isinstance(v := getattr(self, f.name), tuple) else v for f in fields(self)}
