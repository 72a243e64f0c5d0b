"""Plans that cut soil: the soil's load is in the rows, the trajectory's torques and the verification, a soil
the machine cannot cut is refused by name, and the trajectory file says what was cut."""

from __future__ import annotations

import json

import numpy as np
import pytest
from _core import run_cli

from workbench.model.dynamics import dynamics_of
from workbench.model.kinematics import bucket_point
from workbench.model.soil import cut
from workbench.planner.pipeline import plan
from workbench.planner.verify import verify
from workbench.task.request import RequestError
from workbench.task.scenario import load_scenario


@pytest.fixture(scope="module")
def dig():
    return load_scenario("dig").updated(grid=300)


@pytest.fixture(scope="module")
def planned(dig, robot):
    return {soil: plan(dig.updated(soil=soil), robot) for soil in ("none", "loam")}


def test_a_dig_through_loam_plans_verified_and_loads_the_cylinders(planned):
    none, loam = planned["none"], planned["loam"]
    assert none.ok and loam.ok, (none.message, loam.message)
    assert none.verification.passed and loam.verification.passed
    # The bucket's cylinder holds the cut: its peak pressure at least 1.5 × the empty stroke's.
    peak = lambda o: np.abs(o.hydraulic.cap_pressure - o.hydraulic.rod_pressure).max(axis=0)  # noqa: E731
    bucket = loam.robot.joint_names.index("bucket_joint")
    assert peak(loam)[bucket] >= 1.5 * peak(none)[bucket]
    assert loam.verification.peaks["effort"][bucket] > 2 * none.verification.peaks["effort"][bucket]


def test_the_trajectorys_torques_hold_the_soil_and_carry_what_it_cut(planned, dig):
    """Power balance on the samples: the joints' power beyond the dynamics with the soil taken in so far,
    (τ − τ_fill)·q̇, is the soil's force times the teeth's speed. The fill and the speed are found here in time
    (∫ w d |ẋ| dt, the teeth's velocity by differences of their positions), the force from the earthmoving
    equation at the teeth's depth: none of it from the load's Jacobian or its path-ordered sums."""
    loam = planned["loam"]
    robot, sm, load = loam.robot, loam.samples, dig.soil_cut
    tip = bucket_point(robot, sm.q, robot.tip)
    h = 1e-6
    velocity = (bucket_point(robot, sm.q + h * sm.qd, robot.tip) - bucket_point(robot, sm.q - h * sm.qd, robot.tip)) / (2 * h)
    speed = np.linalg.norm(velocity, axis=1)
    region = load.region
    inside = (tip[:, 0] >= region.x_m[0]) & (tip[:, 0] <= region.x_m[1])
    depth = np.where(inside, np.maximum(region.surface_z_m - tip[:, 2], 0.0), 0.0)
    rate = load.width_m * depth * speed  # m³/s
    volume = np.concatenate([[0.0], np.cumsum((rate[1:] + rate[:-1]) / 2 * np.diff(sm.t))])
    fill = np.minimum(volume, load.capacity_m3) * load.soil.unit_weight_n_m3 / np.linalg.norm(robot.gravity)
    assert fill[-1] > 20.0  # the stroke takes in soil
    assert np.allclose(fill, load.fill_kg(robot, sm.q), rtol=2e-3, atol=0.05)
    empty = dynamics_of(robot, dig.payload_kg).inverse_dynamics(sm.q, sm.qd, sm.qdd)
    per_kg = dynamics_of(robot, dig.payload_kg + 1.0).inverse_dynamics(sm.q, sm.qd, sm.qdd) - empty
    carried = empty + load.fill_kg(robot, sm.q)[:, None] * per_kg
    power = np.einsum("kj,kj->k", sm.tau - carried, sm.qd)
    force = np.array([cut(load.soil, load.width_m, d, load.rake_rad).resultant_n if d > 0 and v > 0 else 0.0
                      for d, v in zip(depth, speed)])
    assert (force > 0).sum() > 0.3 * len(force)
    assert np.allclose(power, force * speed, rtol=1e-4, atol=1e-6 * force.max())


def test_the_verification_checks_the_soils_load(planned, dig):
    """The empty stroke's motion, checked as a cut through loam, breaks the bucket's torque limit lowered
    between the two plans' peaks; planning the cut under that limit is refused, the soil named as the cause
    (the arm alone could be held)."""
    none, loam = planned["none"], planned["loam"]
    robot = loam.robot
    bucket = robot.joint_names.index("bucket_joint")
    limit = 0.8 * loam.verification.peaks["effort"][bucket]
    assert none.verification.peaks["effort"][bucket] < limit
    lowered = dig.updated(soil="loam", limits={"effort": {"bucket_joint": float(limit)}})
    limits = lowered.joint_limits(robot.limits, robot.joint_names)
    t, q = none.samples.t, none.samples.q
    without = verify(robot, limits, t, q, dig.payload_kg, "included")
    with_soil = verify(robot, limits, t, q, dig.payload_kg, "included", load=lowered.soil_cut)
    assert without.passed and not with_soil.passed
    assert any(v.kind == "effort" and v.joint == "bucket_joint" for v in with_soil.violations)
    refused = plan(lowered, robot)
    assert refused.status.exit_code == 2
    assert refused.message.startswith("soil 'loam' cannot be cut along this path: holding the bucket against it")
    assert f"bucket_joint's effort limit is {limit:.0f} N·m" in refused.message


def test_a_soil_too_strong_to_cut_is_refused_naming_the_soil_and_the_joint(dig, robot):
    out = plan(dig.updated(soil="clay"), robot)
    assert out.status.exit_code == 2
    assert "soil 'clay' cannot be cut" in out.message and "bucket_joint" in out.message
    code, _, err = run_cli("plan", "--scenario", "dig", "--soil", "clay", "--limits", "machine")
    assert code == 2 and "soil 'clay' cannot be cut" in err and "relief pressure" in err


@pytest.mark.parametrize(("scenario", "needs"), [("lift", "dig area"), ("truck-loading-no-dig", "cut by a dig")])
def test_soil_needs_a_dig_area_and_a_path_or_a_dig_that_cuts_it(scenario, needs):
    with pytest.raises(RequestError, match=needs):
        load_scenario(scenario).updated(soil="loam").validate()
    code, _, err = run_cli("plan", "--scenario", scenario, "--soil", "loam")
    assert code == 2 and err.startswith("error: soil:")


def test_the_trajectory_file_says_what_was_cut(tmp_path):
    out = tmp_path / "dig.json"
    code, stdout, err = run_cli("plan", "--scenario", "dig", "--grid", "300", "--out", out)
    assert code == 0, err
    doc = json.loads(out.read_text())
    soil = doc["soil"]
    assert soil["name"] == "loam" and doc["request"]["soil"] == "loam"
    depth, force = np.array(soil["depth_m"]), np.array(soil["tip_force_n"])
    assert depth.shape == (len(doc["t"]),) and force.shape == (len(doc["t"]), 3)
    assert soil["peak_tip_force_n"] == pytest.approx(np.linalg.norm(force, axis=1).max())
    fill = np.array(soil["fill_kg"])
    assert fill.shape == depth.shape and np.all(np.diff(fill) >= 0) and fill[-1] > 20.0
    assert f"the bucket took in {fill[-1]:.1f} kg" in stdout
    assert f"up to {soil['peak_tip_force_n']:.0f} N" in stdout
    # The force opposes the teeth's motion wherever they cut.
    cutting = np.linalg.norm(force, axis=1) > 0
    assert cutting.any() and np.all(depth[cutting] > 0)
    # The file plans again as it was: the same soil, the same duration.
    code, again, err = run_cli("plan", "--scenario", out, "--grid", "300")
    assert code == 0 and f"duration {doc['duration_s']:.3f} s" in again
