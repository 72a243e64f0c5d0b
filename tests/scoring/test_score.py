"""``workbench score``: a recorded run against the optimum on its own path.

The runs are the planner's own verified cycle (``truck-loading-no-dig``, the machine's limits, grid 200)
written by ``workbench plan --csv/--out/--bag`` and then changed the way an operator's run differs
from it: slowed uniformly, held still for a while, jabbed, sampled with encoder noise. What each
change must do to the score is known from the change alone (a copy slowed ×1.2 has lost 20 %).
"""

from __future__ import annotations

import csv
import io
import json
import re

import numpy as np
import pytest
from _core import robot, run_cli

from workbench.model.robot import MACHINE_JOINT_NAMES, machine_of
from workbench.scoring import recording as recording_module
from workbench.scoring.comparison import PENALTY, SCORE_FORMAT, bucket_length, score_run
from workbench.scoring.recording import checked
from workbench.scoring.run_motion import smoothed
from workbench.task.scenario import load_scenario, parse_scenario

GRID = 200
SCENARIO = ("--scenario", "truck-loading-no-dig", "--limits", "machine", "--grid", str(GRID))
LEG_TICKS = 3 * 0.01 + 1e-9
"""How much longer a cycle's joined samples can run than its legs' durations (s): a 100 Hz tick per leg."""
VIOLATION_KINDS = {"velocity", "acceleration", "jerk", "effort", "pressure", "pump_flow", "pump_power", "clearance"}


@pytest.fixture(scope="module")
def planned(tmp_path_factory):
    """The cycle's optimum as ``plan`` writes it: (folder, trajectory document, t (K,), q (K, 4))."""
    d = tmp_path_factory.mktemp("score")
    code, out, err = run_cli("plan", *SCENARIO, "--eta", "1", "--out", d / "plan.json", "--csv", d / "plan.csv",
                             "--bag", d / "bag")
    assert code == 0, err
    doc = json.loads((d / "plan.json").read_text())
    assert doc["metrics"]["verified"] and doc["joint_names"] == list(MACHINE_JOINT_NAMES)
    return d, doc, np.array(doc["t"]), np.array(doc["q"])


def request():
    return load_scenario("truck-loading-no-dig").updated(eta=1.0, grid=GRID, limit_set="machine").validate()


def score(t, q, phases=None):
    """The report of a run of the machine's four joints, scored in-process (no scenario optimum)."""
    arm = robot()
    rec = checked(t, {n: q[:, j] for j, n in enumerate(MACHINE_JOINT_NAMES)}, phases, "csv", machine_of(arm))
    return score_run(rec, request(), arm, with_scenario=False).document()


def write_csv(path, t, q, extra=None):
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        names = [f"q_{n}" for n in MACHINE_JOINT_NAMES]
        w.writerow(["t", *names, *(extra or {})])
        for k in range(len(t)):
            w.writerow([repr(float(t[k])), *(repr(float(v)) for v in q[k]), *(col[k] for col in (extra or {}).values())])


def held(t, q, at, hold, ramp):
    """The run with its clock slowed smoothly to a stop at ``at`` (a raised-cosine ramp of ``ramp`` s), held
    still ``hold`` s and sped up again: the same path, ``hold + ramp`` s later, sampled at the same rate."""
    h = t[1] - t[0]
    fine = h / 4
    tn = np.arange(0.0, t[-1] + hold + ramp + h, fine)
    w = np.zeros_like(tn)
    up = (tn >= at) & (tn < at + ramp)
    w[up] = (1 - np.cos(np.pi * (tn[up] - at) / ramp)) / 2
    w[(tn >= at + ramp) & (tn < at + ramp + hold)] = 1.0
    down = (tn >= at + ramp + hold) & (tn < at + 2 * ramp + hold)
    w[down] = (1 + np.cos(np.pi * (tn[down] - at - ramp - hold) / ramp)) / 2
    clock = np.concatenate([[0.0], np.cumsum((1 - w[:-1]) * fine)])
    keep = clock <= t[-1] + 1e-12
    tn, clock = tn[keep][::4], clock[keep][::4]
    return tn, np.column_stack([np.interp(clock, t, q[:, j]) for j in range(q.shape[1])])


def phase(doc, name):
    return next(p for p in doc["phases"] if p["name"] == name)


# ---------------------------------------------------------------------------------------------
# Against itself and slowed copies


def test_the_optimum_scored_against_itself_loses_at_most_half_a_percent(planned, tmp_path):
    d, plan_doc, t, _ = planned
    code, out, err = run_cli("score", d / "plan.csv", *SCENARIO, "--out", tmp_path / "r.json")
    assert code == 0, err
    doc = json.loads((tmp_path / "r.json").read_text())
    assert doc["format"] == SCORE_FORMAT
    # Each leg's samples run to the first tick at or after its end: up to one sample more per leg.
    assert doc["operator_time_s"] == pytest.approx(plan_doc["duration_s"], abs=LEG_TICKS)
    assert abs(doc["time_lost_s"]) <= 0.005 * doc["optimal_time_s"]
    assert doc["violations"] == [] and doc["score"] >= 99.5
    assert doc["path_error_mm"] < 1.0
    # The same motion smoothed the same way: the run's RMS jerk is the optimum's.
    assert doc["rms_jerk"]["run"] == pytest.approx(doc["rms_jerk"]["optimum"], rel=0.03)
    # The legs found from the motion alone are the plan's own.
    legs = plan_doc["cycle"]["legs"]
    assert [p["name"] for p in doc["phases"]] == [leg["name"] for leg in legs] == ["loaded", "dump", "return"]
    for p, leg in zip(doc["phases"], legs):
        assert p["found_by"] == "rests"
        assert p["start_s"] == pytest.approx(leg["start_s"], abs=0.03)
        assert p["operator_time_s"] == pytest.approx(leg["duration_s"], abs=0.05)
        assert p["optimal_time_s"] == pytest.approx(leg["duration_s"], rel=0.01)
    # The optimum on the scenario's own waypoints is the plan itself: the path chosen cost nothing.
    assert doc["scenario_optimum"]["time_s"] == pytest.approx(plan_doc["duration_s"], rel=1e-6)
    assert abs(doc["scenario_optimum"]["path_choice_cost_s"]) <= 0.005 * plan_doc["duration_s"]
    assert re.search(r"path chosen cost [+-]\d+\.\d\d s", out) and not re.search(r"-0\.0+\b", out)


@pytest.mark.parametrize("factor", [1.2, 1.5])
def test_a_uniformly_slowed_copy_loses_its_slowing(planned, factor):
    _, plan_doc, t, q = planned
    doc = score(factor * t, q)
    assert doc["time_lost_fraction"] == pytest.approx(factor - 1, abs=0.01)
    assert doc["violations"] == []
    for p, leg in zip(doc["phases"], plan_doc["cycle"]["legs"]):
        assert p["time_lost_s"] == pytest.approx((factor - 1) * leg["duration_s"], abs=0.03 + 0.01 * leg["duration_s"])
    assert doc["score"] == pytest.approx(100 / factor, abs=0.6)


def test_a_hold_inside_a_phase_is_charged_to_that_phase(planned):
    _, plan_doc, t, q = planned
    base = score(t, q)
    loaded = plan_doc["cycle"]["legs"][0]["duration_s"]
    hold, ramp = 1.0, 0.5
    th, qh = held(t, q, 0.4 * loaded, hold, ramp)
    doc = score(th, qh)
    assert doc["operator_time_s"] == pytest.approx(base["operator_time_s"] + hold + ramp, abs=0.02)
    assert [p["name"] for p in doc["phases"]] == ["loaded", "dump", "return"]
    extra = {p["name"]: p["time_lost_s"] - q0["time_lost_s"] for p, q0 in zip(doc["phases"], base["phases"])}
    assert extra["loaded"] == pytest.approx(hold + ramp, abs=0.05)
    assert abs(extra["dump"]) < 0.05 and abs(extra["return"]) < 0.05


# ---------------------------------------------------------------------------------------------
# Findings: a jab is one, encoder noise is none


@pytest.mark.parametrize("joint", ["arm_joint", "bucket_joint"])
def test_a_jab_of_one_joint_is_flagged_at_its_time_and_joint(planned, joint):
    _, _, t, q = planned
    t = 1.2 * t  # a run within every limit, so that only the jab can break one
    j = MACHINE_JOINT_NAMES.index(joint)
    start, width, height = 3.0, 0.3, 0.05
    inside = (t >= start) & (t <= start + width)
    jabbed = q.copy()
    jabbed[inside, j] += height * (1 - np.cos(2 * np.pi * (t[inside] - start) / width)) / 2
    assert score(t, q)["violations"] == []
    found = score(t, jabbed)["violations"]
    assert any(v["joint"] == joint for v in found), found
    for v in found:
        assert abs(v["t_s"] - (start + width / 2)) <= 0.3, v
        assert v["joint"] in (joint, "pump") or v["kind"] == "pressure", v


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_encoder_noise_at_50_hz_raises_nothing(planned, seed):
    _, plan_doc, t, q = planned
    rng = np.random.default_rng(seed)
    t50, q50 = t[::2], q[::2]  # the plan's 100 Hz taken at 50 Hz
    noisy = q50 + rng.normal(0.0, 5e-5, q50.shape)
    doc = score(t50, noisy)
    assert doc["violations"] == []
    clean = score(t50, q50)
    assert doc["optimal_time_s"] == pytest.approx(clean["optimal_time_s"], rel=0.01)
    for p, c in zip(doc["phases"], clean["phases"]):
        assert p["name"] == c["name"] and p["start_s"] == pytest.approx(c["start_s"], abs=0.05)


def test_the_smoothed_derivatives_match_a_known_motion():
    """Savitzky–Golay derivatives against the analytic ones of a slow sinusoid at 50 Hz (inside the ends)."""
    t = np.arange(0, 10, 0.02)
    w = np.array([0.7, 1.3])
    q = 0.3 * np.sin(np.outer(t, w))
    qs, qd, qdd, qddd = smoothed(t, q, 50.0)
    inner = slice(25, -25)
    for got, order in ((qs, 0), (qd, 1), (qdd, 2), (qddd, 3)):
        exact = 0.3 * w**order * np.sin(np.outer(t, w) + order * np.pi / 2)
        scale = 0.3 * w**order
        assert (np.abs(got[inner] - exact[inner]) <= 0.02 * scale).all(), order


# ---------------------------------------------------------------------------------------------
# Readers: trajectory file, phase column, ROS 2 bag


def test_a_trajectory_file_is_scored_with_its_legs_as_phases(planned, tmp_path):
    d, plan_doc, _, _ = planned
    code, _, err = run_cli("score", d / "plan.json", *SCENARIO, "--out", tmp_path / "r.json")
    assert code == 0, err
    doc = json.loads((tmp_path / "r.json").read_text())
    assert [p["found_by"] for p in doc["phases"]] == ["phase column"] * 3
    for p, leg in zip(doc["phases"], plan_doc["cycle"]["legs"]):
        assert p["start_s"] == pytest.approx(leg["start_s"], abs=0.011)
    assert abs(doc["time_lost_s"]) <= 0.005 * doc["optimal_time_s"]


def test_a_phase_column_decides_the_phases(planned):
    _, _, t, q = planned
    # Named by hand: the first third loaded, the rest return (no dump), wherever the machine rests.
    names = tuple("loaded" if k < len(t) // 3 else "return" for k in range(len(t)))
    doc = score(t, q, list(names))
    assert [p["name"] for p in doc["phases"]] == ["loaded", "return"]
    assert doc["phases"][1]["start_s"] == pytest.approx(t[len(t) // 3])
    assert doc["phases"][1]["payload_kg"] == 0.0 and doc["phases"][0]["payload_kg"] == 70.0


@pytest.mark.parametrize("which", ["directory", "mcap"])
def test_plan_bag_then_score_gives_the_plans_own_time(planned, tmp_path, which):
    d, plan_doc, _, _ = planned
    target = d / "bag" if which == "directory" else d / "bag" / "bag.mcap"
    code, _, err = run_cli("score", target, *SCENARIO, "--out", tmp_path / "r.json")
    assert code == 0, err
    doc = json.loads((tmp_path / "r.json").read_text())
    assert doc["recording"]["source"] == "bag"
    assert doc["operator_time_s"] == pytest.approx(plan_doc["t"][-1], abs=1e-9)
    assert doc["operator_time_s"] == pytest.approx(plan_doc["duration_s"], abs=LEG_TICKS)
    assert abs(doc["time_lost_s"]) <= 0.005 * doc["optimal_time_s"]


def test_jittered_time_stamps_score_as_the_even_ones(planned):
    _, _, t, q = planned
    rng = np.random.default_rng(3)
    slow = 1.2 * t
    jittered = slow + rng.uniform(-0.002, 0.002, len(t))
    jittered[[0, -1]] = slow[[0, -1]]
    a, b = score(slow, q), score(jittered, q)
    assert b["operator_time_s"] == pytest.approx(a["operator_time_s"], abs=1e-9)
    assert b["optimal_time_s"] == pytest.approx(a["optimal_time_s"], rel=0.005)
    assert b["violations"] == []


def test_the_arm_alone_is_one_phase(tmp_path):
    code, _, err = run_cli("plan", "--scenario", "lift", "--eta", "1", "--grid", GRID, "--csv", tmp_path / "lift.csv")
    assert code == 0, err
    code, _, err = run_cli("score", tmp_path / "lift.csv", "--scenario", "lift", "--grid", GRID,
                           "--out", tmp_path / "r.json")
    assert code == 0, err
    doc = json.loads((tmp_path / "r.json").read_text())
    assert [p["name"] for p in doc["phases"]] == ["path"]
    assert doc["rms_jerk"]["joint_names"] == ["boom_joint", "arm_joint", "bucket_joint"]
    assert abs(doc["time_lost_s"]) <= 0.005 * doc["optimal_time_s"]
    assert doc["tonnes_per_hour"] is None  # one lift is no loading cycle


# ---------------------------------------------------------------------------------------------
# The report and its outputs


def test_the_report_round_trips_and_adds_up(planned, tmp_path):
    d, _, t, q = planned
    write_csv(tmp_path / "slow.csv", 1.3 * t, q)
    out = {"--out": tmp_path / "r.json", "--md": tmp_path / "r.md", "--png": tmp_path / "r.png"}
    code, text, err = run_cli("score", tmp_path / "slow.csv", *SCENARIO, *(x for kv in out.items() for x in kv))
    assert code == 0, err
    raw = (tmp_path / "r.json").read_text()
    doc = json.loads(raw)
    assert json.loads(json.dumps(doc)) == doc and "NaN" not in raw and "Infinity" not in raw
    phases = doc["phases"]
    assert sum(p["operator_time_s"] for p in phases) == pytest.approx(doc["operator_time_s"])
    assert sum(p["optimal_time_s"] for p in phases) == pytest.approx(doc["optimal_time_s"])
    assert doc["time_lost_s"] == pytest.approx(doc["operator_time_s"] - doc["optimal_time_s"])
    for p in phases:
        assert p["time_lost_s"] == pytest.approx(p["operator_time_s"] - p["optimal_time_s"])
        assert set(p["energies"]) == {"run", "optimum"}
    for key in ("effort", "torque", "hydraulic_j"):
        total = sum(p["energies"]["run"][key] for p in phases)
        assert doc["energies"]["run"][key] == pytest.approx(total)
        assert doc["energy_per_tonne"]["run"][key] == pytest.approx(total / 0.07)
    assert doc["tonnes_per_hour"]["run"] == pytest.approx(0.07 * 3600 / doc["operator_time_s"])
    broken = len({(v["kind"], v["joint"]) for v in doc["violations"]})
    expected = np.clip(100 * doc["optimal_time_s"] / doc["operator_time_s"] - PENALTY * broken, 0, 100)
    assert doc["score"] == pytest.approx(expected)
    assert {v["kind"] for v in doc["violations"]} <= VIOLATION_KINDS
    assert len(doc["rms_jerk"]["run"]) == len(doc["rms_jerk"]["optimum"]) == 4
    # Slowed ×1.3, every jerk is 1.3³ times less; smoothed, the slower run's less so.
    ratio = np.array(doc["rms_jerk"]["optimum"]) / np.array(doc["rms_jerk"]["run"])
    assert (ratio > 1.3).all() and (ratio < 1.3**3 * 1.02).all()
    assert doc["least_clearance_m"] is not None and doc["least_clearance_m"] > 0
    # The request in the report plans again as the one used.
    assert parse_scenario(json.dumps(doc["request"])) == request()
    page = (tmp_path / "r.md").read_text()
    assert f"{doc['score']:.1f}" in page and all(f"| {p['name']} |" in page for p in phases)


def test_the_png_is_a_png_of_the_stated_size(planned, tmp_path):
    import matplotlib.image

    from workbench.scoring.report import PNG_SIZE_PX

    d, _, _, _ = planned
    code, _, err = run_cli("score", d / "plan.csv", *SCENARIO, "--png", tmp_path / "r.png")
    assert code == 0, err
    image = matplotlib.image.imread(tmp_path / "r.png")
    assert image.shape[:2] == (PNG_SIZE_PX[1], PNG_SIZE_PX[0])
    assert image[..., :3].std() > 0.05  # drawn on, not blank
    assert not (tmp_path / "r.png.part").exists()


# ---------------------------------------------------------------------------------------------
# Bad recordings: refused by name, exit 2, nothing written


def rows_of(path):
    with open(path, newline="") as f:
        return list(csv.reader(f))


def write_rows(path, rows):
    with open(path, "w", newline="") as f:
        csv.writer(f).writerows(rows)


def _swap_rows(rows):
    rows[41], rows[42] = rows[42], rows[41]  # data rows 40 and 41
    return rows


def _set(row, column, value):
    def change(rows):
        rows[row + 1][rows[0].index(column)] = value
        return rows
    return change


def _drop_column(column):
    def change(rows):
        i = rows[0].index(column)
        return [r[:i] + r[i + 1:] for r in rows]
    return change


def _add_column(column):
    return lambda rows: [rows[0] + [column]] + [r + ["0.1"] for r in rows[1:]]


def _every(n):
    return lambda rows: [rows[0]] + rows[1::n]


def _scale_time(f):
    def change(rows):
        return [rows[0]] + [[repr(float(r[0]) * f)] + r[1:] for r in rows[1:]]
    return change


BAD = {
    "time not increasing": (_swap_rows, ["column t, row 41", "strictly increase"]),
    "NaN": (_set(30, "q_arm_joint", "nan"), ["column q_arm_joint, row 30", "not a finite number"]),
    "infinite": (_set(31, "q_boom_joint", "inf"), ["column q_boom_joint, row 31", "not a finite number"]),
    "not a number": (_set(32, "q_boom_joint", "fast"), ["column 'q_boom_joint', row 32", "expected a number"]),
    "joint missing": (_drop_column("q_arm_joint"), ["joint arm_joint missing", "q_arm_joint"]),
    "joint unknown": (_add_column("q_stick_joint"), ["unknown joint 'stick_joint'", "q_stick_joint"]),
    "rate below 20 Hz": (_every(6), ["Hz on average", "below the 20 Hz"]),
    "gap over 0.5 s": (lambda rows: rows[:200] + rows[260:], ["column t, row 199", "gap over 0.5 s"]),
    "shorter than 1 s": (lambda rows: rows[:60], ["shorter than the 1 s"]),
    "longer than an hour": (_scale_time(260.0), ["longer than the 3600 s"]),
    "outside its range": (_set(10, "q_arm_joint", "0.2"), ["column q_arm_joint, row 10", "outside its range"]),
}


@pytest.mark.parametrize("name", list(BAD))
def test_a_bad_recording_is_refused_by_name_and_nothing_written(planned, tmp_path, name):
    d, _, _, _ = planned
    change, words = BAD[name]
    write_rows(tmp_path / "bad.csv", change(rows_of(d / "plan.csv")))
    outputs = [tmp_path / "r.json", tmp_path / "r.md", tmp_path / "r.png"]
    code, _, err = run_cli("score", tmp_path / "bad.csv", *SCENARIO, "--out", outputs[0], "--md", outputs[1],
                           "--png", outputs[2])
    assert code == 2, err
    assert "Traceback" not in err and "bad.csv" in err
    for w in words:
        assert w in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.csv"]


def test_a_file_over_the_size_limit_is_refused_before_it_is_read(planned, tmp_path, monkeypatch):
    d, _, _, _ = planned
    size = (d / "plan.csv").stat().st_size
    monkeypatch.setattr(recording_module, "MAX_RECORDING_BYTES", size - 1)
    code, _, err = run_cli("score", d / "plan.csv", *SCENARIO, "--out", tmp_path / "r.json")
    assert code == 2 and f"{size} bytes, larger than the {size - 1}" in err, err
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("text, words", [
    ('{"format": "excavator-workbench/trajectory@1", "joint_names": ["boom_joint", "arm_joint", "bucket_joint"], '
     '"t": [0, NaN], "q": [[0, -1, 0], [0, -1, 0]]}', ["NaN in the JSON"]),
    ('{"format": "something/else@1"}', ["format 'something/else@1'"]),
    ('{"format": "excavator-workbench/trajectory@1", "joint_names": ["boom_joint"], "t": [0, 1], "q": [[0, 1]]}',
     ["q has shape (1, 2), expected (2, 1)"]),
])
def test_a_bad_trajectory_file_is_refused_by_name(tmp_path, text, words):
    (tmp_path / "bad.json").write_text(text)
    code, _, err = run_cli("score", tmp_path / "bad.json", "--out", tmp_path / "r.json")
    assert code == 2, err
    for w in words:
        assert w in err, err
    assert not (tmp_path / "r.json").exists()


def test_an_output_over_the_recording_is_refused(planned, tmp_path):
    d, _, t, q = planned
    write_csv(tmp_path / "run.csv", t, q)
    before = (tmp_path / "run.csv").read_bytes()
    code, _, err = run_cli("score", tmp_path / "run.csv", *SCENARIO, "--md", tmp_path / "run.csv")
    assert code == 2 and "--md" in err and "is the input" in err, err
    assert (tmp_path / "run.csv").read_bytes() == before
    code, _, err = run_cli("score", d / "bag", *SCENARIO, "--out", d / "bag" / "r.json")
    assert code == 2 and "--out" in err and "is the input" in err, err
    assert not (d / "bag" / "r.json").exists()


def test_a_bag_without_joint_states_is_refused(tmp_path):
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    with Writer(tmp_path / "bag", version=8, storage_plugin=StoragePlugin.MCAP) as writer:
        conn = writer.add_connection("/chatter", "std_msgs/msg/String", typestore=store)
        msg = store.types["std_msgs/msg/String"](data="hello")
        writer.write(conn, 1, bytes(store.serialize_cdr(msg, "std_msgs/msg/String")))
    code, _, err = run_cli("score", tmp_path / "bag", "--out", tmp_path / "r.json")
    assert code == 2 and "no /joint_states topic" in err and "/chatter" in err, err


@pytest.mark.parametrize("labels, words", [
    (["loaded", "dump", "loaded"], ["'loaded' again"]),
    (["return", "loaded", "loaded"], ["'loaded' after 'return'"]),
    (["loaded", "dig", "dig"], ["'dig' after 'loaded'", "dig → loaded → dump → return"]),
    (["loaded", "haul", "haul"], ["'haul' is not one of dig, loaded, dump, return"]),
])
def test_a_bad_phase_column_is_refused_by_row(planned, labels, words):
    _, _, t, q = planned
    k = len(t)
    names = [labels[min(3 * i // k, 2)] for i in range(k)]
    with pytest.raises(recording_module.RequestError) as exc:
        checked(t, {n: q[:, j] for j, n in enumerate(MACHINE_JOINT_NAMES)}, names, "csv", machine_of(robot()))
    for w in words:
        assert w in str(exc.value)
    assert "column phase, row" in str(exc.value)


# ---------------------------------------------------------------------------------------------
# Cross-checks of the run's own motion


def test_the_runs_torques_are_the_plans_own_with_each_phases_payload(planned):
    """Inverse dynamics of the smoothed run against the torques the planner sampled (the return leg empty)."""
    _, plan_doc, t, q = planned
    arm = robot()
    rec = checked(t, {n: q[:, j] for j, n in enumerate(MACHINE_JOINT_NAMES)}, None, "csv", machine_of(arm))
    scored = score_run(rec, request(), arm, with_scenario=False)
    tau_plan = np.array(plan_doc["tau"])
    effort = np.array([4550.0, 1700.0, 400.0])  # the arm's URDF efforts, the scale of a torque error
    inner = slice(30, -30)  # the smoothing's end windows aside
    error = np.abs(scored.motion.tau[inner, 1:] - tau_plan[inner, 1:]) / effort
    assert error.max() < 0.02
    # Carried through the return leg, the payload's weight would show there: about 70 kg × g × reach.
    ret = next(p for p in scored.phases if p.phase.name == "return")
    assert ret.payload_kg == 0.0 and scored.phases[0].payload_kg == 70.0


def test_the_smoothed_velocity_peaks_are_the_finite_differences(planned):
    """The run's smoothed velocities against central differences of the raw samples (verify's own)."""
    from workbench.planner.verify import finite_differences

    _, _, t, q = planned
    slow = 1.3 * t
    qd_fd = finite_differences(q, slow[1] - slow[0])[0]
    qd_sg = smoothed(slow, q, 1 / (slow[1] - slow[0]))[1]
    peaks_fd, peaks_sg = np.abs(qd_fd).max(axis=0), np.abs(qd_sg).max(axis=0)
    np.testing.assert_allclose(peaks_sg, peaks_fd, rtol=0.02)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_waypoints_follow_a_random_recorded_path(seed):
    """A plan of randomly moved lift waypoints, its tip path followed again: within the tolerance, and the
    optimum on the followed path as fast as the plan (within 0.5 %)."""
    from _core import random_waypoints

    from workbench.model.kinematics import tip_pose
    from workbench.planner.pipeline import plan
    from workbench.scoring.followed_path import TOLERANCE_M, curve_through, deviation, follow

    rng = np.random.default_rng(seed)
    arm = robot()
    wps = random_waypoints(rng)
    base = load_scenario("lift").updated(waypoints=wps, grid=GRID, eta=1.0, limit_set="machine")
    first = plan(base, arm)
    assert first.ok, first.message
    pose = tip_pose(arm, first.samples.q)
    rho = bucket_length(arm)
    path = follow(pose, rho)
    dist, pitch = deviation(curve_through(path.waypoints, rho), pose)
    assert dist.max() <= TOLERANCE_M and 2 <= len(path.waypoints) <= 1000
    again = plan(base.updated(waypoints=[tuple(w) for w in path.waypoints]), arm)
    assert again.ok, again.message
    assert again.time_s == pytest.approx(first.time_s, rel=0.005)


def test_a_run_through_the_truck_is_scored_with_a_clearance_violation():
    """The return swung back low, through the truck's near side: a plan refuses that path, a run on it is
    scored (the optimum follows its path, the scene aside) and the contact is a finding."""
    from workbench.planner.pipeline import plan

    arm = robot()
    task = request()
    low = task.waypoints[:5] + ((0.5, 1.4, 0.2, -1.4), (1.45, 0.0, -1.05, -1.6))
    assert not plan(task.updated(waypoints=low), arm).ok  # the planner will not take it with the truck there
    driven = plan(task.updated(waypoints=low, scene=None), arm)
    assert driven.ok, driven.message
    doc = score(driven.samples.t, driven.samples.q)
    near = [v for v in doc["violations"] if v["kind"] == "clearance"]
    assert any("truck" in v["obstacle"] for v in near) and all(v["clearance_m"] < v["margin_m"] for v in near)
    assert [v["t_s"] for v in doc["violations"]] == sorted(v["t_s"] for v in doc["violations"])
    assert doc["least_clearance_m"] == pytest.approx(min(v["clearance_m"] for v in near))
    ret = phase(doc, "return")
    assert all(ret["start_s"] <= v["t_s"] <= ret["end_s"] + 1e-9 for v in near)  # where the path was changed
    assert abs(doc["time_lost_s"]) <= 0.005 * doc["optimal_time_s"]
    assert doc["score"] == pytest.approx(100 * doc["optimal_time_s"] / doc["operator_time_s"] - PENALTY * len(
        {(v["kind"], v["joint"]) for v in doc["violations"] if v["kind"] != "clearance"} | {v["obstacle"] for v in near}))


def test_a_cycle_that_dumps_on_the_move_is_split_where_the_swing_reverses():
    """No rest inside the run: the swing out and back is split at its farthest point."""
    from workbench.scoring.phases import found_phases

    t = np.linspace(0.0, 10.0, 1001)
    swing = 0.8 * (1 - np.cos(2 * np.pi * t / 10.0))  # out to 1.6 rad at t = 5 s and back, never still inside
    qd = np.column_stack([0.8 * 2 * np.pi / 10.0 * np.sin(2 * np.pi * t / 10.0), 0.1 * np.ones_like(t)])
    qd[[0, -1], 1] = 0.0
    found = found_phases(qd, np.array([0.9, 0.5]), swing, np.full_like(t, -2.0))
    assert [(p.name, p.source) for p in found] == [("loaded", "swing reversal"), ("return", "swing reversal")]
    assert t[found[0].end] == pytest.approx(5.0, abs=0.011) and found[1].start == found[0].end


@pytest.mark.parametrize("seed", range(4))
def test_mangled_recordings_are_read_or_refused_never_crash(planned, seed):
    """Seeded random damage to a recording (cells replaced by junk, rows dropped, swapped or repeated, the
    header changed, bytes cut): each is read as a recording or refused with a RequestError naming the file."""
    import random

    from workbench.scoring.recording import parse_recording
    from workbench.task.request import RequestError

    d, _, _, _ = planned
    rng = random.Random(seed)
    base = rows_of(d / "plan.csv")
    machine = machine_of(robot())
    junk = ["", "nan", "-inf", "1e400", "0x10", "1,5", "None", "🙂", "1" * 400, "-0", "  3.0 ", "1e-320"]
    outcomes = {"read": 0, "refused": 0}
    for _ in range(60):
        rows = [list(r) for r in base]
        for _ in range(rng.randint(1, 4)):
            kind = rng.choice(["cell", "drop", "swap", "repeat", "header", "cut"])
            if kind == "cell":
                r, c = rng.randrange(len(rows)), rng.randrange(len(rows[0]))
                if c < len(rows[r]):
                    rows[r][c] = rng.choice(junk)
            elif kind == "drop" and len(rows) > 2:
                k = rng.randrange(1, len(rows))
                del rows[k : k + rng.randint(1, 80)]
            elif kind == "swap" and len(rows) > 3:
                a, b = rng.randrange(1, len(rows)), rng.randrange(1, len(rows))
                rows[a], rows[b] = rows[b], rows[a]
            elif kind == "repeat" and len(rows) > 2:
                k = rng.randrange(1, len(rows))
                rows.insert(k, list(rows[k]))
            elif kind == "header":
                rows[0][rng.randrange(len(rows[0]))] = rng.choice(["q_stick_joint", "t", "", "q_boom_joint", "phase"])
        buf = io.StringIO()
        csv.writer(buf).writerows(rows)
        data = buf.getvalue().encode()
        if rng.random() < 0.2:
            data = data[: rng.randrange(len(data))]
        try:
            parse_recording(data, "'mangled.csv'", machine)
            outcomes["read"] += 1
        except RequestError as exc:
            assert "'mangled.csv'" in str(exc)
            outcomes["refused"] += 1
    assert outcomes["refused"] > 0


def test_a_path_driven_there_and_back_is_planned_in_pieces(tmp_path):
    """The lift, back down its own path and up again (slowed ×1.25): the optimum stops where the run turned
    back, so it is the lift's own optimum, plus that of the lift reversed, plus the lift's again."""
    from workbench.planner.pipeline import plan

    arm = robot()
    lift = load_scenario("lift").updated(grid=GRID, eta=1.0, limit_set="machine")
    up = plan(lift, arm)
    down = plan(lift.updated(waypoints=lift.waypoints[::-1]), arm)
    assert up.ok and down.ok, (up.message, down.message)
    q = np.concatenate([up.samples.q, up.samples.q[::-1][1:], up.samples.q[1:]])
    t = 1.25 * np.arange(len(q)) / up.samples.rate_hz
    with open(tmp_path / "there-and-back.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["t", "q_boom_joint", "q_arm_joint", "q_bucket_joint"])
        w.writerows([repr(float(t[k])), *(repr(float(v)) for v in q[k])] for k in range(len(t)))
    code, _, err = run_cli("score", tmp_path / "there-and-back.csv", "--scenario", "lift", "--limits", "machine",
                           "--grid", GRID, "--out", tmp_path / "r.json")
    assert code == 0, err
    doc = json.loads((tmp_path / "r.json").read_text())
    (only,) = doc["phases"]
    assert only["name"] == "path" and only["pieces"] == 3
    assert doc["optimal_time_s"] == pytest.approx(2 * up.time_s + down.time_s, rel=0.005)
    assert doc["path_error_mm"] < 1.0


def test_a_run_whose_tip_passes_near_the_swing_axis_is_refused_naming_when(tmp_path):
    """The tip folded in over the swing axis (joints eased from the cycle's start to a pose above the axis): no
    path about the axis exists there, and the refusal gives the nearest distance and when, as forward
    kinematics of the recorded joints (an independent computation) puts it."""
    from workbench.model.kinematics import machine_tip_pose

    start, folded = np.array([0.0, -0.4453, -1.1601, -0.2946]), np.array([0.3, -0.79, -2.10, -0.99])
    t = np.arange(0.0, 6.0 + 1e-9, 0.02)
    q = start + (folded - start) * (0.5 - 0.5 * np.cos(np.pi * t / 6.0))[:, None]
    path = tmp_path / "near.csv"
    lines = ["t," + ",".join(f"q_{name}" for name in MACHINE_JOINT_NAMES)]
    lines += [f"{ti:.2f}," + ",".join(f"{v:.6f}" for v in qi) for ti, qi in zip(t, q)]
    path.write_text("\n".join(lines) + "\n")
    code, _, err = run_cli("score", path, "--scenario", "truck-loading-no-dig", "--grid", str(GRID))
    assert code == 2, err
    assert "Traceback" not in err and "internal error" not in err
    pose = machine_tip_pose(machine_of(robot()), q)
    r = np.hypot(pose[:, 0], pose[:, 1])
    first = t[np.flatnonzero(r < 0.3)[0]]
    found = re.search(r"passes ([\d.]+) m from the swing axis \(([\d.]+)–([\d.]+) s of the run", err)
    assert found, err
    assert float(found.group(1)) == pytest.approx(r.min(), abs=0.02)
    assert float(found.group(2)) == pytest.approx(first, abs=0.2)


def test_a_run_held_against_a_joints_end_stop_is_scored(tmp_path):
    """The bucket eased onto its upper end stop and held there: the run is scored (the path kept a few millimetres
    inside the joint's range, which the report's path error shows), not refused as beyond the range."""
    arm = machine_of(robot())
    j = MACHINE_JOINT_NAMES.index("bucket_joint")
    start = np.array([0.0, -0.4453, -1.1601, -0.2946])
    stop = np.array([0.8, -0.2, -0.9, arm.limits.upper[j]])
    t = np.arange(0.0, 6.0 + 1e-9, 0.02)
    q = start + (stop - start) * (0.5 - 0.5 * np.cos(np.pi * np.clip(t / 4.0, 0.0, 1.0)))[:, None]
    q[t >= 4.0] = stop
    assert (q[:, j] == arm.limits.upper[j]).sum() > 50  # on the stop for the last 2 s
    path = tmp_path / "stop.csv"
    lines = ["t," + ",".join(f"q_{name}" for name in MACHINE_JOINT_NAMES)]
    lines += [f"{ti:.2f}," + ",".join(repr(float(v)) for v in qi) for ti, qi in zip(t, q)]
    path.write_text("\n".join(lines) + "\n")
    code, _, err = run_cli("score", path, *SCENARIO, "--out", tmp_path / "report.json")
    assert code == 0, err
    report = json.loads((tmp_path / "report.json").read_text())
    assert 0.0 < report["path_error_mm"] < 5.0
    verified = [phase["optimum_verified"] for phase in report["phases"]]
    assert True in verified and False not in verified, verified  # None: a phase held still, with nothing to plan
