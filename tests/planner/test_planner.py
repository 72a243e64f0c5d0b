"""The planner end to end: against toppra, properties over seeded random paths, trade-offs."""

import numpy as np
import pytest
from _core import lift, random_waypoints, robot
from _toppra_reference import toppra_duration

from workbench.planner import caches
from workbench.planner.outcome import PlanStatus
from workbench.planner.pipeline import plan
from workbench.planner.verify import finite_differences


def test_time_optimal_duration_matches_toppra():
    request = lift().updated(eta=1.0, jerk=False, ignore_torque=True, grid=1000, hydraulics=False)  # toppra: joint limits only
    out = plan(request, robot())
    assert out.ok, out.message
    ref = toppra_duration(out.path, out.limits, 1000)
    assert abs(out.time_s / ref - 1) < 0.005, (out.time_s, ref)


@pytest.mark.parametrize("n", [3, 4, 40])
def test_the_jerk_rows_gaps_are_the_times_between_the_timed_trajectorys_points(n):
    """The rows' gaps (from the model's durations) are the times between the points on the timed
    trajectory's clock (its end segments stretched), and they add up to its duration (N ≥ 3, see
    :data:`~workbench.planner.limits.MIN_REST_SEGMENTS`)."""
    from workbench.planner.limits import JerkRows, segment_durations
    from workbench.planner.trajectory import timed_trajectory
    from workbench.task.path import joint_path

    rng = np.random.default_rng(n)
    s = np.concatenate([[0.0], np.sort(rng.uniform(0.0, 1.0, n - 1)), [1.0]])
    b = np.concatenate([[0.0], rng.uniform(0.1, 2.0, n - 1), [0.0]])
    traj = timed_trajectory(joint_path(robot(), np.array(lift().waypoints)), s, b)
    gaps = JerkRows.gap(segment_durations(b, np.diff(s)))
    np.testing.assert_allclose(np.diff(JerkRows.point_times(traj.grid_t)), gaps, rtol=1e-12)
    np.testing.assert_allclose(gaps.sum(), traj.duration, rtol=1e-12)


def test_the_end_points_are_where_a_constant_jerk_start_and_stop_leave_their_segments():
    """s = c t³ from rest, reaching s¹ = Δs⁰ at ṡ = √b¹: at that moment the joint acceleration is the
    first point's and the time taken is the first row's gap; the stop mirrors it. Seeded random
    grids, speeds and paths (q', q'' per segment)."""
    from workbench.planner.limits import JerkRows, MidpointRows, segment_durations

    rng = np.random.default_rng(7)
    for _ in range(20):
        n, joints = int(rng.integers(3, 30)), 3
        ds = rng.uniform(0.01, 0.1, n)
        b = np.concatenate([[0.0], rng.uniform(0.1, 3.0, n - 1), [0.0]])
        dq, ddq = rng.normal(size=(n, joints)), rng.normal(size=(n, joints))
        rows = JerkRows(MidpointRows(dq, ddq, np.zeros((n, joints)), np.ones(joints)), np.ones(joints))
        a, b_mid = np.diff(b) / (2 * ds), (b[1:] + b[:-1]) / 2
        points = rows.points.evaluate(a, b_mid)
        gaps = JerkRows.gap(segment_durations(b, ds))
        for seg, row, speed2, sign in ((0, 0, b[1], 1.0), (n - 1, n, b[n - 1], -1.0)):
            tau = 3 * ds[seg] / np.sqrt(speed2)  # s(τ) = cτ³ = Δs and ṡ(τ) = 3cτ² = √b
            sdd = sign * 6 * (ds[seg] / tau**3) * tau  # s̈(τ) = 6cτ, decelerating at the stop
            np.testing.assert_allclose(points[seg], dq[seg] * sdd + ddq[seg] * speed2, rtol=1e-12)
            assert gaps[row] == pytest.approx(tau, rel=1e-12)
        np.testing.assert_array_equal(points[1 : n - 1], rows.acceleration.evaluate(a, b_mid)[1 : n - 1])


def test_rows_over_the_start_the_trajectory_makes_start_and_stop_sooner(monkeypatch):
    """Time-optimal, jerk-limited, both verified with the same limits: the jerk rows over the
    constant-jerk start and stop (:class:`~workbench.planner.limits.JerkRows`) against rows from rest to
    the first midpoint in the model's own time (every point a midpoint). Those put the start's
    jerk on the second and third rows of the trajectory, so their plans start and stop later."""
    from workbench.planner import limits

    request = lift().updated(eta=1.0, grid=200)
    rest = plan(request, robot())
    monkeypatch.setattr(limits, "MIN_REST_SEGMENTS", 10**9)
    midpoints = plan(request, robot())
    assert rest.ok and midpoints.ok, (rest.message, midpoints.message)
    assert rest.time_s < 0.95 * midpoints.time_s, (rest.time_s, midpoints.time_s)
    for out in (rest, midpoints):
        assert_within_limits(out)

    def time_to(out, s: float) -> float:
        return float(np.interp(s, out.trajectory.grid_s, out.trajectory.grid_t))

    start = time_to(midpoints, 0.02) - time_to(rest, 0.02)
    stop = (midpoints.time_s - time_to(midpoints, 0.98)) - (rest.time_s - time_to(rest, 0.98))
    saved = midpoints.time_s - rest.time_s
    assert start > 0 and stop > 0 and start + stop > 0.5 * saved, (start, stop, saved)


def assert_within_limits(out):
    """Re-derive the limits' ratios from the exported samples alone (not the planner's numbers)."""
    sm, lim = out.samples, out.limits
    h = 1 / sm.rate_hz
    qd, qdd, qddd = finite_differences(sm.q, h)
    tol = 1 + 2e-3
    assert (np.abs(qd).max(0) <= lim.velocity * tol).all()
    assert (np.abs(qdd).max(0) <= lim.acceleration * tol).all()
    if out.request.jerk:
        assert (np.abs(qddd).max(0) <= lim.jerk * tol).all()
    tau = sm.tau if out.request.gravity == "included" else None
    if tau is not None and not out.request.ignore_torque:
        assert (np.abs(tau).max(0) <= lim.effort * tol).all()
    # rest to rest: zero velocity and (for jerk-limited plans) zero acceleration at both ends
    np.testing.assert_allclose(sm.qd[[0, -1]], 0, atol=1e-12)
    if out.request.jerk:
        np.testing.assert_allclose(sm.qdd[[0, -1]], 0, atol=1e-9)
    assert out.verification.path_error_m < 1e-3


@pytest.mark.parametrize("seed", [21, 22, 23])
def test_random_feasible_paths_are_verified_rest_to_rest_and_within_limits(seed):
    rng = np.random.default_rng(seed)
    request = lift().updated(
        waypoints=tuple(map(tuple, random_waypoints(rng))),
        payload_kg=float(rng.uniform(0, 88.2)),
        eta=float(rng.choice([0.25, 0.5, 1.0])),
        gravity=str(rng.choice(["included", "compensated"])),
        grid=150,
    )
    out = plan(request, robot())
    assert out.status is PlanStatus.OK, out.message
    assert out.verification.passed
    assert_within_limits(out)
    # The jerk limit is what shapes the plan: it is (nearly) reached, not far below.
    assert out.verification.ratios["jerk"].max() > 0.9


def test_time_does_not_rise_and_energy_does_not_fall_as_eta_grows():
    results = []
    for eta in (0.05, 0.25, 0.5, 0.75, 1.0):
        out = plan(lift().updated(eta=eta, jerk=False, grid=200, gravity="compensated"), robot())
        assert out.ok, out.message
        t, e = out.problem.time_and_energy(out.b)
        results.append((eta, t, e))
    times = np.array([r[1] for r in results])
    energies = np.array([r[2] for r in results])
    assert np.all(np.diff(times) <= 1e-6 * times[:-1]), results
    assert np.all(np.diff(energies) >= -1e-6 * energies[:-1]), results
    assert times[0] > 1.05 * times[-1]  # the trade-off is real here, not flat


def test_heavier_payload_does_not_shorten_the_time_optimal_plan_when_torque_binds():
    # Table 3's dynamic torque limits, lowered on the boom so that torque is the active limit.
    base = lift().updated(eta=1.0, jerk=False, grid=200, gravity="compensated", limits={"effort": {"boom_joint": 30.0}})
    times = []
    for payload in (0.0, 53.0, 70.0, 79.0):
        out = plan(base.updated(payload_kg=payload), robot())
        assert out.ok, out.message
        times.append(out.time_s)
    assert out.verification.ratios["effort"][0] > 0.99  # torque really binds
    assert np.all(np.diff(times) >= -1e-6 * times[0]), times
    assert times[-1] > times[0]


def test_jerk_limit_costs_time_and_one_pass_baseline_is_not_better_than_scp():
    free = plan(lift().updated(jerk=False, grid=150), robot())
    scp = plan(lift().updated(grid=150), robot())
    one = plan(lift().updated(grid=150, jerk_method="one-pass"), robot())
    assert free.ok and scp.ok, (free.message, scp.message)
    assert scp.time_s > free.time_s
    assert scp.verification.ratios["jerk"].max() <= 1.001 < free.verification.ratios["jerk"].max()
    assert scp.solver.scp_iterations >= 2
    # The one-pass baseline is a single jerk pass; when it does verify, it is no cheaper than the loop.
    assert one.solver.scp_iterations == 1
    if one.verification.passed:
        scp_cost = scp.problem.objective(scp.b)
        assert one.problem.objective(one.b) >= scp_cost * (1 - 1e-3)


def test_compensated_energy_optimum_is_refused():
    out = plan(lift().updated(eta=0.0, gravity="compensated"), robot())
    assert out.status is PlanStatus.INVALID_INPUT
    assert "ill-posed" in out.message


def test_too_heavy_payload_is_infeasible_with_the_joint_named():
    out = plan(lift().updated(payload_kg=2000.0, grid=100), robot())
    assert out.status is PlanStatus.INFEASIBLE and out.status.exit_code == 2
    assert "too heavy" in out.message and "_joint" in out.message and out.samples is None


def test_unreachable_waypoint_is_reported():
    wps = list(lift().waypoints)
    wps[1] = (3.2, 0.0, -2.3)
    out = plan(lift().updated(waypoints=tuple(wps)), robot())
    assert out.status is PlanStatus.UNREACHABLE and "waypoint 2" in out.message


def test_jerk_passes_are_feasible_for_the_discrete_jerk_limit_and_do_not_raise_the_cost():
    """The convex–concave property: linearising the convex midpoint gap gives an inner approximation."""
    from dataclasses import replace

    from workbench.planner import banded_backend
    from workbench.planner.problem import JerkModel, build_problem
    from workbench.task.path import joint_path

    rng = np.random.default_rng(41)
    for _ in range(2):
        request = lift().updated(waypoints=tuple(map(tuple, random_waypoints(rng))), grid=200, eta=0.5)
        limits = request.joint_limits(robot().limits)
        problem, _ = build_problem(robot(), joint_path(robot(), np.array(request.waypoints)), request, limits)
        b = banded_backend.solve(replace(problem, jerk=None)).b
        costs, slacks = [], []
        for _ in range(4):
            model = JerkModel.linearised(problem.jerk, b, problem.ds, np.ones((problem.n_segments + 1, 3)))
            assert abs(model.slack_of_linearisation(b, problem.ds)) < 1e-12  # tight where it was linearised
            b = banded_backend.solve(problem, model, warm_start=b).b
            a, b_mid, dt = problem.split(b)
            assert (np.abs(problem.jerk.jerk(a, b_mid, dt)) <= limits.jerk * (1 + 1e-6)).all()
            costs.append(problem.objective(b))
            slacks.append(model.slack_of_linearisation(b, problem.ds))
        assert all(later <= earlier * (1 + 1e-7) for earlier, later in zip(costs, costs[1:])), costs
        # The loop's stopping test: a pass gains less than the slack the last linearisation left.
        assert min(slacks) >= 0 and slacks[-1] < slacks[0]
        for slack, earlier, later in zip(slacks, costs, costs[1:]):
            assert earlier - later <= slack * earlier, (slacks, costs)


@pytest.mark.parametrize("seed", [31, 32])
def test_a_plan_warm_started_from_a_nearby_plan_verifies_agrees_and_needs_fewer_solves(seed):
    rng = np.random.default_rng(seed)
    first = lift().updated(waypoints=tuple(map(tuple, random_waypoints(rng, spread=0.05))), grid=200)
    moved = np.array(first.waypoints)
    moved[1, :2] += rng.uniform(-0.02, 0.02, 2)  # one drag step of waypoint 2
    request = first.updated(waypoints=tuple(map(tuple, moved)))
    previous = plan(first, robot())
    cold, warm = plan(request, robot()), plan(request, robot(), warm=previous)
    assert previous.ok and cold.ok and warm.ok, (cold.message, warm.message)
    assert_within_limits(warm)
    assert abs(warm.time_s / cold.time_s - 1) < 2e-3 and abs(warm.energy / cold.energy - 1) < 5e-3
    assert warm.solver.solves < cold.solver.solves
    # The jerk rows and the limits it was tightened with are carried on, never loosened.
    assert warm.jerk_scale.shape == (201, 3) and (warm.jerk_scale <= previous.jerk_scale + 1e-15).all()
    assert warm.tightening.speed >= previous.tightening.speed
    for kind in ("acceleration", "effort", "pressure"):
        before, after = getattr(previous.tightening, kind), getattr(warm.tightening, kind)
        assert before is None or (after >= before * (1 - 1e-15)).all()


def test_a_warm_start_that_does_not_fit_is_ignored():
    request = lift().updated(grid=200)
    other_grid = plan(request.updated(grid=150), robot())
    cold, ignored = plan(request, robot()), plan(request, robot(), warm=other_grid)
    assert ignored.ok and ignored.time_s == cold.time_s and ignored.solver.solves == cold.solver.solves


def test_linearised_gaps_are_the_tangent_of_the_true_gaps():
    """JerkModel's bands are d gap / d b (central differences), and the gap lies above its tangent."""
    from workbench.planner.limits import JerkRows, segment_durations
    from workbench.planner.problem import JerkModel

    rng = np.random.default_rng(43)
    n = 40
    ds = np.full(n, 1.0 / n)
    b_ref = np.concatenate([[0.0], rng.uniform(0.5, 2.0, n - 1), [0.0]])
    model = JerkModel.linearised(JerkRows(None, np.ones(3)), b_ref, ds, np.ones((n + 1, 3)))

    def gap(b):
        return JerkRows.gap(segment_durations(b, ds))

    h = 1e-6
    for k in range(1, n):  # b⁰ and b^N are fixed at 0
        e = np.zeros(n + 1)
        e[k] = h
        numeric = (gap(b_ref + e) - gap(b_ref - e)) / (2 * h)
        np.testing.assert_allclose(model.gradient @ e / h, numeric, rtol=1e-6, atol=1e-9)
    b = b_ref * np.concatenate([[1.0], rng.uniform(0.7, 1.3, n - 1), [1.0]])
    np.testing.assert_allclose(model.linearised_gap(b), model.gap_ref + model.gradient @ (b - b_ref), rtol=1e-12)
    assert (gap(b) >= model.linearised_gap(b) - 1e-15).all() and model.slack_of_linearisation(b, ds) > 0


def test_jerk_excess_is_charged_to_the_sample_row_and_both_neighbours():
    """tightened_jerk_scale against a plain loop over the samples, on seeded random clocks."""
    from types import SimpleNamespace

    from workbench.planner.scp import JERK_MARGIN, tightened_jerk_scale

    rng = np.random.default_rng(5)
    for _ in range(50):
        grid_t = np.concatenate([[0.0], np.cumsum(rng.uniform(0.01, 0.3, rng.integers(3, 40)))])
        traj = SimpleNamespace(grid_t=grid_t, duration=grid_t[-1])
        t = np.sort(rng.uniform(0.0, grid_t[-1], rng.integers(1, 200)))
        ratio = rng.uniform(0.5, 1.5, (len(t), 3))
        scale = rng.uniform(0.5, 1.0, (len(grid_t), 3))
        expected = scale.copy()
        excess = np.ones_like(scale)
        # Row r spans the time from its point r−1 to its point r: midpoints, but the ends of the first
        # and the last segment (where the start and the stop end), and rest at 0 and T.
        n = len(grid_t) - 1
        points = [grid_t[1]] + [(grid_t[k] + grid_t[k + 1]) / 2 for k in range(1, n - 1)] + [grid_t[n - 1]]
        bounds = [0.0, *points, grid_t[-1]]
        for tk, rk in zip(t, ratio):
            row = next((r for r in range(len(scale)) if bounds[r] <= tk < bounds[r + 1]), len(scale) - 1)
            for r in {max(row - 1, 0), row, min(row + 1, len(scale) - 1)}:
                excess[r] = np.maximum(excess[r], rk)
        expected[excess > 1] /= excess[excess > 1] / JERK_MARGIN
        np.testing.assert_allclose(tightened_jerk_scale(scale, traj, t, ratio), expected, rtol=1e-15)
        shuffled = rng.permutation(len(t))  # the samples in any order
        np.testing.assert_allclose(tightened_jerk_scale(scale, traj, t[shuffled], ratio[shuffled]), expected, rtol=1e-15)


def test_the_lift_planned_on_the_machine_with_the_swing_still_is_the_planar_plan():
    """[x, 0, z, pitch] waypoints plan the four-joint machine: the swing stays at 0 and the plan is the planar
    arm's (the swing's rows are empty, its motor still, the spatial dynamics the planar ones)."""
    planar = lift().updated(grid=200)
    spatial = planar.updated(waypoints=tuple((x, 0.0, z, p) for x, z, p in planar.waypoints))
    a, b = plan(planar, robot()), plan(spatial, robot())
    assert a.ok and b.ok and b.robot.joint_names[0] == "swing_joint" and a.robot.joint_names == robot().joint_names
    assert b.time_s == pytest.approx(a.time_s, rel=1e-6) and b.energy == pytest.approx(a.energy, rel=1e-6)
    assert np.abs(b.samples.q[:, 0]).max() == 0.0
    assert np.allclose(b.samples.q[:, 1:], a.samples.q, atol=1e-6)


@pytest.mark.slow  # three Clarabel plans at grid 1000: about a minute on two cores
@pytest.mark.parametrize("eta", [1.0, 0.5, 0.25])
def test_clarabel_plans_the_lift_at_the_papers_grid_as_the_banded_back_end(eta):
    """Clarabel after the banded back end, as when it is the fallback: the task's reference then comes
    from the banded solve. A pass that stalls with the tuned settings is solved again, as a new
    problem, with Clarabel's own (``CLARABEL_RETRY_SETTINGS``): at η₁ 0.5 a linearised pass
    does, and solving the failed problem object again failed too."""
    import warnings

    request = lift().updated(eta=eta, grid=1000)
    caches.CACHES.clear()
    banded = plan(request, robot())
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # "Solution may be inaccurate": the time-domain check decides
        clarabel = plan(request, robot(), backend="clarabel")
    assert clarabel.ok and clarabel.solver.backend == "clarabel", clarabel.message
    assert banded.ok and banded.time_s == pytest.approx(clarabel.time_s, rel=1e-3)
    assert banded.energy == pytest.approx(clarabel.energy, rel=1e-2)


def test_tightenings_compose_as_dividing_the_bounds_once_per_check():
    """Tightening.then / applied against dividing the problem's bounds by each check's excess in turn,
    on seeded random excesses (the pump power and jerk rows excepted: the loop's scales carry them)."""
    from dataclasses import replace

    from workbench.planner.problem import build_problem
    from workbench.planner.scp import TIGHTEN_MARGIN, Tightening
    from workbench.task.path import joint_path

    request = lift().updated(grid=50)
    path = joint_path(robot(), np.array(request.waypoints))
    limits = request.joint_limits(robot().limits, robot().joint_names)
    problem, _ = build_problem(robot(), path, request, limits, eta=1.0, power_w=None)
    rng = np.random.default_rng(41)
    tightening, by_hand = Tightening(), problem
    for _ in range(3):
        ratios = {kind: rng.uniform(0.9, 1.05, 3) for kind in ("velocity", "acceleration", "effort")}
        tightening = tightening.then(ratios)
        # a limit exceeded anywhere is divided by its excess (by the margin where not exceeded)
        over = {kind: np.maximum(r, 1.0) / TIGHTEN_MARGIN if (r > 1).any() else np.ones(3) for kind, r in ratios.items()}
        speed = float(over["velocity"].max()) ** 2 if (ratios["velocity"] > 1).any() else 1.0
        by_hand = replace(by_hand, velocity=replace(by_hand.velocity, b_max=by_hand.velocity.b_max / speed),
                          acceleration=replace(by_hand.acceleration, bound=by_hand.acceleration.bound / over["acceleration"]),
                          torque=replace(by_hand.torque, bound=by_hand.torque.bound / over["effort"]))
    applied = tightening.applied(problem)
    np.testing.assert_allclose(applied.velocity.b_max, by_hand.velocity.b_max, rtol=1e-14)
    np.testing.assert_allclose(applied.acceleration.bound, by_hand.acceleration.bound, rtol=1e-14)
    np.testing.assert_allclose(applied.torque.bound, by_hand.torque.bound, rtol=1e-14)
    assert (applied.acceleration.bound < problem.acceleration.bound).all()
    untouched = Tightening().applied(problem)
    assert untouched.velocity is problem.velocity and untouched.acceleration is problem.acceleration
