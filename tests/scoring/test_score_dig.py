"""``workbench score`` of a run that starts with its dig (``truck-loading``: dig, loaded, dump, return).

The runs are the planner's own verified cycle under the machine's limits (grid 200), changed as in
``test_score.py``. In the dig the run's joint loads must hold the soil's resistance and the fill along
the run's own cut, so the torques are cross-checked against the planner's, which hold them, and
against the same motion without the soil.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from _core import robot, run_cli

from workbench.model.dynamics import dynamics_of
from workbench.model.robot import MACHINE_JOINT_NAMES, machine_of
from workbench.scoring.comparison import ScoreError, score_run
from workbench.scoring.recording import checked
from workbench.task.scenario import load_scenario

GRID = 200
SCENARIO = ("--scenario", "truck-loading", "--limits", "machine", "--grid", str(GRID))
NAMES = ["dig", "loaded", "dump", "return"]


@pytest.fixture(scope="module")
def planned(tmp_path_factory):
    """The cycle's optimum as ``plan`` writes it: (folder, trajectory document, t (K,), q (K, 4))."""
    d = tmp_path_factory.mktemp("score_dig")
    code, _, err = run_cli("plan", *SCENARIO, "--eta", "1", "--out", d / "plan.json", "--csv", d / "plan.csv")
    assert code == 0, err
    doc = json.loads((d / "plan.json").read_text())
    assert doc["metrics"]["verified"] and [leg["name"] for leg in doc["cycle"]["legs"]] == NAMES
    return d, doc, np.array(doc["t"]), np.array(doc["q"])


def request(**changes):
    return load_scenario("truck-loading").updated(eta=1.0, grid=GRID, limit_set="machine", **changes).validate()


def scored(t, q, phases=None, **changes):
    arm = robot()
    rec = checked(t, {n: q[:, j] for j, n in enumerate(MACHINE_JOINT_NAMES)}, phases, "csv", machine_of(arm))
    return score_run(rec, request(**changes), arm, with_scenario=False)


def test_the_dig_cycle_scored_against_itself_finds_its_four_legs_and_its_fill(planned, tmp_path):
    d, plan_doc, _, _ = planned
    code, out, err = run_cli("score", d / "plan.csv", *SCENARIO, "--out", tmp_path / "r.json")
    assert code == 0, err
    doc = json.loads((tmp_path / "r.json").read_text())
    legs = plan_doc["cycle"]["legs"]
    assert [p["name"] for p in doc["phases"]] == NAMES
    assert [p["found_by"] for p in doc["phases"]] == ["soil", "rests", "rests", "rests"]
    for p, leg in zip(doc["phases"], legs):
        assert p["start_s"] == pytest.approx(leg["start_s"], abs=0.03)
        assert p["optimal_time_s"] == pytest.approx(leg["duration_s"], rel=0.01)
        assert p["payload_kg"] == pytest.approx(leg["payload_kg"], rel=1e-6)
    # The fill is the run's own cut, the same soil the plan's dig took in; it is what the cycle carries.
    assert doc["fill_kg"] == pytest.approx(plan_doc["cycle"]["payload_kg"], rel=1e-3)
    assert doc["fill_kg"] > 50.0
    assert doc["tonnes_per_hour"]["run"] == pytest.approx(doc["fill_kg"] / 1000 * 3600 / doc["operator_time_s"])
    assert doc["tonnes_per_hour"]["optimum"] == pytest.approx(plan_doc["cycle"]["tonnes_per_hour"], rel=0.01)
    assert abs(doc["time_lost_s"]) <= 0.005 * doc["optimal_time_s"]
    assert doc["violations"] == [] and doc["score"] >= 99.5
    # The dig's energy is mostly the soil's: the run's and the optimum's agree, as the times do.
    dig = doc["phases"][0]["energies"]
    assert dig["run"]["effort"] == pytest.approx(dig["optimum"]["effort"], rel=0.02)
    assert f"filled the bucket with {doc['fill_kg']:.1f} kg of loam" in out


def test_the_runs_torques_in_the_dig_hold_the_soils_resistance(planned):
    """The run's inverse dynamics against the planner's torques (which hold the soil), and the same motion
    without the soil, which must miss them by far more."""
    _, plan_doc, t, q = planned
    s = scored(t, q)
    tau_plan = np.array(plan_doc["tau"])
    dig = s.phases[0].phase
    inner = slice(dig.start + 30, dig.end - 30)  # the smoothing's end windows and the leg's rests aside
    effort = machine_of(robot()).limits.effort
    error = np.abs(s.motion.tau[inner] - tau_plan[inner]) / effort
    assert error.max() < 0.03
    bare = dynamics_of(s.robot, 0.0).inverse_dynamics(s.motion.q[inner], s.motion.qd[inner], s.motion.qdd[inner])
    assert (np.abs(bare - tau_plan[inner]) / effort).max() > 5 * error.max()


@pytest.mark.parametrize("factor", [1.25])
def test_a_slowed_copy_loses_its_slowing_in_every_phase_the_dig_too(planned, factor):
    _, plan_doc, t, q = planned
    doc = scored(factor * t, q).document()
    assert [p["name"] for p in doc["phases"]] == NAMES
    assert doc["time_lost_fraction"] == pytest.approx(factor - 1, abs=0.01)
    for p, leg in zip(doc["phases"], plan_doc["cycle"]["legs"]):
        assert p["time_lost_s"] == pytest.approx((factor - 1) * leg["duration_s"], abs=0.03 + 0.01 * leg["duration_s"])
    # Slower, the same cut: the same fill.
    assert doc["fill_kg"] == pytest.approx(plan_doc["cycle"]["payload_kg"], rel=1e-3)


def test_a_trajectory_file_of_the_dig_cycle_gives_its_legs_as_phases(planned, tmp_path):
    d, plan_doc, _, _ = planned
    code, _, err = run_cli("score", d / "plan.json", *SCENARIO, "--out", tmp_path / "r.json")
    assert code == 0, err
    doc = json.loads((tmp_path / "r.json").read_text())
    assert [p["name"] for p in doc["phases"]] == NAMES
    assert [p["found_by"] for p in doc["phases"]] == ["phase column"] * 4
    assert doc["fill_kg"] == pytest.approx(plan_doc["cycle"]["payload_kg"], rel=1e-3)


def test_a_shallower_cut_fills_less_and_carries_less(planned):
    """The same run with the ground 0.1 m lower: the teeth cut 0.1 m less deep, so the fill (below the
    bucket's capacity now) is the swept volume's, found from the run and not from the plan."""
    _, _, t, q = planned
    base = request()
    ground = base.scene.ground
    lower = base.updated(scene=base.scene.__class__(ground=ground.__class__(height_m=ground.height_m - 0.1,
                                                                              dig_area=ground.dig_area),
                                                    truck=base.scene.truck))
    arm = robot()
    rec = checked(t, {n: q[:, j] for j, n in enumerate(MACHINE_JOINT_NAMES)}, None, "csv", machine_of(arm))
    full = score_run(rec, base, arm, with_scenario=False)
    shallow = score_run(rec, lower.validate(), arm, with_scenario=False)
    assert 0.0 < shallow.carried.fill_kg < full.carried.fill_kg
    cut = lower.soil_cut
    dig = shallow.phases[0].phase
    assert shallow.carried.fill_kg == pytest.approx(cut.fill_kg(shallow.robot, shallow.motion.q[dig.start : dig.end + 1])[-1])
    assert shallow.loaded_kg == pytest.approx(shallow.carried.fill_kg)
    assert shallow.phases[1].payload_kg == pytest.approx(shallow.carried.fill_kg)


def test_a_run_that_digs_after_its_first_motion_is_refused_naming_when(planned):
    """The cycle run from its return leg on, then its dig: the teeth enter the soil after the first motion."""
    _, plan_doc, t, q = planned
    ret = plan_doc["cycle"]["legs"][3]["start_s"]
    k = int(np.searchsorted(t, ret))
    dig_end = int(np.searchsorted(t, plan_doc["cycle"]["legs"][1]["start_s"]))
    q2 = np.concatenate([q[k:], q[1:dig_end]])
    t2 = np.arange(len(q2)) * (t[1] - t[0])
    with pytest.raises(ScoreError) as exc:
        scored(t2, q2)
    assert exc.value.exit_code == 2
    when = float(t2[len(q) - k])
    assert "enter the soil at" in str(exc.value) and "scored from the start of its dig" in str(exc.value)
    said = float(str(exc.value).split("enter the soil at ")[1].split(" s")[0])
    assert said == pytest.approx(when, abs=0.5)


def test_without_the_soil_the_same_run_has_no_dig_phase(planned):
    _, _, t, q = planned
    doc = scored(t, q, soil="none").document()
    assert "dig" not in [p["name"] for p in doc["phases"]] and doc["fill_kg"] is None
