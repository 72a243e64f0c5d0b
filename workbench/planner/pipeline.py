"""The whole planning pipeline: request → path → dynamics → convex solves → verified trajectory.

:func:`plan` never raises for bad input or solver trouble: it returns a
:class:`PlanOutcome` whose ``status`` says what happened and ``message`` where.

Jerk loop (``jerk_method = "scp"``): solve jerk-free, then repeatedly solve with
the jerk rows linearised at the last solution (:class:`JerkModel`); each pass is
feasible for the discrete jerk limit and, for fixed rows, does not raise the
cost. Every pass is verified in the time domain; where the continuous
trajectory exceeds a limit (it can differ from the discrete rows between grid
points), those rows are tightened by the excess. The loop ends when a pass
verifies and has settled (``SCP_TOLERANCE``): its cost is within that of the
previous pass's, or its linearisation is that tight at its own solution (no row
would loosen by more if linearised again there, so another pass cannot gain).
"""

from __future__ import annotations

import enum
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from workbench.config import PlanRequest, RequestError
from workbench.dynamics import ArmDynamics, path_dynamics
from workbench.limits import JerkRows, acceleration_rows, torque_rows, velocity_bound
from workbench.path import JointPath, PathError, joint_path
from workbench.planner.problem import JerkModel, PlanningProblem, SolveResult
from workbench.robot import JointLimits, RobotModel
from workbench.trajectory import Samples, TimedTrajectory, timed_trajectory
from workbench.verify import Verification, path_deviation, verify

SCP_TOLERANCE = 1e-3  # relative cost change (or linearisation slack) that ends the jerk loop
MAX_SOLVES = 30
TIGHTEN_MARGIN = 0.999  # extra factor when a verified velocity, acceleration or torque limit is tightened
JERK_MARGIN = 0.98  # the same for jerk rows: their excess moves as the profile reshapes, so overshoot a little
MAX_WARM_CHAIN = 16  # warm-started plans in a row (WarmPlanner) before one from scratch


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

    @property
    def ok(self) -> bool:
        return self.status is PlanStatus.OK


def build_problem(
    robot: RobotModel, path: JointPath, request: PlanRequest, limits: JointLimits
) -> tuple[PlanningProblem, ArmDynamics]:
    """The convex problem of ``request`` on the path (grid of ``request.grid`` segments)."""
    s = np.linspace(0.0, 1.0, request.grid + 1)
    mid = (s[1:] + s[:-1]) / 2
    _, dq, _, _ = path.evaluate(s)
    q_m, dq_m, ddq_m, _ = path.evaluate(mid)
    dynamics = ArmDynamics(robot, request.payload_kg)
    dyn_mid = path_dynamics(dynamics, mid, q_m, dq_m, ddq_m)
    acc = acceleration_rows(dq_m, ddq_m, limits.acceleration)
    torque = torque_rows(dyn_mid, limits.effort, request.gravity)
    problem = PlanningProblem(
        s=s,
        velocity=velocity_bound(dq, limits.velocity),
        acceleration=acc,
        torque=None if request.ignore_torque else torque,
        energy=torque,
        effort=limits.effort,
        jerk=JerkRows(acc, limits.jerk) if request.jerk else None,
        eta=request.eta,
    )
    return problem, dynamics


def static_load_check(problem: PlanningProblem, request: PlanRequest, robot: RobotModel) -> str | None:
    """Why the payload cannot be held at all (gravity alone beyond the effort limit), or None."""
    if problem.torque is None or request.gravity != "included":
        return None
    ratio = np.abs(problem.torque.offset) / problem.torque.bound
    n, j = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
    if ratio[n, j] <= 1.0:
        return None
    s_mid = (problem.s[n] + problem.s[n + 1]) / 2
    return (
        f"payload {request.payload_kg:g} kg is too heavy: holding it needs {abs(problem.torque.offset[n, j]):.0f} N·m "
        f"at {robot.joint_names[j]} (s={s_mid:.3f}), its effort limit is {problem.torque.bound[j]:.0f} N·m"
    )


def tightened(problem: PlanningProblem, ratios: dict[str, np.ndarray]) -> PlanningProblem:
    """The problem with velocity, acceleration and torque bounds divided by the verified excess."""
    changes = {}
    over = {k: np.maximum(r, 1.0) / TIGHTEN_MARGIN for k, r in ratios.items()}
    if np.any(ratios["velocity"] > 1):
        # b_max is min_i (v_i/q_i')²: shrink it by the worst excess (conservative).
        changes["velocity"] = replace(problem.velocity, b_max=problem.velocity.b_max / over["velocity"].max() ** 2)
    if np.any(ratios["acceleration"] > 1):
        acc = replace(problem.acceleration, bound=problem.acceleration.bound / over["acceleration"])
        changes["acceleration"] = acc
        if problem.jerk is not None:
            changes["jerk"] = replace(problem.jerk, acceleration=acc)
    if problem.torque is not None and np.any(ratios["effort"] > 1):
        changes["torque"] = replace(problem.torque, bound=problem.torque.bound / over["effort"])
    return replace(problem, **changes)


def tightened_jerk_scale(scale: np.ndarray, traj: TimedTrajectory, t: np.ndarray, ratio: np.ndarray) -> np.ndarray:
    """Divide each jerk row's scale (N+1, n) by the time-domain excess ``ratio`` (K, n) at times t (K,).

    Row r spans the time between the midpoints of segments r−1 and r; a sample's
    excess is charged to its row and both neighbours (finite differences spread).
    """
    dt = np.diff(traj.grid_t)
    mids = np.concatenate([[0.0], traj.grid_t[:-1] + dt / 2, [traj.duration]])
    rows = np.clip(np.searchsorted(mids, t) - 1, 0, len(scale) - 1)
    if np.any(np.diff(rows) < 0):  # each row's samples must be one run (a clock is in order already)
        order = np.argsort(rows, kind="stable")
        rows, ratio = rows[order], ratio[order]
    own = np.ones_like(scale)  # per row, the largest excess of its own samples (1 if none)
    first = np.flatnonzero(np.diff(rows, prepend=-1))  # where each row's run of samples starts
    own[rows[first]] = np.maximum(np.maximum.reduceat(ratio, first, axis=0), 1.0)
    excess = own.copy()
    np.maximum(excess[1:], own[:-1], out=excess[1:])
    np.maximum(excess[:-1], own[1:], out=excess[:-1])
    return scale / np.where(excess > 1.0, excess / JERK_MARGIN, 1.0)


BACKENDS = ("banded", "clarabel")
DEFAULT_BACKEND = "banded"
REFERENCE_BACKEND = "clarabel"


def _backend(name: str) -> Callable[..., SolveResult]:
    """The solve function of a back end; cvxpy is imported only for Clarabel."""
    if name == "banded":
        from workbench.planner import banded_backend

        return banded_backend.solve
    if name == "clarabel":
        from workbench.planner import clarabel_backend

        return clarabel_backend.solve
    raise RequestError(f"backend: unknown {name!r}, expected one of {BACKENDS}")


def plan(
    request: PlanRequest, robot: RobotModel, backend: str = DEFAULT_BACKEND, warm: PlanOutcome | None = None
) -> PlanOutcome:
    """Plan, time and verify ``request`` on ``robot``; see :class:`PlanOutcome`.

    If a back end other than the reference fails or its plan does not verify,
    the plan is redone with the reference (Clarabel) and the message says so;
    ``plan_time_s`` then covers both attempts.

    ``warm``: a good plan of a nearby request on the same grid (the previous drag
    position, say). Its ṡ² profile is the solver's starting point, and the jerk loop
    starts linearised there, with its tightened jerk rows, instead of from a
    jerk-free solve; the plan is verified just the same. Ignored if it does not fit.
    """
    start = time.perf_counter()
    outcome = _plan_with(request, robot, backend, start, warm)
    # A one-pass plan that does not verify is the baseline's own result, not the back end's fault.
    suspect = outcome.status in (PlanStatus.SOLVER_FAILED, PlanStatus.SOLVER_INACCURATE) or (
        outcome.status is PlanStatus.NOT_VERIFIED and request.jerk_method == "scp"
    )
    if backend == REFERENCE_BACKEND or not suspect:
        return outcome
    retry = _plan_with(request, robot, REFERENCE_BACKEND, start)
    note = f"the {backend} back end ended '{outcome.status.value}', so {REFERENCE_BACKEND} planned it"
    return replace(retry, message=f"{retry.message} ({note})")


class WarmPlanner:
    """:func:`plan` for a replanning session: each plan starts from the last good plan on its grid.

    Consecutive requests of an interactive session (drag steps, slider moves) are
    close, so the previous plan is a good start (see ``warm`` in :func:`plan`). The
    jerk rows' tightening is carried along and only ever grows, so after
    ``MAX_WARM_CHAIN`` warm plans in a row the next one starts from scratch: the
    plans stay within about 0.1 % of a fresh plan's duration. For one caller at a
    time (the workbench's replanning thread).
    """

    def __init__(self, robot: RobotModel) -> None:
        self.robot = robot
        self._last: dict[int, tuple[PlanOutcome, int]] = {}  # grid → (last good plan, warm plans before it)

    def __call__(self, request: PlanRequest, backend: str = DEFAULT_BACKEND) -> PlanOutcome:
        last, chain = self._last.get(request.grid, (None, 0))
        warm = last if chain < MAX_WARM_CHAIN else None
        out = plan(request, self.robot, backend=backend, warm=warm)
        if out.ok:
            self._last[request.grid] = (out, 0 if warm is None else chain + 1)
        return out


def _warm_profile(warm: PlanOutcome | None, request: PlanRequest, dof: int) -> tuple[np.ndarray, np.ndarray] | None:
    """(b (N+1,), jerk scale (N+1, n)) of ``warm`` if it can start ``request``'s plan, else None."""
    n = request.grid + 1
    if warm is None or not warm.ok or warm.b is None or warm.b.shape != (n,):
        return None
    scale = warm.jerk_scale if warm.jerk_scale is not None and warm.jerk_scale.shape == (n, dof) else None
    return warm.b, np.ones((n, dof)) if scale is None else scale


def _plan_with(
    request: PlanRequest, robot: RobotModel, backend: str, start: float, warm: PlanOutcome | None = None
) -> PlanOutcome:
    """:func:`plan` with one back end; ``start`` is when the request arrived (perf_counter)."""
    try:
        request = request.validate()
        solve = _backend(backend)
    except RequestError as exc:
        return PlanOutcome(PlanStatus.INVALID_INPUT, str(exc), request)
    limits = request.joint_limits(robot.limits)
    try:
        path = joint_path(robot, np.array(request.waypoints))
    except PathError as exc:
        return PlanOutcome(PlanStatus.UNREACHABLE, str(exc), request, limits, waypoint=exc.waypoint, segment=exc.segment)
    problem, dynamics = build_problem(robot, path, request, limits)
    base = PlanOutcome(PlanStatus.INFEASIBLE, "", request, limits, path, problem)
    reason = static_load_check(problem, request, robot)
    if reason:
        return replace(base, message=reason)

    stats = {"iterations": 0, "solves": 0, "scp": 0}
    history: list[float] = []
    last_status = "optimal"

    def report() -> SolverReport:
        return SolverReport(backend, last_status, stats["iterations"], stats["scp"], time.perf_counter() - start,
                            stats["solves"], history)

    def run(current: PlanningProblem, model: JerkModel | None, warm: np.ndarray | None = None) -> np.ndarray | PlanOutcome:
        """One convex solve (warm-started from ``warm`` where the back end can); an outcome if it failed."""
        nonlocal last_status
        result = solve(current, model, warm_start=warm)
        stats["solves"] += 1
        stats["iterations"] += result.iterations
        last_status = result.status
        if result.b is not None:
            return result.b
        if result.status == "infeasible":
            msg = "no trajectory satisfies the limits along this path (the solver proved the problem infeasible)"
            return replace(base, message=msg, solver=report())
        return replace(base, status=PlanStatus.SOLVER_FAILED, message=f"solver failed: {result.message}",
                       solver=report())

    def check(b: np.ndarray) -> tuple[TimedTrajectory, np.ndarray, Verification]:
        """Time b and check every limit on the uniform clock (the path check waits for the last pass)."""
        traj = timed_trajectory(path, problem.s, b, smooth=request.jerk)
        t = traj.clock(request.sample_rate_hz)
        ver = verify(robot, limits, t, traj.positions(t), request.payload_kg, request.gravity,
                     check_torque=not request.ignore_torque, check_jerk=request.jerk)
        s_at = traj.path_state(np.array([v.time_s for v in ver.violations]))[0]
        return traj, t, replace(ver, violations=[replace(v, s=float(x)) for v, x in zip(ver.violations, s_at)])

    current = problem
    scale = np.ones((problem.n_segments + 1, robot.dof))
    one_pass = request.jerk_method == "one-pass"
    start_from = None if one_pass else _warm_profile(warm, request, robot.dof)
    if start_from is not None and current.jerk is not None:
        b, scale = start_from  # the first linearisation point and the rows tightened there
    else:  # jerk-free: the plan itself, or the first linearisation point
        b = run(replace(current, jerk=None), None, warm=None if start_from is None else start_from[0])
    while not isinstance(b, PlanOutcome):
        if current.jerk is not None:
            model = JerkModel.linearised(current.jerk, b, current.ds, scale, frozen=one_pass)
            b = run(current, model, warm=b)
            if isinstance(b, PlanOutcome):
                break
            stats["scp"] += 1
            history.append(current.objective(b))
        traj, t, ver = check(b)
        settled = current.jerk is None or (
            model.slack_of_linearisation(b, current.ds) <= SCP_TOLERANCE
            or (len(history) >= 2 and abs(history[-2] - history[-1]) <= SCP_TOLERANCE * abs(history[-1]))
        )
        if (ver.passed and settled) or one_pass or stats["solves"] >= MAX_SOLVES:
            break
        if not ver.passed:
            # The continuous trajectory exceeded a limit somewhere: tighten there and go on.
            if current.jerk is not None:
                scale = tightened_jerk_scale(scale, traj, t, ver.jerk_ratio)
            current = tightened(current, ver.ratios)
            if current.jerk is None:
                b = run(current, None)
    if isinstance(b, PlanOutcome):
        return b

    samples = traj.sample(request.sample_rate_hz, dynamics)
    path_error, pitch_error = path_deviation(robot, samples.q, path.cartesian)
    ver = replace(ver, path_error_m=path_error, pitch_error_rad=pitch_error)
    time_s, energy = traj.duration, samples_energy(samples, traj.duration, limits, request, dynamics)
    out = replace(base, status=PlanStatus.OK, b=b, trajectory=traj, samples=samples, verification=ver, time_s=time_s,
                  energy=energy, solver=report(), jerk_scale=scale if current.jerk is not None else None)
    if not ver.passed:
        status = PlanStatus.SOLVER_INACCURATE if last_status == "inaccurate" else PlanStatus.NOT_VERIFIED
        return replace(out, status=status, message="verification failed: " + "; ".join(ver.failures()))
    if last_status == "inaccurate":
        return replace(out, message="verified (the solver reported reduced accuracy)")
    return replace(out, message="verified")


def samples_energy(samples: Samples, duration: float, limits: JointLimits, request: PlanRequest, dynamics: ArmDynamics) -> float:
    """E = ∫ Σ (τ_i/τ̄_i)² dt of the sampled trajectory (trapezoid), τ − g when compensated (s)."""
    tau = samples.tau
    if request.gravity == "compensated":
        zero = np.zeros_like(samples.q)
        tau = tau - dynamics.inverse_dynamics(samples.q, zero, zero)
    power = ((tau / limits.effort) ** 2).sum(axis=1)
    return float(np.trapezoid(power, np.minimum(samples.t, duration)))  # rest after T costs nothing
