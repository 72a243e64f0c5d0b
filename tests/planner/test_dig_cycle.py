"""A closed loading cycle that starts with a dig: the dig cuts the soil and fills the bucket, the loaded leg
carries what it took in, the return ends where the dig began, and the cycle's figures follow from the fill."""

from __future__ import annotations

import json

import numpy as np
import pytest
from _core import run_cli

from workbench.app.state import insert_waypoint, move_waypoint, remove_waypoint
from workbench.planner.cycle import cycle_legs, dig_fill_kg
from workbench.planner.pipeline import plan
from workbench.task.request import RequestError
from workbench.task.scenario import load_scenario


@pytest.fixture(scope="module")
def request_():
    return load_scenario("truck-loading").updated(grid=200)


@pytest.fixture(scope="module")
def planned(request_, robot):
    return {soil: plan(request_.updated(soil=soil), robot) for soil in ("loam", "none")}


def test_the_cycle_digs_carries_the_fill_and_closes(planned, request_):
    out = planned["loam"]
    assert out.ok and out.verification.passed, out.message
    assert all(leg.verification.passed for leg in out.legs)
    c = out.cycle
    assert c.leg_names == ("dig", "loaded", "dump", "return")
    dig, loaded, dump, back = out.legs
    # Only the dig cuts; it starts empty and the loaded leg and the dump carry what it took in.
    assert dig.request.soil == "loam" and {leg.request.soil for leg in (loaded, dump, back)} == {"none"}
    fill = dig.request.soil_cut.fill_kg(dig.robot, dig.samples.q)[-1]
    assert fill > 40.0
    assert loaded.request.payload_kg == pytest.approx(fill, rel=2e-3) == dump.request.payload_kg
    assert back.request.payload_kg == 0.0
    # The cycle's figures: what a cycle loads is the fill, at the cycle's time.
    assert c.payload_kg == loaded.request.payload_kg
    assert c.cycle_time_s == pytest.approx(sum(c.leg_times_s)) == pytest.approx(out.time_s)
    assert c.tonnes_per_hour == pytest.approx(c.payload_kg / 1000 * 3600 / c.cycle_time_s, rel=1e-12)
    # Passes to fill the truck: the bed's inside, struck level with its rim, at the soil's density.
    bed = request_.scene.truck.bed
    inside = (bed.length_m - 2 * bed.wall_m) * (bed.width_m - 2 * bed.wall_m) * bed.side_height_m
    density = dig.request.soil_cut.soil.unit_weight_n_m3 / np.linalg.norm(out.robot.gravity)
    assert (c.passes_per_truck - 1) * c.payload_kg < inside * density <= c.passes_per_truck * c.payload_kg
    assert planned["none"].cycle.passes_per_truck is None  # nothing loaded
    # It closes: the return ends in the pose the dig began in, at rest.
    q = out.samples.q
    assert np.abs(q[-1] - q[0]).max() < 1e-3
    assert np.abs(out.samples.qd[[0, -1]]).max() < 1e-9


def test_the_dig_loads_the_bucket_cylinder_beyond_an_empty_stroke(planned):
    loam, none = planned["loam"], planned["none"]
    assert none.ok, none.message
    assert none.cycle.payload_kg == 0.0  # a dig in no soil takes nothing in
    bucket = loam.robot.joint_names.index("bucket_joint")

    def dig_pressure(out):
        h = out.legs[0].hydraulic
        return np.abs(h.cap_pressure - h.rod_pressure)[:, bucket].max()

    assert dig_pressure(loam) >= 1.5 * dig_pressure(none)


def test_the_fill_is_the_soil_swept_along_the_digs_path(request_, robot):
    from workbench.model.robot import machine_of

    machine = machine_of(robot)
    dig = cycle_legs(request_.validate(machine.joint_names), machine)[0]
    assert dig.waypoints == request_.waypoints[: request_.dig_waypoint + 1]
    cut = dig.soil_cut
    assert 0 < dig_fill_kg(dig, machine) <= cut.capacity_m3 * cut.density_kg_m3(machine) + 1e-9
    assert dig_fill_kg(dig.updated(soil="none"), machine) == 0.0


@pytest.mark.parametrize(("change", "message"), [
    ({"dump_waypoint": None}, "dig_waypoint: a dig starts a loading cycle"),
    ({"dig_waypoint": 6}, "dig_waypoint: must be null or an integer from 1 to 5"),
    ({"dig_waypoint": 0}, "dig_waypoint: must be null or an integer from 1 to 5"),
])
def test_a_dig_that_cannot_start_the_cycle_is_refused_by_name(request_, change, message):
    with pytest.raises(RequestError, match=message):
        request_.updated(**change).validate()


def test_a_dig_cycle_that_does_not_close_is_refused(request_, tmp_path):
    wps = list(request_.waypoints)
    wps[-1] = (2.1, 0.0, 0.05, -1.2)
    with pytest.raises(RequestError, match="returns to where the dig began"):
        request_.updated(waypoints=tuple(wps)).validate()
    doc = json.loads(request_.to_json())
    doc["waypoints"][-1] = [2.1, 0.0, 0.05, -1.2]
    f = tmp_path / "open.json"
    f.write_text(json.dumps(doc))
    code, _, err = run_cli("plan", "--scenario", f)
    assert code == 2 and "returns to where the dig began" in err


@pytest.mark.parametrize(("waypoint", "obstacle"), [
    ((1.4, 0.0, -1.1, -2.0), "into the floor of the dig area"),  # deeper than the 1 m trench
    ((1.2, 0.8, -0.25, -2.0), "into the ground outside the dig area"),  # cutting beside it
])
def test_a_dig_deeper_than_the_trench_or_outside_its_area_is_refused_naming_the_segment(request_, tmp_path,
                                                                                       waypoint, obstacle):
    doc = json.loads(request_.to_json())
    doc["waypoints"][2] = list(waypoint)
    f = tmp_path / "dig.json"
    f.write_text(json.dumps(doc))
    code, out, err = run_cli("plan", "--scenario", f, "--out", tmp_path / "plan.json")
    assert code == 2, out + err
    assert "dig (waypoints 1–5): segment 2 (waypoint 2 → 3): the bucket passes " + obstacle in err
    assert not (tmp_path / "plan.json").exists()


def test_editing_keeps_the_cycle_closed_and_its_dig(request_):
    last = len(request_.waypoints) - 1
    moved = move_waypoint(request_, 0, 2.05, 0.0, 0.1)
    assert moved.waypoints[0] == moved.waypoints[last] and moved.waypoints[0][0] == 2.05
    moved.validate()
    wider, k = insert_waypoint(request_, 1)
    assert k == 2 and wider.dig_waypoint == request_.dig_waypoint + 1 and wider.dump_waypoint == request_.dump_waypoint + 1
    wider.validate()
    narrower = remove_waypoint(request_, 2)
    assert narrower.dig_waypoint == request_.dig_waypoint - 1 and narrower.dump_waypoint == request_.dump_waypoint - 1
    narrower.validate()
    for k in (0, request_.dig_waypoint, last):
        with pytest.raises(Exception, match="dig"):
            remove_waypoint(request_, k)


def test_the_trajectory_file_and_summary_name_the_dig(tmp_path):
    out = tmp_path / "cycle.json"
    code, stdout, err = run_cli("plan", "--scenario", "truck-loading", "--grid", "200", "--out", out)
    assert code == 0, err
    doc = json.loads(out.read_text())
    legs = doc["cycle"]["legs"]
    assert [leg["name"] for leg in legs] == ["dig", "loaded", "dump", "return"] == doc["cycle"]["leg_names"]
    assert legs[1]["payload_kg"] == doc["cycle"]["payload_kg"] > 40
    fill = np.array(doc["soil"]["fill_kg"])
    assert fill.shape == (len(doc["t"]),) and fill[-1] == 0.0  # tipped out at the dump
    assert fill.max() == pytest.approx(doc["cycle"]["payload_kg"], rel=2e-3)
    assert "cycle: " in stdout and "(dig + loaded + dump + return: " in stdout
    assert f"kg per cycle ({doc['cycle']['passes_per_truck']} to fill the truck)" in stdout


@pytest.mark.parametrize("soil", ["loose-sand", "gravel"])
def test_every_cuttable_soil_plans_the_cycle_verified_with_its_own_fill(request_, robot, soil):
    out = plan(request_.updated(soil=soil, limit_set="machine", eta=1.0), robot)
    assert out.ok and out.verification.passed, out.message
    cut = request_.updated(soil=soil).soil_cut
    # Both fill the heaped bucket on this stroke: the fill is the capacity at the soil's density.
    assert out.cycle.payload_kg == pytest.approx(cut.capacity_m3 * cut.density_kg_m3(robot), rel=1e-9)
