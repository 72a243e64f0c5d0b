"""One path's plan, rest to rest: request → path → dynamics → convex solves → verified trajectory.

:func:`plan_leg` never raises for bad input or solver trouble: it returns a
:class:`~workbench.planner.outcome.PlanOutcome` whose ``status`` says what happened and ``message`` where.
The solves themselves are the sequential convex loop of :mod:`workbench.planner.scp`;
the weighing of time against energy is :mod:`workbench.planner.objective`'s.
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from workbench.model.hydraulic_state import hydraulic_state
from workbench.model.robot import JointLimits, RobotDescriptionError, RobotModel, machine_of
from workbench.planner import BACKENDS, DEFAULT_BACKEND, REFERENCE_BACKEND, caches, scp
from workbench.planner.hydraulic_limits import pressure_rows
from workbench.planner.limits import JerkRows, curvature_jump_scale, torque_rows
from workbench.planner.objective import (
    MEASURE_KEYS,
    REFERENCE_GRID,
    Reference,
    energy_measures,
    reference_description,
)
from workbench.planner.outcome import PlanOutcome, PlanStatus, SolverReport
from workbench.planner.problem import Backend, PathOnGrid, PlanningProblem, SolveStatus, build_problem
from workbench.planner.trajectory import TimedTrajectory, timed_trajectory
from workbench.planner.verify import Gravity, HydraulicLimits, Verification, path_deviation, verify
from workbench.task.curves import JointPath, PathError
from workbench.task.request import PlanRequest, RequestError
from workbench.task.work_bounds import check_samples, duration_lower_bound

TANGENT_REST_MARGIN = 0.9
"""``tangent``'s factor on the limits of the :data:`TANGENT_REST_ROWS` jerk rows at each rest end: there the
jerk's term 3q″ṡs̈ grows across the long first (last) gaps faster than the rows' difference sees it."""
TANGENT_REST_ROWS = 3
TANGENT_FIRST_MARGIN = 0.99
"""``tangent``'s factor on every jerk row's limit at the solution without jerk rows, for the rest of what a row cannot
see there (the path's q′ and q″ changing over a gap): that pass is a jerk-feasible start, its own duration is not kept."""
TANGENT_HELD = 1.01
"""A linearisation point whose discrete jerk is within this share of the limit holds the jerk rows (a pass's
solution): ``tangent``'s margins are then measured on its own timed trajectory."""
TANGENT_SAMPLES = 6
"""Times per jerk row's gap at which ``tangent`` takes the timed trajectory's jerk for its margins."""
TANGENT_PASSES = 2
"""``tangent`` ends at the first verified pass from this one on: the first pass, linearised at the solution without
jerk rows, is feasible but slow; the second, linearised at the first, is close to where the loop settles. From a
nearby plan (``warm``) the first pass is already linearised near there: it ends at the first verified pass."""

def static_load_check(on_grid: PathOnGrid, request: PlanRequest, limits: JointLimits, robot: RobotModel) -> str | None:
    """Why the arm cannot even move slowly somewhere on the path (its weight, and the soil it cuts, beyond an
    effort limit or a cylinder's relief pressure), or None.

    The soil is named as the cause where the machine could hold the pose without it; otherwise the payload
    when the limit is the robot's own, the limit when the request lowered it.
    """
    dyn = on_grid.dynamics_mid
    cut = request.soil_cut
    soil = "" if cut is None else f" and cutting {request.soil}"
    if request.gravity == "included" or dyn.external is not None:
        gravity: Gravity = "compensated" if request.gravity == "compensated" else "included"
        torque = torque_rows(dyn, limits.effort, gravity)
        ratio = np.abs(torque.offset) / torque.bound
        n, j = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
        if ratio[n, j] > 1.0:
            s_mid = (on_grid.s[n] + on_grid.s[n + 1]) / 2
            joint, needed, bound = robot.joint_names[j], abs(torque.offset[n, j]), torque.bound[j]
            where = f"needs {needed:.0f} N·m at {joint} (s={s_mid:.3f})"
            without = 0.0 if dyn.external is None else abs(torque.offset[n, j] - dyn.external[n, j])
            if dyn.external is not None and without <= bound:
                return (f"soil {request.soil!r} cannot be cut along this path: holding the bucket against it {where}, "
                        f"{joint}'s effort limit is {bound:.0f} N·m")
            if bound < robot.limits.effort[j]:
                return (f"{joint}'s effort limit {bound:.0f} N·m is too low: holding the arm with its "
                        f"{request.payload_kg:g} kg payload{soil} {where}")
            return (f"payload {request.payload_kg:g} kg is too heavy: holding it{soil} {where}, its effort limit is "
                    f"{bound:.0f} N·m")
    hyd = robot.pump_circuit
    if cut is not None and dyn.external is not None and request.hydraulics and hyd is not None and on_grid.arms is not None:
        rows = pressure_rows(dyn, on_grid.arms.moment_mid, hyd.cap_areas, hyd.rod_areas, hyd.relief_pa)
        ratio = np.abs(rows.offset) / rows.bound
        n, j = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
        if ratio[n, j] > 1.0:
            s_mid = (on_grid.s[n] + on_grid.s[n + 1]) / 2
            return (f"soil {request.soil!r} cannot be cut along this path: at s={s_mid:.3f} the teeth are "
                    f"{float(cut.depth_m(robot, on_grid.q_mid[n])[0]):.2f} m deep and {robot.joint_names[j]}'s cylinder "
                    f"would need {ratio[n, j]:.2f} × its relief pressure to hold the bucket against it")
    return None


def backend_solve(name: str) -> Backend:
    """The solve function of a back end; cvxpy is imported only for Clarabel."""
    if name == "banded":
        from workbench.planner import banded_backend

        return banded_backend.solve
    if name == "clarabel":
        from workbench.planner import clarabel_backend

        return clarabel_backend.solve
    raise RequestError(f"backend: unknown {name!r}, expected one of {BACKENDS}")


def plan_leg(
    request: PlanRequest, robot: RobotModel, backend: str = DEFAULT_BACKEND, warm: PlanOutcome | None = None
) -> PlanOutcome:
    """Plan, time and verify ``request``, one path rest to rest, on ``robot``; see :class:`PlanOutcome`.

    If a back end other than the reference fails or its plan does not verify,
    the plan is redone with the reference (Clarabel) and the message says so;
    ``plan_time_s`` then covers both attempts. The pump's energy as the measure is
    always planned by the reference (see :mod:`workbench.planner.objective`).

    ``warm``: a good plan of a nearby request on the same grid (the previous drag
    position, say). Its ṡ² profile is the solver's starting point, and the convex loop
    starts linearised there, with its tightened rows, instead of from a solve without
    the non-convex limits; the plan is verified just the same. Ignored if it does not fit.
    """
    start = time.perf_counter()
    if request.energy == "hydraulic" and backend != REFERENCE_BACKEND:
        outcome = _plan_with(request, robot, REFERENCE_BACKEND, start, warm)
        note = f"the pump's energy is optimised by the {REFERENCE_BACKEND} back end, not {backend}"
        return replace(outcome, message=f"{outcome.message} ({note})")
    outcome = _plan_with(request, robot, backend, start, warm)
    # A one-pass plan that does not verify is the baseline's own result, not the back end's fault.
    suspect = outcome.status in (PlanStatus.SOLVER_FAILED, PlanStatus.SOLVER_INACCURATE) or (
        outcome.status is PlanStatus.NOT_VERIFIED and request.jerk_method != "one-pass"
    )
    if backend == REFERENCE_BACKEND or not suspect:
        return outcome
    retry = _plan_with(request, robot, REFERENCE_BACKEND, start)
    note = f"the {backend} back end ended '{outcome.status.value}', so {REFERENCE_BACKEND} planned it"
    return replace(retry, message=f"{retry.message} ({note})")


def _warm_profile(warm: PlanOutcome | None, request: PlanRequest,
                  dof: int) -> tuple[np.ndarray, np.ndarray, float, scp.Tightening] | None:
    """(b (N+1,), jerk scale (N+1, n), power scale, tightening) of ``warm`` if it can start ``request``'s plan,
    else None."""
    n = request.grid + 1
    if warm is None or not warm.ok or warm.b is None or warm.b.shape != (n,) or request.jerk_method == "one-pass":
        return None
    scale = warm.jerk_scale if warm.jerk_scale is not None and warm.jerk_scale.shape == (n, dof) else None
    return warm.b, np.ones((n, dof)) if scale is None else scale, warm.power_scale, warm.tightening


def _power_w(request: PlanRequest, robot: RobotModel) -> float | None:
    """The pump power the plan must respect (W), or None without hydraulic limits."""
    if not request.hydraulics or robot.hydraulics is None:
        return None
    return robot.hydraulics.pump.default_power_w if request.pump_power_kw is None else 1e3 * request.pump_power_kw


def tangent_jerk_scale(path: JointPath, problem: PlanningProblem, b: np.ndarray) -> np.ndarray:
    """``tangent``'s factors (N+1, n) on the jerk rows' limits for a pass linearised at b (N+1,).

    At a point whose jerk rows hold (a pass's solution, a warm plan's), the margins are what the
    timed trajectory there shows: per row, how far its jerk on the gap (at
    :data:`TANGENT_SAMPLES` times) rises above the row's own value. At the solution without jerk rows
    (whose jerk the rows do not bound) they are the path's q‴ changing inside each row's gap
    (:func:`~workbench.planner.limits.curvature_jump_scale`) and :data:`TANGENT_REST_MARGIN` at the rest ends.
    No factor falls below 0.1.
    """
    rows = problem.jerk
    assert rows is not None, "only for jerk-limited problems"
    a, b_mid, dt = problem.split(b)
    discrete = np.abs(rows.jerk(a, b_mid, dt))  # (N+1, n)
    if np.max(discrete / rows.bound) > TANGENT_HELD:
        scale = TANGENT_FIRST_MARGIN * curvature_jump_scale(problem.s, b, path.knots, path.spline, rows.bound)
        ends = np.r_[:TANGENT_REST_ROWS, -TANGENT_REST_ROWS:0]
        scale[ends] = np.minimum(scale[ends], TANGENT_REST_MARGIN)
        return scale
    traj = timed_trajectory(path, problem.s, b, linear_acceleration=True)
    points = JerkRows.point_times(traj.grid_t)
    share = (np.arange(TANGENT_SAMPLES) + 0.5) / TANGENT_SAMPLES
    t = (points[:-1, None] + np.diff(points)[:, None] * share).ravel()
    jerk = np.abs(traj.at(t)[3]).reshape(len(points) - 1, TANGENT_SAMPLES, -1).max(axis=1)
    return np.maximum(1.0 - np.maximum(jerk - discrete, 0.0) / rows.bound, 0.1)


def task_reference(request: PlanRequest, robot: RobotModel, path: JointPath, limits: JointLimits,
                   solve: Backend) -> Reference:
    """T_ref and E_ref of ``request``'s task (see :mod:`workbench.planner.objective`), cached per task."""
    if request.reference_time_s is not None and request.reference_energy is not None:
        return Reference(request.reference_time_s, request.reference_energy, "given by the request")
    grid = min(request.grid, REFERENCE_GRID)

    def compute() -> Reference:
        ref_request = request.updated(payload_kg=robot.rated_payload_kg, eta=1.0, jerk=False, grid=grid)
        problem, _ = build_problem(robot, path, ref_request, limits, eta=1.0, power_w=None)
        result = solve(problem)
        if result.b is None:
            raise scp.SolveFailed(result)
        time_s, energy = problem.time_and_energy(result.b)
        return Reference(time_s, energy, reference_description(robot.rated_payload_kg, grid))

    return caches.CACHES.reference(robot, request, compute)


def _plan_with(
    request: PlanRequest, robot: RobotModel, backend: str, start: float, warm: PlanOutcome | None = None
) -> PlanOutcome:
    """:func:`plan` with one back end; ``start`` is when the request arrived (perf_counter)."""
    try:
        robot = machine_of(robot) if request.spatial else robot
        request = request.validate(robot.joint_names)
        solve = backend_solve(backend)
        if request.energy == "hydraulic" and robot.hydraulics is None:
            raise RequestError("energy: 'hydraulic' needs the robot's hydraulics (hydraulics.yaml next to the URDF)")
        if request.limit_set == "machine" and robot.pump_circuit is None:
            raise RequestError("limit_set: 'machine' needs the robot's hydraulics (hydraulics.yaml next to the URDF)")
        limits = request.joint_limits(robot.limits, robot.joint_names)
    except RequestError as exc:
        return PlanOutcome(PlanStatus.INVALID_INPUT, str(exc), request)
    except RobotDescriptionError as exc:  # (x, y, z, pitch) waypoints for a URDF without a swing
        return PlanOutcome(PlanStatus.INVALID_INPUT, f"waypoints: [x, y, z, pitch] needs the machine's swing ({exc})",
                           request)
    try:
        path = caches.CACHES.joint_path(robot, request.waypoints)
    except PathError as exc:
        return PlanOutcome(PlanStatus.UNREACHABLE, str(exc), request, limits, waypoint=exc.waypoint, segment=exc.segment,
                           robot=robot)
    # The path, not its timing, meets the obstacles: one check per path, however often it is replanned.
    clearance = caches.CACHES.clearance(robot, request.scene, request.waypoints)
    if not clearance.ok:
        return PlanOutcome(PlanStatus.UNREACHABLE, clearance.message, request, limits, path, segment=clearance.segment,
                           robot=robot)
    power_w = _power_w(request, robot)
    base = PlanOutcome(PlanStatus.INFEASIBLE, "", request, limits, path, power_w=power_w, robot=robot)

    def report(state: scp.LoopState | None, status: SolveStatus) -> SolverReport:
        elapsed = time.perf_counter() - start
        if state is None:  # failed before the loop began (the task's reference)
            return SolverReport(backend, status.value, 0, 0, elapsed, 0, [], request.jerk_method)
        return SolverReport(backend, status.value, state.iterations, state.passes, elapsed, state.solves,
                            state.history, request.jerk_method)

    def failed(exc: scp.SolveFailed, state: scp.LoopState | None = None) -> PlanOutcome:
        if exc.result.status is SolveStatus.INFEASIBLE:
            msg = "no trajectory satisfies the limits along this path (the solver proved the problem infeasible)"
            return replace(base, message=msg, solver=report(state, exc.result.status))
        return replace(base, status=PlanStatus.SOLVER_FAILED, message=f"solver failed: {exc.result.message}",
                       solver=report(state, exc.result.status))

    on_grid = caches.CACHES.on_grid(robot, request.waypoints, request.grid, request.payload_kg, request.soil_cut)
    reason = static_load_check(on_grid, request, limits, robot)
    if reason:
        return replace(base, message=reason)
    try:
        reference = task_reference(request, robot, path, limits, solve)
    except scp.SolveFailed as exc:
        out = failed(exc)
        return replace(out, message=f"{out.message} (while planning the task's reference)")
    problem, dynamics = build_problem(robot, path, request, limits, reference.solver_weight(request.eta), power_w,
                                      on_grid)
    base = replace(base, problem=problem, reference=reference)
    too_long = check_samples(duration_lower_bound(problem.s, problem.velocity.b_max), request.sample_rate_hz)
    if too_long:
        return replace(base, status=PlanStatus.INVALID_INPUT, message=too_long)
    circuit = robot.pump_circuit
    hydraulic_limits = None if power_w is None or circuit is None else HydraulicLimits(circuit, power_w)
    gravity: Gravity = "compensated" if request.gravity == "compensated" else "included"

    def check(b: np.ndarray) -> tuple[TimedTrajectory, np.ndarray, Verification]:
        """Time b and check every limit on the uniform clock (the path check waits for the last pass)."""
        traj = timed_trajectory(path, problem.s, b, smooth=request.jerk,
                                linear_acceleration=request.jerk_method == "tangent")
        too_long = check_samples(traj.duration, request.sample_rate_hz)
        if too_long:  # before the clock is made: its samples would not fit in memory
            raise RequestError(too_long)
        t = traj.clock(request.sample_rate_hz)
        ver = verify(robot, limits, t, traj.positions(t), request.payload_kg, gravity,
                     check_torque=not request.ignore_torque, check_jerk=request.jerk, hydraulics=hydraulic_limits,
                     load=request.soil_cut)
        s_at = traj.path_state(np.array([v.time_s for v in ver.violations]))[0]
        return traj, t, replace(ver, violations=[replace(v, s=float(x)) for v, x in zip(ver.violations, s_at)])

    warm_profile = _warm_profile(warm, request, robot.dof)
    base = replace(base, warm_started=warm_profile is not None)
    try:
        tangent = request.jerk_method == "tangent"
        margin = (lambda b: tangent_jerk_scale(path, problem, b)) if tangent else None
        done = scp.run(problem, solve, check, one_pass=request.jerk_method == "one-pass", warm=warm_profile,
                       jerk_margin=margin, enough_passes=(1 if warm_profile else TANGENT_PASSES) if tangent else None)
    except scp.SolveFailed as exc:
        return failed(exc)
    except RequestError as exc:
        return replace(base, status=PlanStatus.INVALID_INPUT, message=str(exc))
    state, traj, ver = done.state, done.trajectory, done.verification
    samples = traj.sample(request.sample_rate_hz, dynamics)
    path_error, pitch_error = path_deviation(robot, samples.q, path.cartesian)
    ver = replace(ver, path_error_m=path_error, pitch_error_rad=pitch_error)
    hydraulic = None if circuit is None else hydraulic_state(circuit, samples.q, samples.qd, samples.tau)
    energies = energy_measures(samples, traj.duration, robot, dynamics, hydraulic)
    out = replace(
        base, status=PlanStatus.OK, problem=state.problem, b=state.b, trajectory=traj, samples=samples,
        verification=ver, time_s=traj.duration, energy=energies[MEASURE_KEYS[request.energy]],
        solver=report(state, state.last_status), jerk_scale=state.jerk_scale if problem.jerk is not None else None,
        power_scale=state.power_scale, tightening=state.tightening, energies=energies, hydraulic_model=circuit,
        hydraulic=hydraulic,
    )
    inaccurate = state.last_status is SolveStatus.INACCURATE
    if not ver.passed:
        status = PlanStatus.SOLVER_INACCURATE if inaccurate else PlanStatus.NOT_VERIFIED
        return replace(out, status=status, message="verification failed: " + "; ".join(ver.failures()))
    if inaccurate:
        return replace(out, message="verified (the solver reported reduced accuracy)")
    return replace(out, message="verified")
