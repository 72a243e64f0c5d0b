"""The sweep's table obeys what theory says, and the markdown/plot are written."""

import csv
import io
import math
import re

import pytest
from _core import lift, run_cli

from workbench.studies import sweep, sweep_report


@pytest.fixture(scope="module")
def torque_bound_rows():
    # Compensated gravity with the boom's dynamic torque limit lowered so torque binds.
    base = lift().updated(grid=120, gravity="compensated", limits={"effort": {"boom_joint": 30.0}})
    return sweep.run_sweep(base, [0.0, 53.0, 79.0], [0.1, 0.5, 1.0], workers=1)


def optimal(rows, payload):
    return sorted((r for r in rows if r["method"] == "optimal" and r["payload_kg"] == payload), key=lambda r: r["eta"])


def test_time_falls_and_energy_rises_with_eta(torque_bound_rows):
    for payload in (0.0, 53.0, 79.0):
        rows = optimal(torque_bound_rows, payload)
        assert all(r["verified"] for r in rows), [r["message"] for r in rows]
        for lo, hi in zip(rows, rows[1:]):  # η₁ ascending
            assert hi["time_s"] <= lo["time_s"] * (1 + 1e-3), (payload, lo, hi)
            assert hi["energy"] >= lo["energy"] * (1 - 1e-3), (payload, lo, hi)


def test_heavier_payload_takes_longer_when_torque_binds(torque_bound_rows):
    for eta in (0.1, 0.5, 1.0):
        times = [next(r for r in optimal(torque_bound_rows, p) if r["eta"] == eta)["time_s"] for p in (0.0, 53.0, 79.0)]
        assert times[0] <= times[1] * (1 + 1e-3) and times[1] <= times[2] * (1 + 1e-3), (eta, times)
        assert times[2] > times[0]


def test_optimal_plans_beat_the_manual_operator_at_eta_1(torque_bound_rows):
    for payload in (0.0, 53.0, 79.0):
        manual = next(r for r in torque_bound_rows if r["method"] == "manual" and r["payload_kg"] == payload)
        best = next(r for r in optimal(torque_bound_rows, payload) if r["eta"] == 1.0)
        assert manual["verified"] and best["time_s"] <= manual["time_s"]


def test_jerk_free_is_faster_and_exceeds_the_jerk_limit(torque_bound_rows):
    for payload in (0.0, 79.0):
        free = next(r for r in torque_bound_rows if r["method"] == "jerk-free" and r["payload_kg"] == payload
                    and r["eta"] == 0.5)
        opt = next(r for r in optimal(torque_bound_rows, payload) if r["eta"] == 0.5)
        assert free["time_s"] < opt["time_s"] and free["peak_jerk_ratio"] > 1 >= opt["peak_jerk_ratio"] - 1e-3


def test_sweep_command_writes_table_csv_and_plot_and_calls_flat_tradeoffs_flat(tmp_path):
    code, _, stderr = run_cli("sweep", "--payloads", "53", "--etas", "0,1", "--grid", "100", "--gravity",
                              "compensated", "--workers", "1", "--out", str(tmp_path))
    assert code == 0, stderr
    assert re.search(r"plans .*━.* (\d+)/\1 ", stderr), stderr  # rich's bar, ending at every job done
    rows = list(csv.DictReader((tmp_path / "sweep.csv").open()))
    assert {"payload_kg", "eta", "time_s", "energy", "peak_jerk_ratio", "verified", "plan_time_s", "method"} <= set(rows[0])
    assert {r["method"] for r in rows} == {"optimal", "one-pass", "jerk-free", "manual"}
    refused = [r for r in rows if r["method"] == "optimal" and float(r["eta"]) == 0.0]
    assert refused[0]["status"] == "invalid input" and "ill-posed" in refused[0]["message"]
    md = (tmp_path / "sweep.md").read_text()
    assert "| 53 kg | time-optimal | 1 |" in md and "12.532" in md  # the paper's figure beside ours
    assert "refused" in md
    assert (tmp_path / "tradeoff.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_flat_tradeoff_is_reported():
    rows = [{"method": "optimal", "payload_kg": 70.0, "eta": e, "time_s": 9.0, "energy": 2.0, "verified": True,
             "status": "ok", "message": ""} for e in (0.0, 1.0)]
    assert "flat" in sweep_report.table4_markdown(rows, [70.0], [0.0, 1.0], "included")
    rows[0]["time_s"] = 11.0
    assert "flat" not in sweep_report.table4_markdown(rows, [70.0], [0.0, 1.0], "included")


# --- loading cycles ------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def cycle_rows():
    from workbench.task.scenario import load_scenario

    base = load_scenario("truck-loading-no-dig").updated(grid=60)
    return sweep.run_sweep(base, [0.0, 70.0], [0.25, 1.0], workers=1)


def test_a_cycle_sweep_reports_the_cycle_per_eta_and_payload(cycle_rows):
    optimal_rows = [r for r in cycle_rows if r["method"] == "optimal"]
    assert len(optimal_rows) == 4 and all(r["verified"] and r["cycle"] for r in optimal_rows), optimal_rows
    for r in optimal_rows:
        legs = r["loaded_s"] + r["dump_s"] + r["return_s"]
        assert r["cycle_time_s"] == pytest.approx(legs, rel=1e-12) == pytest.approx(r["time_s"], rel=1e-12)
        assert r["tonnes_per_hour"] == pytest.approx(r["payload_kg"] * 3.6 / r["cycle_time_s"], rel=1e-12)
        if r["payload_kg"] > 0:
            assert r["energy_per_tonne"] == pytest.approx(r["energy"] / (r["payload_kg"] / 1000), rel=1e-12)
        else:
            assert math.isnan(r["energy_per_tonne"])  # nothing loaded: no energy per tonne
    for payload in (0.0, 70.0):
        rows = optimal(cycle_rows, payload)  # η₁ ascending: the cycle shortens, its energy rises
        assert rows[1]["cycle_time_s"] <= rows[0]["cycle_time_s"] and rows[1]["energy"] >= rows[0]["energy"]
    # The binding limits are named from the four-joint machine's joints.
    assert any("swing_joint" in r["binding"] or "bucket_joint" in r["binding"] for r in optimal_rows)


def test_the_manual_cycle_drives_each_leg_and_returns_empty(cycle_rows):
    import numpy as np

    from workbench.model.robot import load_robot, machine_of
    from workbench.planner.cycle import cycle_legs
    from workbench.studies.baselines import manual_operation
    from workbench.task.path import joint_path
    from workbench.task.scenario import load_scenario

    manual = {r["payload_kg"]: r for r in cycle_rows if r["method"] == "manual"}
    assert set(manual) == {0.0, 70.0} and all(r["verified"] and r["cycle"] for r in manual.values())
    machine = machine_of(load_robot())
    legs = cycle_legs(load_scenario("truck-loading-no-dig").validate(machine.joint_names))
    times = [manual_operation(joint_path(machine, np.array(leg.waypoints)), leg.joint_limits(
        machine.limits, machine.joint_names)).duration for leg in legs]  # each leg on its own
    for r in manual.values():
        assert (r["loaded_s"], r["dump_s"], r["return_s"]) == pytest.approx(times, rel=1e-12)
        assert r["cycle_time_s"] == pytest.approx(sum(times), rel=1e-12) == pytest.approx(r["time_s"], rel=1e-12)
    assert manual[70.0]["energy"] > manual[0.0]["energy"]  # the load costs on the loaded leg and the dump
    assert manual[70.0]["tonnes_per_hour"] == pytest.approx(70 * 3.6 / manual[70.0]["cycle_time_s"], rel=1e-12)
    best = next(r for r in optimal(cycle_rows, 70.0) if r["eta"] == 1.0)
    assert best["cycle_time_s"] < manual[70.0]["cycle_time_s"]  # the planned cycle beats the operator's


def test_a_cycle_sweeps_markdown_and_plot_are_the_cycles(cycle_rows, tmp_path):
    md = sweep_report.table4_markdown(cycle_rows, [0.0, 70.0], [0.25, 1.0], "included")
    assert md.startswith("# Loading-cycle trade-off") and "12.532" not in md  # not the paper's lift
    assert "| 70 kg | time-optimal | 1 |" in md and "| 70 kg | manual operation | — |" in md
    r = next(r for r in optimal(cycle_rows, 70.0) if r["eta"] == 1.0)
    assert f"| {r['cycle_time_s']:.3f} | {r['loaded_s']:.3f} |" in md and f"| {r['tonnes_per_hour']:.2f} |" in md
    path = tmp_path / "sweep.csv"
    sweep_report.write_csv(cycle_rows, path)
    written = list(csv.DictReader(path.open()))
    assert set(sweep.CYCLE_COLUMNS) <= set(written[0]) and float(written[1]["cycle_time_s"]) > 0
    sweep_report.tradeoff_png(cycle_rows, [0.0, 70.0], tmp_path / "tradeoff.png")
    assert (tmp_path / "tradeoff.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_single_paths_rows_have_no_cycle_columns():
    from workbench.model.robot import load_robot

    row = sweep.manual_row(lift(), load_robot())
    assert not set(sweep.CYCLE_COLUMNS) & set(row) and row["verified"]


def test_sweep_command_on_the_truck_loading_cycle_in_two_processes_plans_what_one_plans(tmp_path):
    from workbench.task.scenario import load_scenario

    code, stdout, stderr = run_cli("sweep", "--scenario", "truck-loading-no-dig", "--payloads", "70", "--etas", "1",
                                   "--grid", "60", "--workers", "2", "--out", str(tmp_path))
    assert code == 0, stderr
    rows = {r["method"]: r for r in csv.DictReader((tmp_path / "sweep.csv").open())}
    assert set(rows) == {"optimal", "one-pass", "jerk-free", "manual"}
    assert rows["optimal"]["verified"] == "True" and float(rows["optimal"]["tonnes_per_hour"]) > 0
    assert float(rows["manual"]["cycle_time_s"]) > float(rows["optimal"]["cycle_time_s"])
    assert "Loading-cycle trade-off" in stdout
    here = sweep.run_sweep(load_scenario("truck-loading-no-dig").updated(grid=60), [70.0], [1.0], workers=1,
                           progress=io.StringIO())
    assert [r["method"] for r in here] == [r["method"] for r in csv.DictReader((tmp_path / "sweep.csv").open())]
    for row in here:  # the same plans (the CSV's numbers as written), whichever process made them
        written = rows[row["method"]]
        for key in ("time_s", "energy", "cycle_time_s", "tonnes_per_hour"):
            assert float(written[key]) == pytest.approx(row[key], rel=1e-9, nan_ok=True), (row["method"], key)
