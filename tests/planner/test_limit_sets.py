"""The limit sets (``limit_set``): the paper's Table 3 and the machine's own limits. How a request names one,
what the machine set holds (and what it leaves to the hydraulics), scenario and trajectory files carrying
it, bad names refused, the truck-loading-no-dig cycle under both sets against the field's cycle times, the sweep
and the workbench under the machine set."""

import csv
import json
import math
import sys

import numpy as np
import pytest
import yaml
from _app import TIMEOUT, fast
from _core import run_cli

from workbench.model.dynamics import dynamics_of
from workbench.model.hydraulic_state import hydraulic_state
from workbench.model.hydraulics_yaml import load_hydraulics
from workbench.model.robot import DEFAULT_URDF, load_machine, load_robot
from workbench.outputs.export import trajectory_json
from workbench.planner.outcome import PlanStatus
from workbench.planner.pipeline import plan
from workbench.planner.verify import LIMIT_TOLERANCE, finite_differences
from workbench.studies import sweep
from workbench.task.request import LIMIT_RANGES, LIMIT_SETS, RequestError
from workbench.task.scenario import BUILTIN_SCENARIOS, load_scenario, parse_scenario

DESCRIPTION = DEFAULT_URDF.parent
sys.path.insert(0, str(DESCRIPTION))
import generate  # noqa: E402  (robot_description/generate.py: the one source of the figures)

NO_LIMIT = {kind: hi for kind, (_, hi) in LIMIT_RANGES.items()}
FIELD_CYCLE_S = 17.0  # Caterpillar Performance Handbook: 10–17 s cycles with the truck beside the machine
PAPER_SHARE = 0.65  # the machine's cycle at most this share of the paper-limits cycle


def yaml_limits() -> dict:
    return yaml.safe_load((DESCRIPTION / "joint_limits.yaml").read_text())["joint_limits"]


# -- the sets themselves ------------------------------------------------------------------------------


def test_old_files_plan_under_the_paper_and_the_key_round_trips():
    for name, body in BUILTIN_SCENARIOS.items():
        assert "limit_set" not in body
        assert load_scenario(name).limit_set == "paper", name
    lift = load_scenario("lift")
    for limit_set in LIMIT_SETS:
        request = lift.updated(limit_set=limit_set).validate()
        text = request.to_json()
        assert json.loads(text)["limit_set"] == limit_set
        assert parse_scenario(text) == request
    assert hash(lift.updated(limit_set="machine")) != hash(lift)
    # a file as written before the key existed: every field the request had, and no limit_set
    older = lift.updated(limit_set="machine", scene=load_scenario("lift-to-truck").scene).to_dict()
    del older["limit_set"]
    assert parse_scenario(json.dumps(older)).limit_set == "paper"


def test_overrides_sit_on_top_of_the_chosen_set():
    text = json.dumps({"waypoints": BUILTIN_SCENARIOS["lift"]["waypoints"], "limit_set": "machine",
                       "limits": {"velocity": {"boom_joint": 0.3}, "jerk": {"bucket_joint": 2.0}}})
    request = parse_scenario(text)
    robot = load_robot()
    lim = request.joint_limits(robot.limits, robot.joint_names)
    assert lim.velocity.tolist() == [0.3, NO_LIMIT["velocity"], NO_LIMIT["velocity"]]
    assert lim.jerk[2] == 2.0 and lim.jerk[:2].tolist() == [yaml_limits()[j]["machine_max_jerk"]
                                                           for j in ("boom_joint", "arm_joint")]


@pytest.mark.parametrize("value", ["Machine", "", 1, None, ["machine"]])
def test_a_bad_limit_set_is_refused_by_name(value):
    with pytest.raises(RequestError, match="limit_set"):
        load_scenario("lift").updated(limit_set=value).validate()


def test_the_machine_set_needs_the_hydraulics_and_the_cli_refuses_it_without(tmp_path):
    with pytest.raises(RequestError, match="limit_set: 'machine' needs hydraulics"):
        load_scenario("lift").updated(limit_set="machine", hydraulics=False).validate()
    scenario = tmp_path / "s.json"
    scenario.write_text(json.dumps({"waypoints": BUILTIN_SCENARIOS["lift"]["waypoints"], "hydraulics": False}))
    out = tmp_path / "t.json"
    code, _, err = run_cli("plan", "--scenario", scenario, "--limits", "machine", "--grid", "60", "--out", out)
    assert code == 2 and "limit_set" in err and "Traceback" not in err
    assert not out.exists()
    code, _, err = run_cli("plan", "--limits", "Machine", "--grid", "60", "--out", out)
    assert code == 2 and "--limits" in err and not out.exists()
    for command, extra in (("serve", ["--port", "0"]), ("export-replay", ["--out", out]), ("snapshot", ["--out", out])):
        code, _, err = run_cli(command, "--scenario", scenario, "--limits", "machine", *extra)
        assert code == 2 and "limit_set: 'machine' needs hydraulics" in err, (command, err)  # before it starts
        assert not out.exists()


@pytest.mark.parametrize("machine", [False, True], ids=["arm", "machine"])
def test_the_machine_set_has_no_table_3_caps_and_the_descriptions_own_figures(machine):
    robot = load_machine() if machine else load_robot()
    names = robot.joint_names
    request = load_scenario("truck-loading-no-dig" if machine else "lift")
    paper = request.joint_limits(robot.limits, names)
    table3 = robot.limits.for_gravity("included")
    for kind in (*table3.KINDS, "lower", "upper"):  # the paper's set is what it always was
        assert np.array_equal(getattr(paper, kind), getattr(table3, kind)), kind
    own = request.updated(limit_set="machine").joint_limits(robot.limits, names)
    described = yaml_limits()
    for gravity in ("included", "compensated"):
        lim = request.updated(limit_set="machine", gravity=gravity).joint_limits(robot.limits, names)
        assert np.all(lim.acceleration == NO_LIMIT["acceleration"]) and np.all(lim.effort == NO_LIMIT["effort"])
    for i, joint in enumerate(names):
        velocity = described[joint]["machine_max_velocity"]
        assert own.velocity[i] == (NO_LIMIT["velocity"] if velocity is None else velocity)
        assert own.jerk[i] == described[joint]["machine_max_jerk"]
        assert (own.lower[i], own.upper[i]) == (paper.lower[i], paper.upper[i])  # the stroke ends stay
    if machine:  # the swing keeps its motor's speed, the URDF's
        assert own.velocity[0] == paper.velocity[0] == pytest.approx(8.5 * 2 * math.pi / 60, abs=1e-4)


def test_a_description_without_the_machine_figures_plans_paper_and_refuses_machine_by_name(tmp_path):
    for name in ("excavator.urdf", "hydraulics.yaml"):
        (tmp_path / name).write_text((DESCRIPTION / name).read_text())
    older = "".join(line for line in (DESCRIPTION / "joint_limits.yaml").read_text().splitlines(keepends=True)
                    if "machine_max_" not in line)
    (tmp_path / "joint_limits.yaml").write_text(older)
    robot = load_robot(tmp_path / "excavator.urdf")
    request = load_scenario("lift").updated(grid=80, eta=1.0)
    assert plan(request, robot).status is PlanStatus.OK
    refused = plan(request.updated(limit_set="machine"), robot)
    assert refused.status is PlanStatus.INVALID_INPUT and "limit_set" in refused.message
    assert "machine_max_jerk" in refused.message


def test_the_jerk_bounds_are_the_full_speeds_over_the_valves_response_squared():
    """Recomputed from hydraulics.yaml's cylinders (moment arms by the workbench's own linkage model, not
    the generator's) and the URDF's swing speed."""
    model = load_hydraulics(DESCRIPTION / "hydraulics.yaml")
    robot = load_robot()
    described = yaml_limits()
    q = np.linspace(robot.limits.lower, robot.limits.upper, 4001)
    arms = np.abs(model.moment_arms(q))
    speeds = model.pump.max_flow_m3s / model.cap_areas / ((arms.min(axis=0) + arms.max(axis=0)) / 2)
    response = generate.VALVE_RESPONSE_S
    for joint, speed in zip(robot.joint_names, speeds):
        assert described[joint]["machine_max_jerk"] == pytest.approx(speed / response**2, abs=0.006), joint
    swing_speed = load_machine().limits.velocity[0]
    assert described["swing_joint"]["machine_max_jerk"] == pytest.approx(swing_speed / response**2, abs=0.006)


# -- the cycle under both sets ------------------------------------------------------------------------


@pytest.fixture(scope="module")
def cycles():
    """``truck-loading-no-dig --eta 1`` at grid 1000 under each set (the two whole-cycle plans of this module)."""
    robot = load_robot()
    request = load_scenario("truck-loading-no-dig").updated(eta=1.0)
    return {ls: plan(request.updated(limit_set=ls), robot) for ls in LIMIT_SETS}


def test_the_machine_cycle_is_a_field_cycle_and_far_below_the_paper_limits_one(cycles):
    paper, machine = cycles["paper"], cycles["machine"]
    for outcome in (paper, machine):
        assert outcome.status is PlanStatus.OK and outcome.verification.passed, outcome.message
    assert machine.cycle.cycle_time_s <= FIELD_CYCLE_S
    assert machine.cycle.cycle_time_s <= PAPER_SHARE * paper.cycle.cycle_time_s
    assert machine.cycle.cycle_time_s == pytest.approx(sum(machine.cycle.leg_times_s))
    assert machine.samples.t[-1] >= machine.cycle.cycle_time_s - 0.011  # the samples cover the whole cycle


def test_the_machine_cycle_outruns_table_3_yet_keeps_every_machine_limit(cycles):
    """Recomputed from the samples alone (finite differences, the hydraulic state of q, q̇ and τ), against
    the figures read from the description files, not the plan's own report."""
    machine = load_machine()
    out = cycles["machine"]
    t, q = out.samples.t, out.samples.q
    h = t[1] - t[0]
    qd, qdd, qddd = finite_differences(q, h)
    slack = 1 + LIMIT_TOLERANCE
    table3 = np.array([machine.limits.velocity[0], *(generate.VELOCITY[k] for k in generate.LINKS)])
    arm = slice(1, None)
    assert np.any(np.abs(qd[:, arm]).max(axis=0) > table3[arm])  # faster than the paper would allow
    described = yaml_limits()
    jerk = np.array([described[j]["machine_max_jerk"] for j in machine.joint_names])
    assert np.all(np.abs(qddd).max(axis=0) <= jerk * slack)
    assert np.abs(qddd).max(axis=0).max() / jerk.max() > 0.5  # the bound is reached, not idle
    assert np.abs(qd[:, 0]).max() <= machine.limits.velocity[0] * slack  # the swing motor's speed
    # the hydraulics, from τ by inverse dynamics of the samples (each leg with its own payload)
    legs = out.cycle.leg_times_s
    edges = np.concatenate([[0.0], np.cumsum(legs)])
    payloads = [leg.request.payload_kg for leg in out.legs]
    tau = np.empty_like(q)
    for k, payload in enumerate(payloads):
        rows = (t >= edges[k] - 1e-9) & (t <= edges[k + 1] + 1e-9)
        tau[rows] = dynamics_of(machine, payload).inverse_dynamics(q[rows], qd[rows], qdd[rows])
    state = hydraulic_state(machine.pump_circuit, q, qd, tau)
    hydraulics = yaml.safe_load((DESCRIPTION / "hydraulics.yaml").read_text())
    pump = hydraulics["pump"]
    relief = np.array([hydraulics["swing_motor"]["relief_pa"], *[pump["relief_pa"]] * 3])
    assert np.all(np.maximum(state.cap_pressure, state.rod_pressure).max(axis=0) <= relief * slack)
    assert state.pump_flow.max() <= pump["max_flow_m3s"] * slack
    assert state.pump_flow.max() >= 0.98 * pump["max_flow_m3s"]  # the pump's flow is what binds
    power = pump["work_modes_w"][pump["default_mode"]]
    assert state.pump_power.max() <= power * slack
    # the stroke ends: every joint inside its URDF range and every cylinder inside its stroke
    assert np.all(q >= machine.limits.lower - 1e-9) and np.all(q <= machine.limits.upper + 1e-9)
    cylinders = hydraulics["cylinders"]
    lengths = machine.pump_circuit.lengths(q)[:, 1:]
    for i, c in enumerate(cylinders.values()):
        assert c["retracted_m"] <= lengths[:, i].min() and lengths[:, i].max() <= c["retracted_m"] + c["stroke_m"]


def test_the_trajectory_file_says_which_set_was_planned(cycles, tmp_path):
    out = cycles["machine"]
    doc = json.loads(trajectory_json(out, out.robot.joint_names))
    assert doc["limit_set"] == "machine" and doc["request"]["limit_set"] == "machine"
    assert doc["limits"]["acceleration"] == [NO_LIMIT["acceleration"]] * 4
    path = tmp_path / "t.json"
    path.write_text(json.dumps(doc))
    assert load_scenario(str(path)) == out.request  # replanned as it was planned


# -- the trade-off under the machine set ------------------------------------------------------------------


def test_the_sweep_under_the_machine_set_trades_time_for_energy(tmp_path):
    code, _, err = run_cli("sweep", "--scenario", "lift", "--limits", "machine", "--payloads", "53,79",
                           "--etas", "0.1,0.5,1", "--grid", "150", "--workers", "1", "--out", tmp_path / "sw")
    assert code == 0, err
    rows = list(csv.DictReader((tmp_path / "sw" / "sweep.csv").open()))
    assert {r["limit_set"] for r in rows} == {"machine"}
    for payload in ("53.0", "79.0"):
        opt = sorted((r for r in rows if r["method"] == "optimal" and r["payload_kg"] == payload),
                     key=lambda r: float(r["eta"]))
        assert [r["verified"] for r in opt] == ["True"] * 3, [r["message"] for r in opt]
        times, energies = [float(r["time_s"]) for r in opt], [float(r["energy"]) for r in opt]
        assert all(b < a for a, b in zip(times, times[1:])), times  # T falls as η₁ grows
        assert all(b > a for a, b in zip(energies, energies[1:])), energies  # E rises
        manual = next(r for r in rows if r["method"] == "manual" and r["payload_kg"] == payload)
        assert manual["verified"] == "True" and float(manual["time_s"]) >= times[-1]


def test_the_sweep_rows_keep_the_set_in_one_process_as_in_the_file():
    base = load_scenario("lift").updated(grid=80, limit_set="machine")
    rows = sweep.run_sweep(base, [70.0], [1.0], workers=1)
    assert {r["limit_set"] for r in rows} == {"machine"}
    paper = sweep.run_sweep(base.updated(limit_set="paper"), [70.0], [1.0], workers=1)
    fast_row = next(r for r in rows if r["method"] == "optimal")
    slow_row = next(r for r in paper if r["method"] == "optimal")
    assert fast_row["verified"] and slow_row["verified"] and fast_row["time_s"] < slow_row["time_s"]


# -- the workbench ------------------------------------------------------------------------------------------


def test_the_task_folders_limits_selector_replans_and_refuses_a_bad_name(make_workbench, lift_request):
    wb = make_workbench(fast(lift_request, jerk=True))
    paper_duration = wb.view.duration
    assert wb.panels.limit_set.value == "paper" and tuple(wb.panels.limit_set.options) == LIMIT_SETS
    wb.set_option("limit_set", "machine")
    assert wb.wait_idle(TIMEOUT) and wb.fault is None
    out = wb.view.outcome
    assert out.request.limit_set == "machine" and out.verification.passed
    assert wb.view.duration < paper_duration
    assert wb.panels.limit_set.value == "machine"
    readout = wb.panels.readout.content
    assert "machine limits" in readout
    boom_row = next(line for line in readout.splitlines() if line.startswith("| boom |"))
    assert boom_row.count("no limit") == 3 and boom_row.count("%") == 1  # velocity, accel., torque; the jerk's %
    # the limit fields show the set's own figures: no acceleration cap, the valves' jerk
    assert wb.panels.limits["acceleration"]["boom_joint"].value == NO_LIMIT["acceleration"]
    assert wb.panels.limits["jerk"]["boom_joint"].value == yaml_limits()["boom_joint"]["machine_max_jerk"]
    good, refusals = wb.view, wb.refusals
    wb.set_option("limit_set", "factory")
    assert wb.wait_idle(TIMEOUT)
    assert wb.view is good and wb.refusals == refusals + 1 and wb.state.request.limit_set == "machine"
    assert wb.panels.limit_set.value == "machine"


def test_the_trade_off_tab_under_the_machine_set_is_monotone(make_workbench, lift_request):
    wb = make_workbench(fast(lift_request, limit_set="machine"), analysis=True, front_payloads=lambda kg: (kg,))
    assert wb.wait_analysis(TIMEOUT)
    front = wb.front
    assert front.complete and front.request.limit_set == "machine"
    assert all(p.ok and p.verified for p in front.points), [p.message for p in front.points]
    times = [p.time_s for p in front.points]  # η₁ ascending
    energies = [p.energy for p in front.points]
    assert len(times) >= 4
    assert all(b <= a * (1 + 1e-3) for a, b in zip(times, times[1:])), times  # T falls as η₁ grows
    assert all(b >= a * (1 - 1e-3) for a, b in zip(energies, energies[1:])), energies  # E rises
    assert times[0] > 1.2 * times[-1]  # and it is a trade-off, not a flat line
    assert "machine limits" in wb.panels.tradeoff.summary.content
    chart = wb.panels.tradeoff.charts["eta"]
    assert np.isfinite(np.asarray(chart.data[1], float)).sum() == len(front.points)  # drawn, every point
