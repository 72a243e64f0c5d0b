"""The trade-off model (workbench/studies/tradeoff.py): which η₁ and payloads a front holds, flatness,
monotonicity, and the fronts of the real planner on the bundled lift (grid 100)."""

from __future__ import annotations

import functools
import math

import pytest
from _core import lift, robot

from workbench.planner.pipeline import plan
from workbench.studies.tradeoff import (
    FLAT_TOLERANCE,
    FRONT_ETAS,
    OVERLOAD_KG,
    SMALLEST_ETA,
    Front,
    FrontPoint,
    PayloadFronts,
    compute_front,
    front_etas,
    front_payloads,
    is_flat,
    is_monotone,
    relative_spread,
)
from workbench.task.request import PlanRequest

SLACK = 1e-3  # the jerk loop stops when the cost settles to 0.1 %: T and E are that close to optimal
GRID = 100


def test_front_etas_leave_out_an_ill_posed_zero_and_add_the_plans_own():
    assert front_etas(True) == FRONT_ETAS and front_etas(True, 0.3) == (0, 0.1, 0.25, 0.3, 0.5, 0.75, 1)
    assert front_etas(False, 0.0)[0] == SMALLEST_ETA and 0.0 not in front_etas(False, 0)
    assert front_etas(False) == (SMALLEST_ETA, *FRONT_ETAS[1:])
    # The rule of which η₁ are well posed is the request's.
    assert front_etas(lift().eta_zero_well_posed) == front_etas(False)  # the dynamic effort
    assert front_etas(lift().updated(energy="torque").eta_zero_well_posed) == FRONT_ETAS


def test_front_payloads_hold_empty_current_rated_and_overload_once_each():
    assert front_payloads(70.0, 88.2) == (0.0, 70.0, 88.2, OVERLOAD_KG)
    assert front_payloads(0.0, 88.2) == (0.0, 88.2, OVERLOAD_KG)  # the current one is empty: no duplicate
    assert front_payloads(200.0, 88.2, overload=150.0) == (0.0, 88.2, 150.0, 200.0)


def test_spread_flatness_and_monotone():
    assert relative_spread([10.0, 10.05, math.nan]) == pytest.approx(0.005)
    assert math.isnan(relative_spread([10.0])) and math.isnan(relative_spread([0.0, 1.0]))
    assert is_flat([9.0, 9.0 * (1 + FLAT_TOLERANCE / 2)]) is True and is_flat([9.0, 11.0]) is False
    assert is_flat([9.0, math.nan]) is None
    assert is_monotone([3, 2, 2, 1], increasing=False) and not is_monotone([3, 2, 2.01], increasing=False)
    assert is_monotone([3, 2, 2.001], increasing=False, rel_tol=1e-3)
    assert is_monotone([1, 2, 2], increasing=True)


def test_front_progress_flatness_and_points():
    request = PlanRequest(((1, 0, 0), (1.2, 0, 0)))
    pts = [FrontPoint(e, 10.0 - e * 0.01, 1.0 + e * 0.001, "ok", verified=True) for e in FRONT_ETAS]
    base = Front(request, FRONT_ETAS, tuple(pts[:3]))
    assert not base.complete and base.flat is None and base.progress == 0.5
    flat = Front(request, FRONT_ETAS, tuple(pts))
    assert flat.flat is True and flat.complete and flat.point(0.5) == pts[3] and flat.point(0.3) is None
    steep = Front(request, FRONT_ETAS, tuple(FrontPoint(e, 10 - 3 * e, 1 + e, "ok") for e in FRONT_ETAS))
    assert steep.flat is False and steep.monotone()
    dt, de = steep.spread()
    assert dt == pytest.approx(10 / 7 - 1) and de == pytest.approx(1.0)
    failed = Front(request, (0.5, 1.0), (FrontPoint(0.5, math.nan, math.nan, "infeasible", "too heavy"),))
    assert failed.good == () and math.isnan(failed.spread()[0]) and failed.flat is None
    both = PayloadFronts((flat, Front(request.updated(payload_kg=150.0), FRONT_ETAS)), 70.0, 0.5)
    assert both.current is flat and both.payloads == (70.0, 150.0)
    assert not both.complete and both.progress == 0.5 and both.times_at(0.5) == ((70.0, pts[3].time_s),)


@functools.lru_cache(maxsize=None)
def lift_front(payload_kg: float) -> Front:
    """The default lift's front at ``payload_kg`` (grid 100, the real planner)."""
    request = lift().updated(grid=GRID, payload_kg=payload_kg)
    return compute_front(request, lambda r: plan(r, robot()))


PAYLOADS = front_payloads(lift().payload_kg, robot().rated_payload_kg)  # 0, 70, 88.2, 150 kg


@pytest.mark.parametrize("payload_kg", PAYLOADS)
def test_each_payloads_front_is_monotone_and_verified(payload_kg):
    """T rises as η₁ falls and E falls, at every payload of the Trade-off tab."""
    front = lift_front(payload_kg)
    assert front.complete and front.etas == front_etas(False)
    assert all(p.ok and p.verified for p in front.points), [(p.eta, p.message) for p in front.points]
    assert front.monotone(SLACK), front.points
    assert front.flat is False  # the default setting trades visibly
    assert front.point(SMALLEST_ETA).time_s > 1.25 * front.point(1.0).time_s


def test_heavier_loads_take_longer_below_eta_1():
    """For each η₁ < 1, T rises with payload, and from empty to 150 kg by at least 20 % at η₁ = 0.5."""
    fronts = PayloadFronts(tuple(lift_front(kg) for kg in PAYLOADS), lift().payload_kg, 0.5)
    for eta in front_etas(False):
        times = [t for _, t in fronts.times_at(eta)]
        assert len(times) == len(PAYLOADS)
        assert is_monotone(times, increasing=True, rel_tol=SLACK), (eta, times)
        if eta <= 0.5:
            assert times[-1] > times[0] * 1.2, (eta, times)
    at_one = [t for _, t in fronts.times_at(1.0)]
    assert relative_spread(at_one) < 0.01  # at η₁ = 1 the joints and the pump limit the lift, not the load


# --- loading cycles ------------------------------------------------------------------------------


@functools.lru_cache(maxsize=None)
def cycle_front(payload_kg: float) -> Front:
    """The truck-loading-no-dig cycle's front at ``payload_kg`` (grid 60, the real planner), three η₁."""
    from workbench.task.scenario import load_scenario

    request = load_scenario("truck-loading-no-dig").updated(grid=60, payload_kg=payload_kg)
    return compute_front(request, lambda r: plan(r, robot()), etas=(0.25, 0.5, 1.0))


def test_a_cycles_front_carries_the_cycle_metrics_and_is_monotone():
    front = cycle_front(70.0)
    assert front.cycle and front.complete and all(p.ok and p.verified for p in front.points), front.points
    assert front.monotone(SLACK) and front.flat is False
    cycle_times = front.axis("cycle_time_s")
    assert cycle_times == front.axis("time_s")  # the front's T is the cycle's
    for p in front.points:
        assert len(p.leg_times_s) == 3 and p.cycle_time_s == pytest.approx(sum(p.leg_times_s), rel=1e-12)
        assert p.tonnes_per_hour == pytest.approx(70.0 * 3.6 / p.cycle_time_s, rel=1e-12)
        assert p.energy_per_tonne == pytest.approx(p.energy / 0.07, rel=1e-12)
        assert p.pump_energy_kj_per_tonne is not None and p.pump_energy_kj_per_tonne > 0
    # η₁ ascending: the cycle shortens, so more tonnes per hour, and costs more energy per tonne.
    assert is_monotone(front.axis("tonnes_per_hour"), increasing=True)
    assert is_monotone(front.axis("energy_per_tonne"), increasing=True, rel_tol=SLACK)
    assert front.axis("eta") == (0.25, 0.5, 1.0)


def test_a_cycles_payload_fronts_give_each_metric_per_payload():
    fronts = PayloadFronts((cycle_front(0.0), cycle_front(70.0)), 70.0, 0.5)
    assert fronts.complete and fronts.current is fronts.fronts[1]
    per_tonne = fronts.values_at(0.5, "energy_per_tonne")
    assert [kg for kg, _ in per_tonne] == [70.0]  # nothing loaded: no energy per tonne, left out
    rates = dict(fronts.values_at(0.5, "tonnes_per_hour"))
    assert rates[0.0] == 0.0 and rates[70.0] > 0
    assert fronts.times_at(0.5) == fronts.values_at(0.5, "cycle_time_s")
    assert fronts.fronts[0].point(0.5).energy_per_tonne is None


def test_a_single_paths_points_have_no_cycle_metrics():
    point = lift_front(70.0).point(1.0)
    assert point.cycle_time_s is None and point.leg_times_s == () and point.energy_per_tonne is None
    assert math.isnan(point.value("tonnes_per_hour")) and not lift_front(70.0).cycle
    assert all(math.isnan(v) for v in lift_front(70.0).axis("energy_per_tonne"))
    with pytest.raises(ValueError, match="axis"):
        point.value("speed")
