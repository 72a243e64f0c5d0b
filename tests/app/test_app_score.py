"""The Score tab's session (workbench/app/score_tab.py) on a real viser server: uploads scored beside
their optimum, refusals that leave the plan on screen, the run and its ghost on one clock, the report."""

from __future__ import annotations

import csv
import io
import json
from types import SimpleNamespace

import numpy as np
import pytest
from _app import TIMEOUT
from _core import wait_until

from workbench.model.robot import MACHINE_JOINT_NAMES
from workbench.outputs.rosbag_export import bag_records, write_bag
from workbench.planner.pipeline import plan
from workbench.task.scenario import load_scenario


@pytest.fixture(scope="module")
def cycle(robot):
    """The task the workbench shows and its time-optimal plan (the run the tests change)."""
    request = load_scenario("truck-loading-no-dig").updated(grid=100, limit_set="machine", eta=1.0)
    outcome = plan(request, robot)
    assert outcome.ok, outcome.message
    return request, outcome


def csv_bytes(t, q, joints=MACHINE_JOINT_NAMES) -> bytes:
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(["t", *(f"q_{j}" for j in joints)])
    w.writerows([repr(float(t[k])), *(repr(float(v)) for v in q[k])] for k in range(len(t)))
    return buf.getvalue().encode()


def scored(wb, name, content, count):
    wb.scoring.load(name, content)
    assert wb.scoring.wait_scored(count, TIMEOUT)
    return wb.scoring.view


def test_an_uploaded_run_is_scored_and_shown_beside_its_ghost(make_workbench, cycle):
    request, outcome = cycle
    wb = make_workbench(request)
    t, q = outcome.samples.t, outcome.samples.q
    view = scored(wb, "slow.csv", csv_bytes(1.2 * t, q), 1)
    assert wb.scoring.error is None
    doc = view.document
    assert doc["time_lost_fraction"] == pytest.approx(0.2, abs=0.01)
    assert [p["name"] for p in doc["phases"]] == ["loaded", "dump", "return"]
    table = wb.panels.score_tab.table.content
    for p in doc["phases"]:
        assert f"| {p['name']} | {p['operator_time_s']:.2f} | {p['optimal_time_s']:.2f} |" in table
    # The plan's machine makes way for the run's and the optimum's ghost.
    assert wb.scene.robot.viser_urdf.show_visual is False
    assert wb.scoring.scene.run.frame.visible and wb.scoring.scene.optimum.frame.visible
    # One clock: once the optimum is done it waits at its end pose while the run goes on.
    t_done = view.optimum_t[-1] + 0.5
    assert t_done < view.t[-1]
    np.testing.assert_allclose(view.optimum_q[view.optimum_at(t_done)], q[-1], atol=1e-4)  # the path end, followed
    assert np.abs(view.run_q[view.run_at(t_done)] - q[-1]).max() > 0.05
    wb.scoring.seek(t_done)  # the playback thread draws the frame and moves the slider
    assert wait_until(lambda: abs(wb.panels.score_tab.time.value - t_done) <= 0.01, TIMEOUT)
    assert not wb.scoring.clock.playing
    # The chart: both speeds over the run's time, nothing marked broken.
    ct, run_speed, opt_speed, broken = view.chart
    assert ct[-1] == pytest.approx(view.t[-1], abs=0.1) and np.isnan(broken).all()
    assert np.nanmax(opt_speed) == pytest.approx(1.2 * np.nanmax(run_speed), rel=0.05)
    # The report, as the buttons send it.
    sent = []
    client = SimpleNamespace(client_id=-1, send_file_download=lambda name, content, **kw: sent.append((name, content)))
    wb.scoring.download("json", client)
    wb.scoring.download("md", client)
    (json_name, json_content), (md_name, md_content) = sent
    assert json_name == "score.json" and json.loads(json_content) == json.loads(json.dumps(doc))
    assert md_name == "score.md" and f"Score {doc['score']:.1f}" in md_content.decode()
    wb.scoring.back_to_plan()
    assert wb.scene.robot.viser_urdf.show_visual is True and not wb.scoring.scene.run.frame.visible


def test_a_bad_upload_is_refused_in_the_tab_and_the_plan_stays(make_workbench, cycle):
    request, outcome = cycle
    wb = make_workbench(request)
    shown = wb.view
    t, q = outcome.samples.t, outcome.samples.q.copy()
    q[40, 2] = np.nan
    assert scored(wb, "nan.csv", csv_bytes(t, q), 1) is None
    assert "column q_arm_joint, row 40" in wb.scoring.error and "'nan.csv'" in wb.scoring.error
    assert "row 40" in wb.panels.score_tab.status.content
    assert wb.view is shown and wb.scene.robot.viser_urdf.show_visual is not False
    # The session goes on: the next upload, an arm's three joints, is scored (the swing standing at 0).
    lift = load_scenario("lift").updated(grid=100, limit_set="machine", eta=1.0)
    arm = plan(lift, wb.robot)
    assert arm.ok, arm.message
    joints = MACHINE_JOINT_NAMES[1:]
    view = scored(wb, "lift.csv", csv_bytes(arm.samples.t, arm.samples.q[:, 1:], joints), 2)
    assert wb.scoring.error is None and [p["name"] for p in view.document["phases"]] == ["path"]
    assert view.document["recording"]["joint_names"] == list(MACHINE_JOINT_NAMES)


def test_a_bag_and_a_jab_mark_the_path_where_a_limit_broke(make_workbench, cycle, tmp_path):
    request, outcome = cycle
    wb = make_workbench(request)
    bag = write_bag(tmp_path / "bag", bag_records(outcome, wb.robot.joint_names))
    view = scored(wb, "run.mcap", (bag / "bag.mcap").read_bytes(), 1)
    assert view.document["recording"]["source"] == "bag" and view.document["violations"] == []
    assert wb.scoring.scene.markers == []
    t, q = 1.2 * outcome.samples.t, outcome.samples.q.copy()
    inside = (t >= 3.0) & (t <= 3.3)
    q[inside, 3] += 0.05 * (1 - np.cos(2 * np.pi * (t[inside] - 3.0) / 0.3)) / 2
    view = scored(wb, "jab.csv", csv_bytes(t, q), 2)
    found = view.document["violations"]
    assert found and all(v["joint"] == "bucket_joint" for v in found)
    # One marker and its label per violation, at the run's bucket tip when it peaked.
    assert len(wb.scoring.scene.markers) == 2 * len(found)
    for k, v in enumerate(found):
        marker = wb.scoring.scene.markers[2 * k]
        np.testing.assert_allclose(marker.position, view.run_tip[view.run_at(v["t_s"])], atol=1e-6)
    assert np.isfinite(view.chart[3]).any()  # the chart's "limit broken" series
