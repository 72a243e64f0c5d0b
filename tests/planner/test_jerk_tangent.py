"""``jerk_method: tangent``: the trajectory's s̈ linear between the jerk rows' points, so that the first
linearised pass's time-domain jerk is what its rows bound and it verifies."""

import numpy as np
import pytest
from _core import lift, random_waypoints, robot

from workbench.planner import scp
from workbench.planner.limits import JerkRows
from workbench.planner.outcome import CycleOutcome
from workbench.planner.pipeline import plan
from workbench.task.scenario import load_scenario


def first_pass_checks(monkeypatch) -> list[list]:
    """Per convex loop run while planning, the time-domain check of each solve's solution, in order."""
    runs: list[list] = []
    run = scp.run

    def recording(problem, solve, check, **kwargs):
        checks: list = []
        runs.append(checks)

        def recorded(b):
            done = check(b)
            checks.append((problem, b, *done))
            return done

        return run(problem, solve, recorded, **kwargs)

    monkeypatch.setattr(scp, "run", recording)
    return runs


def assert_first_passes_verify(runs):
    assert runs
    for checks in runs:
        *_, ver = checks[0]  # the first pass after the jerk-free solve
        assert ver.passed, ver.failures()
        # Within the limit and near it: the jerk binds, the pass is not merely slow.
        assert 0.9 < ver.ratios["jerk"].max() <= 1.001


@pytest.mark.parametrize("scenario", ["lift", "lift-to-truck", "truck-loading-no-dig"])
def test_the_first_pass_verifies_on_the_built_in_tasks(monkeypatch, scenario):
    runs = first_pass_checks(monkeypatch)
    out = plan(load_scenario(scenario).updated(jerk_method="tangent", grid=1000, eta=0.5), robot())
    assert out.ok, out.message
    assert out.solver.jerk_method == "tangent"
    assert len(runs) == (len(out.legs) if isinstance(out, CycleOutcome) else 1)  # one loop per leg
    assert_first_passes_verify(runs)


@pytest.mark.parametrize("seed", [41, 42, 43, 44])
def test_the_first_pass_verifies_on_random_paths(monkeypatch, seed):
    rng = np.random.default_rng(seed)
    runs = first_pass_checks(monkeypatch)
    request = lift().updated(waypoints=tuple(map(tuple, random_waypoints(rng))), payload_kg=float(rng.uniform(0, 88)),
                             eta=float(rng.uniform(0.3, 1.0)), grid=1000, jerk_method="tangent")
    out = plan(request, robot())
    assert out.ok, out.message
    assert_first_passes_verify(runs)
    assert out.solver.solves == 3  # the solve without jerk rows and two passes, both verified


@pytest.mark.parametrize("seed", [45, 46, 47, 48])
def test_the_first_pass_verifies_on_random_paths_at_coarser_grids(monkeypatch, seed):
    """At coarser grids the path changes more over one gap; a later pass that exceeds its rows there is
    tightened as ``scp`` does, but the first still verifies."""
    rng = np.random.default_rng(seed)
    runs = first_pass_checks(monkeypatch)
    request = lift().updated(waypoints=tuple(map(tuple, random_waypoints(rng))), payload_kg=float(rng.uniform(0, 88)),
                             eta=float(rng.uniform(0.3, 1.0)), grid=int(rng.integers(200, 500)), jerk_method="tangent")
    out = plan(request, robot())
    assert out.ok and out.verification.passed, out.message
    assert_first_passes_verify(runs)


def test_the_reconstruction_rests_passes_the_grid_and_has_the_rows_acceleration_at_their_points():
    out = plan(lift().updated(jerk_method="tangent", grid=200), robot())
    traj, b, s = out.trajectory, out.b, out.problem.s
    np.testing.assert_allclose(traj.s_of_t(traj.grid_t), s, atol=1e-12)  # grid_t: where s(t) passes the grid
    assert np.all(np.diff(traj.s_of_t(np.linspace(0, traj.duration, 5000))) >= -1e-12)  # monotone
    _, qd, qdd, _ = traj.at(np.array([0.0, traj.duration]))
    np.testing.assert_allclose(qd, 0, atol=1e-12)
    np.testing.assert_allclose(qdd, 0, atol=1e-12)
    # s̈ at the rows' points (the model's clock) is the rows' s̈, up to the small end-point correction.
    model_t = np.concatenate([[0.0], np.cumsum(out.problem.split(b)[2] * np.r_[1.5, np.ones(len(s) - 3), 1.5])])
    a = np.diff(b) / (2 * np.diff(s))
    points = JerkRows.point_times(model_t)[1:-1]
    expected = a * np.r_[4 / 3, np.ones(len(a) - 2), 4 / 3]
    np.testing.assert_allclose(traj.s_of_t(points, 2), expected, atol=5e-3 * np.abs(a).max())
    # Between points s⃛ is constant: the rows' difference of s̈ over the gap.
    mids = (points[:-1] + points[1:]) / 2
    np.testing.assert_allclose(traj.s_of_t(mids, 3), np.diff(traj.s_of_t(points, 2)) / np.diff(points),
                               rtol=1e-6, atol=1e-9)
    # ṡ at the grid is the model's √b within a percent away from the rest ends.
    _, sd, _, _ = traj.path_state(traj.grid_t)
    np.testing.assert_allclose(sd[5:-5], np.sqrt(b)[5:-5], rtol=0.01)


@pytest.mark.parametrize("seed", [51, 52])
def test_banded_and_clarabel_agree_on_tangent_plans(seed):
    rng = np.random.default_rng(seed)
    request = lift().updated(waypoints=tuple(map(tuple, random_waypoints(rng))), payload_kg=float(rng.uniform(0, 88)),
                             eta=0.5, grid=150, jerk_method="tangent")
    fast, ref = plan(request, robot(), backend="banded"), plan(request, robot(), backend="clarabel")
    assert fast.ok and ref.ok, (fast.message, ref.message)
    assert fast.solver.backend == "banded" and ref.solver.backend == "clarabel"
    assert abs(fast.time_s / ref.time_s - 1) < 1e-3
    assert abs(fast.energy / ref.energy - 1) < 1e-3


def test_tangent_plans_are_within_half_a_percent_of_the_scp_loops():
    for scenario in ("lift", "truck-loading-no-dig"):
        request = load_scenario(scenario).updated(grid=1000, eta=0.5)
        tangent, loop = plan(request.updated(jerk_method="tangent"), robot()), plan(request, robot())
        assert tangent.ok and loop.ok
        assert tangent.time_s <= loop.time_s * 1.005, scenario
        assert tangent.solver.solves < loop.solver.solves, scenario


def test_the_margins_cover_where_the_paths_third_derivative_changes_inside_a_gap():
    """A piecewise-constant q‴ (the cubic spline's) changes inside some gaps: there the row's limit is lowered by
    the largest departure of q‴ from the gap's mean, times ṡ³; rows over a constant q‴ keep their limit."""
    from workbench.planner.limits import curvature_jump_scale, point_s

    out = plan(lift().updated(grid=100), robot())
    path, s, b = out.path, out.problem.s, out.b
    bound = out.problem.jerk.bound
    scale = curvature_jump_scale(s, b, path.knots, path.spline, bound)
    assert scale.shape == (len(s), 3) and np.all((scale > 0.1) & (scale <= 1.0))
    points = point_s(s)
    rng = np.random.default_rng(3)
    for r in rng.choice(len(points) - 1, 12, replace=False):  # against a dense sampling of q‴ over each gap
        x = np.linspace(points[r], points[r + 1], 4001)[1:-1]
        third = path.spline(x, 3)
        mean = (path.spline(points[r + 1], 2) - path.spline(points[r], 2)) / (points[r + 1] - points[r])
        speed = np.sqrt(max(np.interp(points[r], s, b), np.interp(points[r + 1], s, b)))
        excess = np.abs(third - mean).max(axis=0) * speed**3
        np.testing.assert_allclose(scale[r], np.maximum(1 - excess / bound, 0.1), rtol=1e-6, atol=1e-9)


def test_the_trajectory_file_says_tangent_ran_and_its_samples_verify_from_the_file(tmp_path):
    import json
    from dataclasses import replace

    from _core import run_cli

    from workbench.planner.verify import verify

    out = tmp_path / "t.json"
    code, _, err = run_cli("plan", "--jerk-method", "tangent", "--grid", "200", "--out", out)
    assert code == 0, err
    doc = json.loads(out.read_text())
    assert doc["solver"]["jerk_method"] == "tangent" and doc["request"]["jerk_method"] == "tangent"
    limits = replace(robot().limits, **{k: np.array(doc["limits"][k]) for k in ("velocity", "acceleration", "jerk",
                                                                               "effort")})
    ver = verify(robot(), limits, np.array(doc["t"]), np.array(doc["q"]), doc["payload_kg"], doc["gravity"])
    assert ver.passed, ver.failures()
    code, _, err = run_cli("plan", "--jerk-method", "tangents", "--grid", "200")
    assert code == 2 and "tangent" in err  # the choices name it


def test_replans_from_a_nearby_plan_end_at_their_first_verified_pass():
    from workbench.planner.pipeline import WarmPlanner

    request = lift().updated(grid=200, jerk_method="tangent")
    planner = WarmPlanner(robot())
    fresh = planner(request)
    assert fresh.ok
    for step in range(1, 5):  # a waypoint dragged 2 mm a step
        waypoints = np.array(request.waypoints)
        waypoints[1, 0] += 0.002 * step
        out = planner(request.updated(waypoints=tuple(map(tuple, waypoints))))
        assert out.ok and out.warm_started and out.verification.passed, out.message
        assert out.solver.solves < fresh.solver.solves  # no solve without jerk rows, no second pass needed


@pytest.mark.parametrize("n", [20, 41, 400])
def test_the_reconstruction_of_smooth_random_profiles_rests_at_both_ends_and_passes_the_grid(n):
    """Profiles as plans make them (smooth in s, zero at both ends; the grid's smallest is 20 segments)."""
    from workbench.planner.limits import segment_durations
    from workbench.planner.trajectory import timed_trajectory
    from workbench.task.path import joint_path

    rng = np.random.default_rng(n)
    s = np.linspace(0.0, 1.0, n + 1)
    wiggle = 1 + sum(rng.uniform(-0.15, 0.15) * np.sin((k + 1) * np.pi * s + rng.uniform(0, np.pi)) for k in range(4))
    b = rng.uniform(0.01, 0.05) * np.sin(np.pi * s) ** 1.5 * wiggle
    b[[0, -1]] = 0.0
    traj = timed_trajectory(joint_path(robot(), np.array(lift().waypoints)), s, b, linear_acceleration=True)
    dt = segment_durations(b, np.diff(s))
    np.testing.assert_allclose(traj.duration, dt.sum() + 0.5 * (dt[0] + dt[-1]), rtol=1e-12)  # ends stretched ×1.5
    np.testing.assert_allclose(traj.s_of_t(traj.grid_t), s, atol=1e-12)
    assert np.all(np.diff(traj.s_of_t(np.linspace(0, traj.duration, 20 * n))) >= -1e-12)  # monotone
    end = np.array([0.0, traj.duration])
    np.testing.assert_allclose(traj.s_of_t(end), [0.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(traj.s_of_t(end, 1), 0.0, atol=1e-12)
    np.testing.assert_allclose(traj.s_of_t(end, 2), 0.0, atol=1e-12)
    inner = slice(2, -2)  # ṡ at the grid is the model's √b within a few percent (second order in the gaps)
    np.testing.assert_allclose(traj.s_of_t(traj.grid_t, 1)[inner], np.sqrt(b)[inner], rtol=0.05)
