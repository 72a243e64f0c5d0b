"""The loading cycle (workbench/planner/cycle.py) on the built-in ``truck-loading-no-dig``: both back ends
plan it verified and agree, its metrics add up, the legs join at rest, the joined verification is a
fresh one of the joined samples, the trade-off over η₁ is monotone, and bad cycles are refused by name.

Grid 100 (the legs' plans are the pipeline's as at any grid; the Clarabel plan costs ~10 s)."""

from __future__ import annotations

import functools
import os
import warnings

import numpy as np
import pytest
from _core import robot

from workbench.planner import cycle as cycle_module
from workbench.planner.outcome import CycleOutcome, PlanOutcome, PlanStatus, cycle_metrics
from workbench.planner.pipeline import plan
from workbench.planner.verify import HydraulicLimits, verify
from workbench.task.scenario import load_scenario

GRID = 100
SLACK = 1e-3  # the convex loop stops when the cost settles to 0.1 %


def truck_loading(grid: int = GRID, **changes):
    return load_scenario("truck-loading-no-dig").updated(grid=grid, **changes)


@functools.lru_cache(maxsize=None)
def cycle(backend: str = "banded", eta: float = 0.5) -> PlanOutcome:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # cvxpy's "solution may be inaccurate": the status says it
        return plan(truck_loading(eta=eta), robot(), backend=backend)


def test_both_back_ends_plan_the_cycle_verified_and_agree():
    banded, clarabel = cycle("banded"), cycle("clarabel")
    for out in (banded, clarabel):
        assert out.ok and out.verification.passed, out.message
        assert len(out.legs) == 3 and all(leg.ok for leg in out.legs)
        assert out.solver.backend == out.legs[0].solver.backend  # no silent fallback to the other back end
    assert banded.solver.backend == "banded" and clarabel.solver.backend == "clarabel"
    assert banded.cycle.cycle_time_s == pytest.approx(clarabel.cycle.cycle_time_s, rel=5e-3)
    for a, b in zip(banded.cycle.leg_times_s, clarabel.cycle.leg_times_s):
        assert a == pytest.approx(b, rel=5e-3)


def test_cycle_metrics_add_up():
    out = cycle()
    metrics, request = out.cycle, out.request
    legs = out.legs
    assert metrics.leg_times_s == tuple(leg.time_s for leg in legs)
    assert metrics.cycle_time_s == pytest.approx(sum(leg.time_s for leg in legs), rel=1e-12)
    assert out.time_s == pytest.approx(metrics.cycle_time_s, rel=1e-12)
    assert metrics.payload_kg == request.payload_kg == 70.0
    assert metrics.tonnes_per_hour == pytest.approx(request.payload_kg * 3.6 / metrics.cycle_time_s, rel=1e-12)
    assert out.energy == pytest.approx(sum(leg.energy for leg in legs), rel=1e-12)
    assert metrics.energy_per_tonne == pytest.approx(out.energy / (request.payload_kg / 1000), rel=1e-12)
    pump_kj = sum(leg.energies["hydraulic_j"] for leg in legs) / 1e3
    assert metrics.pump_energy_kj_per_tonne == pytest.approx(pump_kj / (request.payload_kg / 1000), rel=1e-12)
    # The legs carry the load as the cycle says: loaded leg and dump with it, the return empty.
    assert [leg.request.payload_kg for leg in legs] == [70.0, 70.0, 0.0]
    assert out.samples.t[-1] == pytest.approx(sum(leg.samples.t[-1] for leg in legs), abs=1e-9)


def leg_slices(out: PlanOutcome) -> list[slice]:
    """Each leg's samples within the joined ones (a leg's first sample is the previous leg's last)."""
    ends = np.cumsum([len(leg.samples.t) - 1 for leg in out.legs])
    return [slice(0 if k == 0 else int(ends[k - 1]), int(ends[k]) + 1) for k in range(len(ends))]


def test_the_legs_join_at_rest_in_the_same_pose_on_one_clock():
    out = cycle()
    sm = out.samples
    assert np.allclose(np.diff(sm.t), 1 / sm.rate_hz, atol=1e-9)  # one uniform clock
    for k, part in enumerate(leg_slices(out)):
        leg = out.legs[k].samples
        first = 0 if k == 0 else 1  # a later leg's first sample is the previous one's last
        for kind in ("q", "qd", "qdd", "qddd", "tau"):
            assert np.array_equal(getattr(sm, kind)[part][first:], getattr(leg, kind)[first:]), (k, kind)
    limits = out.limits
    for before, after in zip(out.legs, out.legs[1:]):
        a, b = before.samples, after.samples
        assert np.allclose(a.q[-1], b.q[0], atol=1e-9)  # the same pose
        # At rest: velocity and acceleration a small share of their limits at both ends.
        for end in (a, b):
            k = -1 if end is a else 0
            assert np.all(np.abs(end.qd[k]) <= 1e-3 * limits.velocity), end.qd[k]
            assert np.all(np.abs(end.qdd[k]) <= 1e-2 * limits.acceleration), end.qdd[k]


def test_leg_rows_and_starts_place_each_leg_on_the_joined_clock():
    """The cycle's rule of its joined clock, as the app and the trajectory file read it: each leg's rows hold its own
    samples (a later leg's without its first, the previous leg's last), shifted by where the legs before it end."""
    out = cycle()
    rows, starts = out.leg_rows(), out.leg_starts_s()
    assert rows[-1].stop == len(out.samples.t) and rows[0].start == 0
    for k, (part, leg) in enumerate(zip(leg_slices(out), out.legs)):
        first = 0 if k == 0 else 1
        assert rows[k] == slice(part.start + first, part.stop)
        assert np.allclose(out.samples.t[rows[k]], starts[k] + leg.samples.t[first:], atol=1e-9)
        assert starts[k] == pytest.approx(sum(float(before.samples.t[-1]) for before in out.legs[:k]))


def test_the_joined_verification_is_a_fresh_verification_of_the_joined_samples():
    out = cycle()
    machine, sm = out.robot, out.samples
    hydraulics = HydraulicLimits(machine.pump_circuit, out.power_w)

    def fresh(q, payload):
        return verify(machine, out.limits, sm.t[: len(q)], q, payload, "included", hydraulics=hydraulics)

    # Kinematic limits over the whole joined clock (its junctions included) …
    whole = fresh(sm.q, out.request.payload_kg)
    # … and the load-dependent ones leg by leg, each with the load it carries (the return is empty).
    parts = [fresh(sm.q[part], leg.request.payload_kg) for part, leg in zip(leg_slices(out), out.legs)]
    joined = out.verification
    assert set(joined.ratios) == set(whole.ratios) >= {"velocity", "acceleration", "jerk", "effort", "pressure",
                                                       "pump_flow", "pump_power"}
    for kind in ("velocity", "acceleration", "jerk", "pump_flow"):
        assert np.allclose(joined.ratios[kind], whole.ratios[kind], rtol=0, atol=1e-6), kind
    for kind in joined.ratios:
        worst = np.max([p.ratios[kind] for p in parts], axis=0)
        assert np.allclose(joined.ratios[kind], worst, rtol=0, atol=1e-6), kind
    assert joined.passed and whole.violations == [] and all(p.passed for p in parts)
    # The return leg planned empty: verified with the load, its torques would be higher (the check is not blind).
    assert parts[2].ratios["effort"].max() < fresh(sm.q[leg_slices(out)[2]], 70.0).ratios["effort"].max()


def test_a_lower_eta_lengthens_the_cycle_and_lowers_its_energy():
    etas = (0.25, 0.5, 0.75, 1.0)
    outs = [cycle(eta=eta) for eta in etas]
    assert all(out.ok for out in outs), [out.message for out in outs]
    times = [out.cycle.cycle_time_s for out in outs]
    energies = [out.energy for out in outs]
    for lo, hi in zip(range(len(etas)), range(1, len(etas))):  # η₁ ascending: T falls, E rises
        assert times[hi] <= times[lo] * (1 + SLACK), times
        assert energies[hi] >= energies[lo] * (1 - SLACK), energies
    assert times[0] > times[-1] * 1.05 and energies[0] < energies[-1] * 0.7  # and it trades visibly
    assert [out.cycle.tonnes_per_hour for out in outs] == sorted(out.cycle.tonnes_per_hour for out in outs)


def test_a_cycle_request_ends_as_a_cycles_outcome_however_it_ends_and_a_path_as_a_paths():
    """Planned, stopped at a leg or refused before any leg, a cycle request's outcome is a CycleOutcome (its legs
    so far; metrics only when every leg is planned); one path's is not."""
    planned, heavy, bad = cycle(), plan(truck_loading(payload_kg=400.0), robot()), plan(truck_loading(dump_waypoint=0),
                                                                                         robot())
    assert all(isinstance(o, CycleOutcome) for o in (planned, heavy, bad))
    assert cycle_metrics(planned) is planned.cycle is not None and len(planned.legs) == 3
    assert cycle_metrics(heavy) is None and len(heavy.legs) == 1 and cycle_metrics(bad) is None and bad.legs == ()
    path = plan(load_scenario("lift").updated(grid=100), robot())
    assert path.ok and not isinstance(path, CycleOutcome) and cycle_metrics(path) is None


def test_a_payload_the_arm_cannot_hold_is_refused_naming_the_loaded_leg():
    out = plan(truck_loading(payload_kg=400.0), robot())
    assert out.status is PlanStatus.INFEASIBLE and out.cycle is None
    assert out.message.startswith("loaded leg (waypoints 1–4): payload 400 kg is too heavy"), out.message
    assert len(out.legs) == 1  # the return leg, empty, is not what fails: nothing after the loaded leg is planned


@pytest.mark.parametrize("dump", [0, 6, -1, 2.5, "3"])
def test_a_bad_dump_waypoint_is_refused_by_name(dump):
    out = plan(truck_loading(dump_waypoint=dump), robot())
    assert out.status is PlanStatus.INVALID_INPUT and out.status.exit_code == 2
    assert out.message.startswith("dump_waypoint:"), out.message
    assert out.legs == () and out.samples is None


def test_a_cycle_without_room_for_a_return_is_refused_by_name():
    wps = load_scenario("truck-loading-no-dig").waypoints
    out = plan(truck_loading(waypoints=wps[:5], dump_waypoint=3), robot())  # the dump's end is the last waypoint
    assert out.status is PlanStatus.INVALID_INPUT and out.message.startswith("dump_waypoint:"), out.message


@pytest.mark.slow  # Clarabel on the whole cycle at grid 1000: about a minute on two cores
def test_clarabel_plans_the_full_grid_cycle_as_the_banded_back_end():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        clarabel = plan(truck_loading(grid=1000), robot(), backend="clarabel")
    assert clarabel.ok, clarabel.message
    banded = plan(truck_loading(grid=1000), robot())
    assert banded.ok and banded.cycle.cycle_time_s == pytest.approx(clarabel.cycle.cycle_time_s, rel=5e-3)


def test_a_replan_starts_with_the_limits_its_warm_plan_was_tightened_to():
    """A drag step of the loaded leg's middle waypoint: the dump leg's path is the same, its weights move
    (the cycle's references). Its warm plan had its acceleration bound tightened by the time-domain check;
    started with that, the replan verifies on its first solve, and started without it (the warm plan's
    tightening dropped), it needs a second. Either way the plan respects the limits, and agrees."""
    from dataclasses import replace

    from workbench.planner.scp import Tightening

    first = truck_loading(grid=200)
    previous = plan(first, robot())
    dump = previous.legs[1]
    assert previous.ok and dump.tightening.acceleration is not None and (dump.tightening.acceleration > 1).any()
    wps = list(first.waypoints)
    wps[2] = (wps[2][0] + 0.005,) + tuple(wps[2][1:])
    moved = first.updated(waypoints=tuple(wps))
    carried = plan(moved, robot(), warm=previous)
    untightened = replace(previous, legs=tuple(replace(leg, tightening=Tightening()) for leg in previous.legs))
    dropped = plan(moved, robot(), warm=untightened)
    assert carried.ok and dropped.ok, (carried.message, dropped.message)
    assert carried.legs[1].solver.solves == 1 < dropped.legs[1].solver.solves
    np.testing.assert_array_less(dump.tightening.acceleration - 1e-15, carried.legs[1].tightening.acceleration)
    for out in (carried, dropped):
        assert max(float(r.max()) for r in out.verification.ratios.values()) <= 1.001
    assert carried.time_s == pytest.approx(dropped.time_s, rel=1e-3)


@pytest.mark.parametrize("changes", [{}, {"payload_kg": 5000.0}], ids=["verified", "refused"])
def test_legs_planned_at_once_give_the_plan_of_legs_planned_one_by_one(monkeypatch, changes):
    """On a grid where the legs are planned in threads, the cycle is the one planned leg after leg:
    the same profiles bit for bit, durations and messages (and for a cycle whose loaded leg is
    refused, the same refusal with that leg alone)."""
    request = truck_loading(cycle_module.PARALLEL_MIN_GRID, **changes)
    monkeypatch.setattr(cycle_module, "LEG_THREADS", None)
    assert cycle_module.leg_threads(request) == min(3, len(os.sched_getaffinity(0)))
    assert cycle_module.leg_threads(truck_loading(cycle_module.PARALLEL_MIN_GRID - 1)) == 1
    at_once = plan(request, robot())
    monkeypatch.setattr(cycle_module, "LEG_THREADS", 1)
    one_by_one = plan(request, robot())
    assert at_once.ok == one_by_one.ok == (not changes)
    assert at_once.message == one_by_one.message
    assert len(at_once.legs) == len(one_by_one.legs) == (3 if at_once.ok else 1)
    for mine, theirs in zip(at_once.legs, one_by_one.legs):
        assert mine.message == theirs.message
        np.testing.assert_equal(mine.time_s, theirs.time_s)  # nan for a refused leg
        if mine.b is not None or theirs.b is not None:
            np.testing.assert_array_equal(mine.b, theirs.b)
