"""`workbench plan` as a user runs it: files written, formats, exit codes, bad input."""

import csv
import json
import subprocess
import sys

import numpy as np
import pytest
from _core import robot

from workbench.config import BUILTIN_SCENARIOS
from workbench.kinematics import tip_pose


def run(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "workbench", "plan", *args], capture_output=True, text=True, cwd=cwd, check=False)


@pytest.fixture(scope="module")
def planned(tmp_path_factory):
    d = tmp_path_factory.mktemp("plan")
    proc = run("--grid", "150", "--payload", "53", "--out", str(d / "t.json"), "--csv", str(d / "t.csv"))
    return proc, d


def test_plan_writes_a_trajectory_file_that_checks_out(planned):
    proc, d = planned
    assert proc.returncode == 0, proc.stderr
    assert "verified" in proc.stdout and "duration" in proc.stdout
    doc = json.loads((d / "t.json").read_text())
    assert doc["format"] == "excavator-workbench/trajectory@1"
    assert doc["joint_names"] == ["boom_joint", "arm_joint", "bucket_joint"]
    t, q = np.array(doc["t"]), np.array(doc["q"])
    assert np.allclose(np.diff(t), 1 / doc["sample_rate_hz"]) and doc["sample_rate_hz"] >= 100
    assert abs(t[-1] - doc["duration_s"]) < 1 / doc["sample_rate_hz"] + 1e-9
    for key in ("qd", "qdd", "qddd", "tau"):
        assert np.array(doc[key]).shape == q.shape
    for key in ("time_s", "energy", "peak_velocity", "peak_acceleration", "peak_jerk", "peak_effort"):
        assert key in doc["metrics"]
    for key in ("backend", "status", "iterations", "scp_iterations", "plan_time_s"):
        assert key in doc["solver"]
    assert doc["payload_kg"] == 53 and doc["request"]["payload_kg"] == 53 and doc["grid"] == 150
    # Independent re-check from the file alone: velocities by finite differences, path by forward kinematics.
    qd = np.gradient(q, t, axis=0)
    assert (np.abs(qd).max(0) <= np.array(doc["limits"]["velocity"]) * 1.002).all()
    np.testing.assert_allclose(np.array(doc["qd"])[2:-2], qd[2:-2], atol=2e-3)
    start, end = tip_pose(robot(), q[[0, -1]])
    wps = np.array(doc["request"]["waypoints"])
    np.testing.assert_allclose(start, wps[0], atol=1e-6)
    np.testing.assert_allclose(end, wps[-1], atol=1e-6)


def test_csv_has_the_same_samples(planned):
    _, d = planned
    doc = json.loads((d / "t.json").read_text())
    rows = list(csv.reader((d / "t.csv").read_text().splitlines()))
    header = rows[0]
    assert header[0] == "t" and header[1:4] == [f"q_{j}" for j in doc["joint_names"]]
    assert header[-1] == "tau_bucket_joint" and len(header) == 1 + 5 * 3
    table = np.array(rows[1:], float)
    np.testing.assert_allclose(table[:, 0], doc["t"])
    np.testing.assert_allclose(table[:, 1:4], doc["q"])
    np.testing.assert_allclose(table[:, -3:], doc["tau"])


def test_trajectory_file_can_be_replanned(planned, tmp_path):
    _, d = planned
    proc = run("--scenario", str(d / "t.json"), "--grid", "120", "--out", str(tmp_path / "again.json"))
    assert proc.returncode == 0, proc.stderr
    again = json.loads((tmp_path / "again.json").read_text())
    assert again["payload_kg"] == 53 and again["grid"] == 120


def write(tmp_path, data, name="s.json"):
    p = tmp_path / name
    p.write_text(data if isinstance(data, str) else json.dumps(data))
    return str(p)


LIFT = BUILTIN_SCENARIOS["lift"]["waypoints"]


@pytest.mark.parametrize(
    "scenario, extra, words",
    [
        ({"waypoints": [LIFT[0], [3.5, 0.0, 0.0]]}, [], "waypoint 2"),
        ('{"waypoints": [[1, 2, 3], }', [], "not valid JSON"),
        ({"waypoints": LIFT, "payload_kg": "heavy"}, [], "payload_kg"),
        ({"waypoints": LIFT, "jerk": 1}, [], "'jerk' must be bool"),
        ({"waypoints": LIFT, "speed": 2}, [], "unknown key"),
        ({"waypoints": [[1.0, 2.0]]}, [], "waypoints[0]"),
        ({"waypoints": LIFT, "limits": {"velocity": {"stick_joint": 1.0}}}, [], "stick_joint"),
        ({"waypoints": LIFT}, ["--eta", "1.5"], "eta"),
        ({"waypoints": LIFT}, ["--payload", "-3"], "payload_kg"),
        ({"waypoints": LIFT}, ["--eta", "0", "--gravity", "compensated"], "ill-posed"),
        ({"waypoints": LIFT}, ["--payload", "5000"], "too heavy"),
    ],
)
def test_bad_input_exits_2_names_the_problem_and_writes_nothing(tmp_path, scenario, extra, words):
    out = tmp_path / "out.json"
    proc = run("--scenario", write(tmp_path, scenario), "--grid", "100", "--out", str(out), *extra)
    assert proc.returncode == 2, (proc.stdout, proc.stderr)
    assert words in proc.stderr
    assert not out.exists()


def test_missing_scenario_file_exits_2(tmp_path):
    proc = run("--scenario", str(tmp_path / "nope.json"), "--out", str(tmp_path / "o.json"))
    assert proc.returncode == 2 and "nope.json" in proc.stderr
    assert not (tmp_path / "o.json").exists()
