"""The ROS 2 bag of a plan, read back with rosbags' own Reader and the same typestore and compared
number for number with the plan's samples; and ``workbench plan --bag`` end to end in-process."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
import yaml
from _core import lift, robot, run_cli
from rosbags.rosbag2 import Reader
from rosbags.typesys import TypesysError, get_typestore

from workbench.outputs.export import ExportError
from workbench.outputs.rosbag_export import (
    JOINT_STATE_TYPE,
    JOINT_STATES_TOPIC,
    START_NS,
    STORE,
    TRAJECTORY_TOPIC,
    TRAJECTORY_TYPE,
    BagRecord,
    bag_records,
    write_bag,
)
from workbench.planner.pipeline import plan

GRID = 60


@pytest.fixture(scope="module")
def outcome():
    result = plan(lift().updated(grid=GRID), robot())
    assert result.ok, result.message
    return result


def read_bag(path):
    """{topic: [(bag time ns, connection msgtype, message)]} and the connections, via rosbags' Reader."""
    store = get_typestore(STORE)
    topics: dict[str, list] = {}
    with Reader(path) as reader:
        connections = {c.topic: c for c in reader.connections}
        for conn, stamp, raw in reader.messages():
            topics.setdefault(conn.topic, []).append((stamp, conn.msgtype, store.deserialize_cdr(raw, conn.msgtype)))
    return topics, connections


@pytest.fixture(scope="module")
def bag(outcome, tmp_path_factory):
    path = tmp_path_factory.mktemp("bag") / "lift"
    write_bag(path, bag_records(outcome, robot().joint_names))
    return path


def stamp_ns(time) -> int:
    return time.sec * 1_000_000_000 + time.nanosec


def test_topics_types_and_counts(outcome, bag):
    topics, connections = read_bag(bag)
    assert set(topics) == {TRAJECTORY_TOPIC, JOINT_STATES_TOPIC} == {"/joint_trajectory", "/joint_states"}
    assert connections[TRAJECTORY_TOPIC].msgtype == TRAJECTORY_TYPE == "trajectory_msgs/msg/JointTrajectory"
    assert connections[JOINT_STATES_TOPIC].msgtype == JOINT_STATE_TYPE == "sensor_msgs/msg/JointState"
    assert len(topics[TRAJECTORY_TOPIC]) == 1
    assert len(topics[JOINT_STATES_TOPIC]) == len(outcome.samples.t) > 100
    # The definitions travel with the data: what lets Foxglove decode the file without ROS installed.
    assert "float64[] position" in connections[JOINT_STATES_TOPIC].msgdef.data
    assert "JointTrajectoryPoint[] points" in connections[TRAJECTORY_TOPIC].msgdef.data


def test_storage_is_mcap_and_the_bag_holds_nothing_else(bag):
    assert sorted(p.name for p in bag.iterdir()) == ["lift.mcap", "metadata.yaml"]
    assert (bag / "lift.mcap").read_bytes()[:8] == b"\x89MCAP0\r\n"
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["storage_identifier"] == "mcap" and info["version"] == 8
    assert [p.name for p in bag.parent.iterdir()] == ["lift"]  # no scratch folder left beside it


def test_joint_states_are_the_samples_at_the_sample_rate(outcome, bag):
    sm = outcome.samples
    states = read_bag(bag)[0][JOINT_STATES_TOPIC]
    bag_times = np.array([s[0] for s in states])
    stamps = np.array([stamp_ns(s[2].header.stamp) for s in states])
    assert np.array_equal(stamps, bag_times)  # header stamp and bag time agree
    assert stamps[0] == START_NS
    period = 1e9 / sm.rate_hz
    assert np.all(np.abs(np.diff(stamps) - period) <= 1)  # whole nanoseconds: off by at most one from rounding
    assert np.all(np.abs((stamps - START_NS) - sm.t * 1e9) <= 0.5 + 1e-6 * sm.t[-1])
    for _, _, msg in states:
        assert msg.name == list(robot().joint_names)
    # CDR carries float64 bit for bit, so the read-back equals the plan exactly.
    assert np.array_equal(np.array([s[2].position for s in states]), sm.q)
    assert np.array_equal(np.array([s[2].velocity for s in states]), sm.qd)
    assert np.array_equal(np.array([s[2].effort for s in states]), sm.tau)


def test_the_trajectory_message_holds_every_sample(outcome, bag):
    sm = outcome.samples
    [(when, _, traj)] = read_bag(bag)[0][TRAJECTORY_TOPIC]
    assert when == START_NS == stamp_ns(traj.header.stamp)
    assert traj.joint_names == list(robot().joint_names)
    assert len(traj.points) == len(sm.t)
    for field, values in (("positions", sm.q), ("velocities", sm.qd), ("accelerations", sm.qdd), ("effort", sm.tau)):
        assert np.array_equal(np.array([getattr(p, field) for p in traj.points]), values), field
    offsets = np.array([stamp_ns(p.time_from_start) for p in traj.points])
    assert np.all(np.abs(offsets - sm.t * 1e9) <= 0.5 + 1e-6 * sm.t[-1])
    assert all(0 <= p.time_from_start.nanosec < 1_000_000_000 for p in traj.points)
    assert offsets[-1] >= outcome.time_s * 1e9 - 1  # the last point is at or past the end, at rest
    assert np.allclose(traj.points[-1].velocities, 0.0, atol=1e-9)


def test_a_start_time_shifts_every_stamp(outcome, tmp_path):
    start = 1_700_000_000_123_456_789
    write_bag(tmp_path / "b", bag_records(outcome, robot().joint_names, start_ns=start))
    topics, _ = read_bag(tmp_path / "b")
    stamps = np.array([stamp_ns(s[2].header.stamp) for s in topics[JOINT_STATES_TOPIC]])
    assert stamps[0] == start and np.all(np.abs(stamps - start - outcome.samples.t * 1e9) <= 1)


def test_an_existing_path_is_not_overwritten(outcome, tmp_path):
    (tmp_path / "b").mkdir()
    with pytest.raises(FileExistsError):
        write_bag(tmp_path / "b", bag_records(outcome, robot().joint_names)[:3])
    assert list((tmp_path / "b").iterdir()) == [] and [p.name for p in tmp_path.iterdir()] == ["b"]


def test_a_write_that_fails_leaves_nothing(outcome, tmp_path):
    records = bag_records(outcome, robot().joint_names)[:3]
    records.append(BagRecord("/bad", "no_such_pkg/msg/Nothing", START_NS, b""))  # rosbags refuses the type
    with pytest.raises(TypesysError):
        write_bag(tmp_path / "b", records)
    assert list(tmp_path.iterdir()) == []  # rosbags alone would leave the half-made bag directory


def test_a_non_finite_sample_is_refused_by_name(outcome):
    tau = outcome.samples.tau.copy()
    tau[7, 1] = np.nan
    broken = dataclasses.replace(outcome, samples=dataclasses.replace(outcome.samples, tau=tau))
    with pytest.raises(ExportError, match=r"tau_arm_joint at row 7"):
        bag_records(broken, robot().joint_names)


def test_plan_bag_end_to_end_matches_the_trajectory_file(tmp_path):
    code, out, err = run_cli("plan", "--grid", GRID, "--out", tmp_path / "t.json", "--bag", tmp_path / "bag")
    assert code == 0, err
    assert "wrote" in out and str(tmp_path / "bag") in out
    doc = json.loads((tmp_path / "t.json").read_text())
    topics, _ = read_bag(tmp_path / "bag")
    states = topics[JOINT_STATES_TOPIC]
    assert len(states) == len(doc["t"])
    assert np.array_equal(np.array([s[2].position for s in states]), np.array(doc["q"]))
    assert np.array_equal(np.array([s[2].effort for s in states]), np.array(doc["tau"]))
    [(_, _, traj)] = topics[TRAJECTORY_TOPIC]
    assert np.array_equal(np.array([p.accelerations for p in traj.points]), np.array(doc["qdd"]))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bag", "t.json"]


@pytest.mark.parametrize("existing", ["directory", "file"])
def test_plan_refuses_an_existing_bag_before_planning(tmp_path, existing):
    target = tmp_path / "bag"
    target.mkdir() if existing == "directory" else target.write_text("keep me")
    before = sorted(p.name for p in tmp_path.iterdir())
    code, out, err = run_cli("plan", "--grid", GRID, "--out", tmp_path / "t.json", "--bag", target)
    assert code == 2 and "--bag" in err and "exists" in err and "Traceback" not in err, err
    assert "status" not in out  # refused before planning: no summary printed
    assert sorted(p.name for p in tmp_path.iterdir()) == before
    assert target.is_dir() and not any(target.iterdir()) if existing == "directory" else target.read_text() == "keep me"


def test_a_loading_cycles_bag_holds_the_four_joints_on_one_clock(tmp_path):
    """The truck-loading-no-dig cycle's joined samples (swing first; torques laid out by column by the spatial
    dynamics) read back number for number."""
    from workbench.task.scenario import load_scenario

    cycle = plan(load_scenario("truck-loading-no-dig").updated(grid=GRID), robot())
    assert cycle.ok and cycle.robot.joint_names[0] == "swing_joint", cycle.message
    path = tmp_path / "cycle"
    write_bag(path, bag_records(cycle, cycle.robot.joint_names))
    topics, _ = read_bag(path)
    states = topics[JOINT_STATES_TOPIC]
    assert len(states) == len(cycle.samples.t)
    assert all(list(m.name) == list(cycle.robot.joint_names) for _, _, m in states)
    assert np.array_equal(np.array([m.position for _, _, m in states]), cycle.samples.q)
    assert np.array_equal(np.array([m.effort for _, _, m in states]), cycle.samples.tau)
    (_, _, trajectory), = topics[TRAJECTORY_TOPIC]
    assert stamp_ns(trajectory.points[-1].time_from_start) == round(cycle.samples.t[-1] * 1e9)
