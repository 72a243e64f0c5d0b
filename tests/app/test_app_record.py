"""Recording a run in the browser (workbench/app/record_tab.py, lever_drive.py) on a real viser server: a run
driven by lever commands is sampled at 50 Hz within the machine's limits (recomputed from its samples), read
by workbench.scoring without refusal, and scored by the Score tab when it stops."""

from __future__ import annotations

import numpy as np
import pytest
from _app import TIMEOUT
from _core import wait_until

from workbench.app.lever_drive import DEAD_MAN_S, RANGE_MARGIN_RAD, STEP_S
from workbench.scoring.recording import parse_recording
from workbench.task.scenario import load_scenario

STEPS_PER_S = round(1 / STEP_S)


def recomputed(samples):
    """(t, q, velocity, acceleration) from the samples alone: first and second differences."""
    t = np.array([s[0] for s in samples])
    q = np.array([s[1] for s in samples])
    dt = np.diff(t)
    qd = np.diff(q, axis=0) / dt[:, None]
    qdd = (qd[1:] - qd[:-1]) / dt[1:, None]  # = (v[k+2] − v[k]) / 2dt for the drive's trapezoid steps
    return t, q, qd, qdd


@pytest.fixture
def workbench_at_truck(make_workbench):
    return make_workbench(load_scenario("truck-loading-no-dig").updated(grid=100, limit_set="machine", eta=1.0))


def test_a_driven_run_is_sampled_within_the_limits_and_scored_when_it_stops(workbench_at_truck):
    wb = workbench_at_truck
    assert wait_until(lambda: wb.view is not None, TIMEOUT)
    rec, tab = wb.recorder, wb.panels.record_tab
    rec.start(run_thread=False)
    assert wb.scene.robot.viser_urdf.show_visual is False and not tab.levers[0].disabled
    start = rec.drive.q.copy()
    np.testing.assert_allclose(start, wb.view.start_q)
    rng = np.random.default_rng(27)
    for _ in range(12):  # random lever moves, each held a random while (some past the dead-man)
        for joint in rng.choice(4, size=rng.integers(1, 5), replace=False):
            rec.set_lever(int(joint), float(rng.uniform(-1.0, 1.0)))
        rec.advance(int(rng.integers(5, 70)))
    rec.set_lever(1, 1.0)  # the boom lever held up far past its range's end, moved again before the dead-man
    for _ in range(20):
        rec.advance(STEPS_PER_S // 2)
        rec.set_lever(1, 1.0)
    limits = wb.robot.limits
    assert rec.drive.q[1] == pytest.approx(limits.upper[1] - RANGE_MARGIN_RAD, abs=1e-9)  # stopped at the range's end
    samples = list(rec.drive.samples)
    rec.stop()
    t, q, qd, qdd = recomputed(samples)
    np.testing.assert_allclose(np.diff(t), STEP_S, atol=1e-9)  # 50 Hz
    assert np.all(q >= limits.lower - 1e-12) and np.all(q <= limits.upper + 1e-12)
    assert np.all(np.abs(qd) <= limits.velocity * (1 + 1e-9))
    assert np.all(np.abs(qdd) <= limits.acceleration * (1 + 1e-6))
    assert np.abs(qd).max(axis=0).min() > 0.3 * limits.velocity.min()  # every joint did move
    # The CSV is the run, read back by the scorer's own reader without refusal.
    read = parse_recording(rec.last_csv, "'recorded-run.csv'", wb.robot)
    assert read.rate_hz == pytest.approx(50.0) and read.joint_names == wb.robot.joint_names
    np.testing.assert_allclose(read.q, q, atol=1e-15)
    # Stopped: scored as an upload is, the phase table in the Score tab.
    assert wb.scoring.wait_scored(1, TIMEOUT) and wb.scoring.error is None, wb.scoring.error
    doc = wb.scoring.view.document
    assert doc["operator_time_s"] == pytest.approx(t[-1], abs=0.05) and doc["phases"]
    for p in doc["phases"]:
        assert f"| {p['name']} | {p['operator_time_s']:.2f} | {p['optimal_time_s']:.2f} |" in wb.panels.score_tab.table.content
    assert tab.download.visible and tab.levers[0].disabled and not tab.record.disabled


def test_a_lever_left_alone_springs_back_and_the_machine_brakes(workbench_at_truck):
    wb = workbench_at_truck
    rec, tab = wb.recorder, wb.panels.record_tab
    rec.start(run_thread=False)
    rec.set_lever(0, -0.8)
    tab.levers[0].value = -0.8  # as the page shows it
    a = wb.robot.limits.acceleration[0]
    rec.advance(STEPS_PER_S // 2)
    assert rec.drive.levers[0] == -0.8 and rec.drive.qd[0] == pytest.approx(-a * 0.5)  # at the acceleration limit
    rec.advance(round(DEAD_MAN_S / STEP_S))  # not moved for a second: springs back at t = 1 s
    assert rec.drive.levers[0] == 0.0 and tab.levers[0].value == 0.0  # on the page too
    assert rec.drive.qd[0] == pytest.approx(-a * 1.0 + a * 0.5)  # braking since then, at the limit
    rec.advance(round(0.5 / STEP_S) + 1)
    assert rec.drive.qd[0] == 0.0  # at rest
    rec.set_lever(2, 0.5)
    rec.stop_levers()
    assert not rec.drive.levers.any()
    rec.stop()
    assert wb.scoring.wait_scored(1, TIMEOUT)


def test_the_recorder_thread_samples_in_real_time(workbench_at_truck):
    wb = workbench_at_truck
    rec = wb.recorder
    rec.start()
    rec.set_lever(3, 1.0)
    assert wait_until(lambda: len(rec.drive.samples) > 1.5 / STEP_S, TIMEOUT)  # 1.5 s of run
    rec.stop()
    read = parse_recording(rec.last_csv, "'recorded-run.csv'", wb.robot)
    np.testing.assert_allclose(np.diff(read.t), STEP_S, atol=1e-9)
    assert read.q[-1, 3] > read.q[0, 3]  # the bucket lever moved the bucket
    assert wb.scoring.wait_scored(1, TIMEOUT)
