"""The benchmarks still run against the current code (tiny grids, one run: not a timing).

Each script runs in this process as ``__main__`` (its own process would spend seconds on the imports
this one has already made); what it prints is read back.
"""

import contextlib
import io
import json
import runpy
import sys
from pathlib import Path

import pytest

BENCHMARKS = Path(__file__).resolve().parents[2] / "benchmarks"


def run(script: str, *args: str) -> str:
    path = BENCHMARKS / script
    out = io.StringIO()
    argv = sys.argv
    sys.argv = [str(path), *args]
    try:
        with contextlib.redirect_stdout(out):
            runpy.run_path(str(path), run_name="__main__")
    finally:
        sys.argv = argv
    return out.getvalue()


def test_bench_plan_prints_a_verified_plan_per_eta_and_the_drag_table():
    out = run("bench_plan.py", "--grids", "60", "--runs", "1", "--backends", "banded", "--drag-steps", "4")
    rows = [line.split() for line in out.splitlines() if line.strip().startswith("banded")]
    assert [(row[2], row[3]) for row in rows[:4]] == [("1.00", "mode"), ("0.50", "mode"), ("0.25", "mode"),
                                                       ("0.50", "1.25")]
    assert all(row[5] == "True" and row[10] == "True" for row in rows[:4])  # verified, the loop and tangent
    assert len(rows) == 5 and rows[4][1] == "60" and rows[4][-1] == "True"  # the drag's plans, verified


@pytest.mark.parametrize("extra", [(), ("--kernel-only",)])
def test_bench_backends_prints_its_tables(extra):
    out = run("bench_backends.py", "--grids", "60", "--etas", "0.5", "--runs", "1", "--large", "60", *extra)
    if not extra:
        assert "banded/clarabel" in out and "banded/toppra" in out
    kernel_table = out[out.index("numpy vs the C kernel") :]
    assert "the C kernel is not built" in kernel_table or kernel_table.count(" 60  0.5 jerk") == 2


def test_bench_cycle_prints_a_verified_cycle_cold_warm_and_from_the_last_and_where_the_time_goes():
    out = run("bench_cycle.py", "--grid", "60", "--runs", "1", "--backends", "banded", "--drag-steps", "2")
    rows = [line.split() for line in out.splitlines() if line.strip().startswith("banded")]
    plans, stages = rows[:3], rows[3:]  # grid 60: the legs one by one only
    assert [row[1:3] for row in plans] == [["1-by-1", case] for case in ("cold", "warm", "last")]
    assert all(row[7] == "ok" and row[8] == "True" for row in plans)  # status, verified
    assert all(float(row[9]) > 0 for row in plans)  # the cycle time
    assert [row[1] for row in stages] == ["cold", "warm", "last"] and "outside solver" in out
    assert int(plans[2][-1]) < int(plans[1][-1])  # started from the last plan: fewer solves
    drags = [line.split() for line in out.splitlines() if line.strip().startswith("grid")]
    assert [row[1] for row in drags] == ["60:", "200:"] and all(row[-1] == "True" for row in drags)  # both verified


def test_bench_cycle_plans_the_closed_cycle_with_its_dig_leg_by_leg():
    out = run("bench_cycle.py", "--scenario", "truck-loading", "--grid", "60", "--runs", "1", "--backends", "banded",
              "--drag-steps", "1")
    assert "truck-loading cycle (dig, loaded, dump, return)" in out
    rows = [line.split() for line in out.splitlines() if line.strip().startswith("banded")][:3]
    assert [row[2] for row in rows] == ["cold", "warm", "last"]
    # A column per leg, then the cycle's: the wall time, status, verified, cycle time, t/h, solves.
    assert all(len(row) == 3 + 4 + 6 and row[-5] == "ok" and row[-4] == "True" for row in rows)
    # Tonnes per hour are the dig's fill (the heaped bucket of loam) over the cycle time.
    from _core import robot

    from workbench.task.scenario import load_scenario

    cut = load_scenario("truck-loading").soil_cut
    fill_t = cut.capacity_m3 * cut.density_kg_m3(robot()) / 1000
    assert all(float(row[-2]) == pytest.approx(fill_t * 3600 / float(row[-3]), abs=0.006) for row in rows)
    assert "a drag of waypoint 6 (in the loaded leg)" in out


def test_bench_jerk_methods_prints_both_methods_per_task_and_the_lift_stage_table():
    out = run("bench_jerk_methods.py", "--grids", "60", "--runs", "1", "--seeds", "1")
    rows = [line.split() for line in out.splitlines() if line.split()[:1] in (["lift"], ["lift-to-truck"],
                                                                             ["truck-loading-no-dig"], ["random"])]
    assert [row[0] for row in rows] == ["lift", "lift-to-truck", "truck-loading-no-dig", "random"]
    assert all(row[5] == "True" and row[10] == "True" for row in rows if row[0] != "random")  # both verified
    stages = out[out.index("where a fresh lift plan's time goes"):].splitlines()
    assert [line.split()[0] for line in stages[2:4]] == ["scp", "tangent"]


def run_to_exit(script: str, *args: str) -> tuple[int, str]:
    """``run`` of a script that ends with ``sys.exit``: its exit code and what it printed."""
    path, out, argv = BENCHMARKS / script, io.StringIO(), sys.argv
    sys.argv = [str(path), *args]
    try:
        with contextlib.redirect_stdout(out), pytest.raises(SystemExit) as done:
            runpy.run_path(str(path), run_name="__main__")
    finally:
        sys.argv = argv
    return int(done.value.code or 0), out.getvalue()


def test_plan_fingerprint_finds_its_own_plans_unchanged_and_a_changed_duration(tmp_path):
    """Planned twice, the set's durations and energies agree exactly (the plans are deterministic); a duration
    moved by one part in a million is found, and the script exits 1."""
    first = tmp_path / "first.json"
    assert run_to_exit("plan_fingerprint.py", "--write", str(first))[0] == 0
    code, out = run_to_exit("plan_fingerprint.py", "--against", str(first))
    assert code == 0 and "largest relative change of a duration or energy: 0;" in out, out
    doc = json.loads(first.read_text())
    assert doc["lift"]["status"] == "ok" and sum(v["status"] == "ok" for v in doc.values()) >= 10
    doc["lift"]["time_s"] *= 1 + 1e-6
    moved = tmp_path / "moved.json"
    moved.write_text(json.dumps(doc))
    code, out = run_to_exit("plan_fingerprint.py", "--against", str(moved))
    assert code == 1 and "largest relative change of a duration or energy: 1e-06" in out, out
