"""An operator's recorded run: read from a CSV, a trajectory file or a ROS 2 bag, checked, put on one clock.

A recording is joint angles over time for the arm's three joints (``boom_joint``, ``arm_joint``,
``bucket_joint``) or the machine's four (``swing_joint`` too):

- a CSV with a ``t`` column (s) and a ``q_<joint>`` column (rad) per joint, the names
  ``workbench plan --csv`` writes; other columns are ignored except an optional ``phase``
  column (``loaded``, ``dump``, ``return``, each one contiguous run of rows, in that order);
- a trajectory file of this project (``format`` ``excavator-workbench/trajectory@1``: its
  ``joint_names``, ``t`` and ``q``; a loading cycle's ``cycle.legs`` give the phases);
- a ROS 2 bag (its directory, or the ``.mcap`` file alone) with ``sensor_msgs/msg/JointState``
  on ``/joint_states``, read with rosbags; the time is the message's header stamp.

:func:`read_recording` refuses, with a :class:`~workbench.task.request.RequestError` naming the row
(0-based, of the samples) or column: a file over :data:`MAX_RECORDING_BYTES`, time not strictly
increasing, a NaN or infinite value, a joint missing or unknown, a mean rate below
:data:`MIN_RATE_HZ` or a gap over :data:`MAX_GAP_S`, a run shorter than :data:`MIN_DURATION_S`
or longer than :data:`MAX_DURATION_S`, a joint outside its URDF range.
"""

from __future__ import annotations

import csv
import io
import json
import math
import tempfile
from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy.interpolate import CubicSpline

from workbench.model.robot import JOINT_NAMES, MACHINE_JOINT_NAMES, SWING_JOINT, RobotModel
from workbench.task.request_errors import RequestError, shorten, shorten_path

MAX_RECORDING_BYTES = 256_000_000
"""Largest recording read (bytes; a bag directory's files together): an hour at 50 Hz of every
column ``plan --csv`` writes is about 90 MB."""
MIN_RATE_HZ = 20.0
"""Lowest mean sample rate (Hz): the smoothed derivatives need several samples in a fifth of a second."""
MAX_GAP_S = 0.5
"""Longest time between two samples (s): more, and what the machine did in between is a guess."""
MIN_DURATION_S = 1.0
MAX_DURATION_S = 3600.0
RANGE_TOLERANCE_RAD = 1e-6
"""Slack on the URDF's joint range (rad): a plan's samples reach the range's ends exactly."""
PHASE_NAMES = ("dig", "loaded", "dump", "return")
"""The legs of a loading cycle, in order (:mod:`workbench.planner.cycle`): the names a ``phase`` column may hold."""
JOINT_STATES_TOPIC = "/joint_states"
JOINT_STATE_TYPE = "sensor_msgs/msg/JointState"
TRAJECTORY_FORMAT = "excavator-workbench/trajectory@1"
MCAP_MAGIC = b"\x89MCAP0\r\n"
"""The first bytes of an MCAP file (a ROS 2 bag's storage)."""


@dataclass(frozen=True)
class Recording:
    """Joint angles of a run on the recording's own clock.

    Attributes:
        t: (K,) sample times (s), strictly increasing, starting wherever the recording did.
        q: (K, n) joint angles (rad), columns in ``joint_names`` order.
        joint_names: the arm's three joints or the machine's four (swing first), URDF names.
        phases: (K,) the phase name of each sample, or None when the recording names none.
        source: what it was read from (``csv``, ``trajectory``, ``bag``).
    """

    t: npt.NDArray[np.float64]
    q: npt.NDArray[np.float64]
    joint_names: tuple[str, ...]
    phases: tuple[str, ...] | None
    source: str

    @property
    def duration_s(self) -> float:
        return float(self.t[-1] - self.t[0])

    @property
    def rate_hz(self) -> float:
        """Mean sample rate (Hz)."""
        return (len(self.t) - 1) / self.duration_s

    @property
    def spatial(self) -> bool:
        """Whether it holds the swing (the machine's four joints)."""
        return SWING_JOINT in self.joint_names


def with_swing(recording: Recording) -> Recording:
    """The recording of the machine's four joints: an arm's three with the swing standing at 0 (the arm's
    plane is the machine's at swing 0), a machine's as it is."""
    if recording.spatial:
        return recording
    q = np.column_stack([np.zeros(len(recording.t)), recording.q])
    return replace(recording, q=q, joint_names=(SWING_JOINT, *recording.joint_names))


@dataclass(frozen=True)
class UniformRun:
    """A recording on a uniform clock from 0 (the smoothing needs even spacing).

    Attributes:
        t: (K,) time (s) from the recording's first sample, spaced ``1 / rate_hz``.
        q: (K, n) joint angles (rad): the samples themselves if they were evenly spaced (to 1 µs),
            else a cubic spline through them at their mean rate.
        rate_hz: samples per second.
        phases: (K,) phase names (each sample takes its nearest recorded sample's), or None.
    """

    t: npt.NDArray[np.float64]
    q: npt.NDArray[np.float64]
    rate_hz: float
    phases: tuple[str, ...] | None


def uniform(recording: Recording) -> UniformRun:
    """``recording`` on an even clock at its mean rate, from t = 0 (see :class:`UniformRun`)."""
    t = recording.t - recording.t[0]
    rate = recording.rate_hz
    grid = np.arange(len(t)) / rate
    if np.abs(grid - t).max() <= 1e-6:
        return UniformRun(grid, recording.q, rate, recording.phases)
    count = int(math.floor(t[-1] * rate + 1e-9)) + 1
    grid = np.arange(count) / rate
    q = CubicSpline(t, recording.q, axis=0)(grid)
    phases = None
    if recording.phases is not None:
        nearest = np.clip(np.searchsorted(t, grid), 1, len(t) - 1)
        nearest -= (grid - t[nearest - 1]) < (t[nearest] - grid)
        phases = tuple(recording.phases[int(k)] for k in nearest)
    return UniformRun(grid, q, rate, phases)


def read_recording(path: str | Path, robot: RobotModel) -> Recording:
    """The checked recording at ``path`` (a CSV, a trajectory JSON, a bag directory or ``.mcap``).

    Args:
        path: the file or bag directory.
        robot: the machine with its swing (``machine_of``): its joint ranges are checked.

    Raises:
        RequestError: naming the file and the row or column; see the module docstring.
    """
    path = Path(path)
    where = shorten_path(path)
    try:
        is_dir, is_file = path.is_dir(), path.is_file()
    except (OSError, ValueError) as exc:
        raise RequestError(f"recording {where}: not a usable file name ({exc})") from None
    if not (is_dir or is_file):
        raise RequestError(f"recording {where}: no such file or directory")
    size = _size(path)
    if size > MAX_RECORDING_BYTES:
        raise RequestError(f"recording {where}: {size} bytes, larger than the {MAX_RECORDING_BYTES} a recording may hold")
    if is_dir or path.suffix.lower() == ".mcap":
        t, columns = _read_bag(path, where)
        return checked(t, columns, None, "bag", robot, where)
    return parse_recording(_read_bytes(path, where), where, robot)


def parse_recording(data: bytes, where: str, robot: RobotModel) -> Recording:
    """The checked recording of a file's bytes (an upload): a CSV, a trajectory JSON or a bag's ``.mcap``
    file, told apart by their first bytes; ``where`` names it in messages (see :func:`read_recording`)."""
    if len(data) > MAX_RECORDING_BYTES:
        raise RequestError(f"recording {where}: {len(data)} bytes, larger than the {MAX_RECORDING_BYTES} "
                           "a recording may hold")
    if data.startswith(MCAP_MAGIC):
        with tempfile.TemporaryDirectory(prefix="workbench-recording-") as folder:
            bag = Path(folder) / "recording.mcap"
            bag.write_bytes(data)
            t, columns = _read_bag(bag, where)
        return checked(t, columns, None, "bag", robot, where)
    if data.lstrip()[:1] == b"{":
        t, columns, phases = _read_trajectory(data, where)
        return checked(t, columns, phases, "trajectory", robot, where)
    t, columns, phases = _read_csv(data, where)
    return checked(t, columns, phases, "csv", robot, where)


def _size(path: Path) -> int:
    try:
        if path.is_dir():
            return sum(p.stat().st_size for p in path.rglob("*") if p.is_file())
        return path.stat().st_size
    except OSError:
        return 0  # reading it says what is wrong


def _read_bytes(path: Path, where: str) -> bytes:
    try:
        with path.open("rb") as f:
            return f.read(MAX_RECORDING_BYTES + 1)
    except OSError as exc:
        raise RequestError(f"recording {where}: cannot read ({exc.strerror or exc})") from None


def _text(data: bytes, where: str) -> str:
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise RequestError(f"recording {where}: not UTF-8 text (byte {exc.start})") from None


def _read_csv(data: bytes, where: str) -> tuple[np.ndarray, dict[str, np.ndarray], list[str] | None]:
    """Time (K,), the ``q_<joint>`` columns by joint name (K,) each, and the ``phase`` column or None."""
    rows = list(csv.reader(io.StringIO(_text(data, where))))
    if not rows:
        raise RequestError(f"recording {where}: empty, expected a header with t and q_<joint> columns")
    header = [h.strip() for h in rows[0]]
    if "t" not in header:
        raise RequestError(f"recording {where}: no column 't' in the header {shorten(header)}")
    for name in set(header):
        if header.count(name) > 1:
            raise RequestError(f"recording {where}: column {name!r} appears {header.count(name)} times")
    wanted = {"t": header.index("t")} | {h: i for i, h in enumerate(header) if h.startswith("q_")}
    phase_col = header.index("phase") if "phase" in header else None
    values = {h: np.empty(len(rows) - 1) for h in wanted}
    phases: list[str] | None = [] if phase_col is not None else None
    for k, row in enumerate(rows[1:]):
        if len(row) != len(header):
            raise RequestError(f"recording {where}: row {k} (line {k + 2}) has {len(row)} fields, the header {len(header)}")
        for h, i in wanted.items():
            try:
                values[h][k] = float(row[i])
            except ValueError:
                raise RequestError(f"recording {where}: column {h!r}, row {k} (line {k + 2}): "
                                   f"expected a number, got {shorten(row[i])}") from None
        if phases is not None and phase_col is not None:
            phases.append(row[phase_col].strip())
    t = values.pop("t")
    return t, {h[2:]: v for h, v in values.items()}, phases


def _read_trajectory(data: bytes, where: str) -> tuple[np.ndarray, dict[str, np.ndarray], list[str] | None]:
    """A trajectory file's ``t``, its ``q`` by joint name, and the cycle's legs as phases (else None)."""
    def refuse_constant(token: str) -> float:
        raise RequestError(f"recording {where}: {token} in the JSON (strict JSON has no NaN or infinity)")

    try:
        doc = json.loads(_text(data, where), parse_constant=refuse_constant)
    except json.JSONDecodeError as exc:
        raise RequestError(f"recording {where}: not JSON ({exc.msg} at line {exc.lineno})") from None
    if not isinstance(doc, dict) or doc.get("format") != TRAJECTORY_FORMAT:
        got = doc.get("format") if isinstance(doc, dict) else doc
        raise RequestError(f"recording {where}: format {shorten(got)} is not {TRAJECTORY_FORMAT!r}")
    names, t, q = doc.get("joint_names"), doc.get("t"), doc.get("q")
    if not (isinstance(names, list) and all(isinstance(n, str) for n in names)):
        raise RequestError(f"recording {where}: joint_names: expected a list of names, got {shorten(names)}")
    try:
        t_arr = np.asarray(t, dtype=float)
        q_arr = np.asarray(q, dtype=float)
    except (TypeError, ValueError):
        raise RequestError(f"recording {where}: t and q must be a list of numbers and a list of rows of numbers") from None
    if t_arr.ndim != 1 or q_arr.shape != (len(t_arr), len(names)):
        raise RequestError(f"recording {where}: q has shape {q_arr.shape}, expected ({t_arr.size}, {len(names)}): "
                           "a row per time in t, a column per joint in joint_names")
    if len(set(names)) != len(names):
        raise RequestError(f"recording {where}: joint_names repeats a joint: {shorten(names)}")
    phases = None
    legs = (doc.get("cycle") or {}).get("legs") if isinstance(doc.get("cycle"), dict) else None
    if isinstance(legs, list) and legs and all(isinstance(leg, dict) for leg in legs):
        starts = [leg.get("start_s") for leg in legs]
        labels = [leg.get("name") for leg in legs]
        if all(isinstance(s, (int, float)) for s in starts) and all(isinstance(n, str) for n in labels):
            # A sample where two legs meet (at rest) belongs to the later leg.
            index = np.searchsorted(np.asarray(starts, float), t_arr - t_arr[0] + 1e-9, side="right") - 1
            phases = [labels[max(int(i), 0)] for i in index]
    return t_arr, {name: q_arr[:, j] for j, name in enumerate(names)}, phases


def _read_bag(path: Path, where: str) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Header-stamp times and positions by joint name of a bag's ``/joint_states``."""
    from rosbags.highlevel import AnyReader, AnyReaderError

    times: list[float] = []
    columns: dict[str, list[float]] = {}
    first_names: list[str] | None = None
    try:
        with AnyReader([path]) as reader:
            connections = [c for c in reader.connections if c.topic == JOINT_STATES_TOPIC]
            if not connections:
                topics = sorted({c.topic for c in reader.connections})
                raise RequestError(f"recording {where}: no {JOINT_STATES_TOPIC} topic in the bag (it has {shorten(topics)})")
            for c in connections:
                if c.msgtype != JOINT_STATE_TYPE:
                    raise RequestError(f"recording {where}: {JOINT_STATES_TOPIC} carries {c.msgtype}, "
                                       f"expected {JOINT_STATE_TYPE}")
            for k, (connection, timestamp, raw) in enumerate(reader.messages(connections=connections)):
                msg: Any = reader.deserialize(raw, connection.msgtype)
                names = list(msg.name)
                if first_names is None:
                    first_names = names
                    columns = {n: [] for n in names}
                if sorted(names) != sorted(first_names) or len(msg.position) != len(names):
                    raise RequestError(f"recording {where}: {JOINT_STATES_TOPIC} message {k} names "
                                       f"{shorten(names)} with {len(msg.position)} positions, "
                                       f"the first named {shorten(first_names)}")
                stamp = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
                times.append(stamp if stamp > 0 else 1e-9 * timestamp)
                for n, v in zip(names, msg.position):
                    columns[n].append(float(v))
    except AnyReaderError as exc:
        raise RequestError(f"recording {where}: not a readable ROS 2 bag ({shorten(str(exc), 160)})") from None
    if not times:
        raise RequestError(f"recording {where}: no messages on {JOINT_STATES_TOPIC}")
    return np.asarray(times), {n: np.asarray(v) for n, v in columns.items()}


def checked(t: npt.ArrayLike, columns: Mapping[str, npt.ArrayLike], phases: list[str] | None, source: str,
            robot: RobotModel, where: str = "recording") -> Recording:
    """A :class:`Recording` of times (K,) and joint columns by name (K,) each, or a refusal naming the row
    or column (see the module docstring); ``robot`` is the machine whose ranges are checked."""
    where = where if where.startswith("recording") else f"recording {where}"
    t = np.asarray(t, float)
    for name in columns:
        if name not in MACHINE_JOINT_NAMES:
            raise RequestError(f"{where}: unknown joint {name!r} (column q_{name}), expected some of "
                               f"{', '.join(MACHINE_JOINT_NAMES)}")
    joints = MACHINE_JOINT_NAMES if SWING_JOINT in columns else JOINT_NAMES
    for name in joints:
        if name not in columns:
            raise RequestError(f"{where}: joint {name} missing (no column q_{name}); a recording holds "
                               f"{', '.join(JOINT_NAMES)}, and {SWING_JOINT} for the machine")
    q = np.column_stack([np.asarray(columns[name], float) for name in joints])
    if len(t) < 2:
        raise RequestError(f"{where}: {len(t)} sample(s), a run needs at least {MIN_DURATION_S:g} s of them")
    for label, values in (("t", t[:, None]), *((f"q_{n}", q[:, [j]]) for j, n in enumerate(joints))):
        bad = np.flatnonzero(~np.isfinite(values[:, 0]))
        if len(bad):
            raise RequestError(f"{where}: column {label}, row {bad[0]}: {values[bad[0], 0]} is not a finite number")
    steps = np.diff(t)
    back = np.flatnonzero(steps <= 0)
    if len(back):
        k = int(back[0]) + 1
        raise RequestError(f"{where}: column t, row {k}: time {t[k]:.6g} s is not after the previous row's "
                           f"{t[k - 1]:.6g} s (time must strictly increase)")
    duration = float(t[-1] - t[0])
    if duration < MIN_DURATION_S:
        raise RequestError(f"{where}: {duration:.3g} s long, shorter than the {MIN_DURATION_S:g} s a run needs")
    if duration > MAX_DURATION_S:
        raise RequestError(f"{where}: {duration:.6g} s long, longer than the {MAX_DURATION_S:g} s (an hour) scored")
    rate = (len(t) - 1) / duration
    if rate < MIN_RATE_HZ:
        raise RequestError(f"{where}: {rate:.3g} Hz on average, below the {MIN_RATE_HZ:g} Hz the smoothing needs")
    gap = int(np.argmax(steps))
    if steps[gap] > MAX_GAP_S:
        raise RequestError(f"{where}: column t, row {gap + 1}: {steps[gap]:.3g} s since the previous row, "
                           f"a gap over {MAX_GAP_S:g} s")
    names = robot.joint_names
    for j, name in enumerate(joints):
        i = names.index(name)
        lo, hi = robot.limits.lower[i] - RANGE_TOLERANCE_RAD, robot.limits.upper[i] + RANGE_TOLERANCE_RAD
        out = np.flatnonzero((q[:, j] < lo) | (q[:, j] > hi))
        if len(out):
            k = int(out[0])
            raise RequestError(f"{where}: column q_{name}, row {k}: {q[k, j]:.6g} rad is outside its range "
                               f"[{robot.limits.lower[i]:.6g}, {robot.limits.upper[i]:.6g}] rad")
    labels = None if phases is None else _checked_phases(phases, where)
    return Recording(t, q, joints, labels, source)


def _checked_phases(phases: list[str], where: str) -> tuple[str, ...]:
    """The phase column: known names, each one contiguous run, in the cycle's order."""
    runs: list[str] = []
    for k, name in enumerate(phases):
        if name not in PHASE_NAMES:
            raise RequestError(f"{where}: column phase, row {k}: {shorten(name)} is not one of {', '.join(PHASE_NAMES)}")
        if not runs or runs[-1] != name:
            if name in runs:
                raise RequestError(f"{where}: column phase, row {k}: {name!r} again after "
                                   f"{runs[-1]!r} (each phase is one run of rows)")
            if runs and PHASE_NAMES.index(name) < PHASE_NAMES.index(runs[-1]):
                raise RequestError(f"{where}: column phase, row {k}: {name!r} after {runs[-1]!r} "
                                   f"(phases run {' → '.join(PHASE_NAMES)})")
            runs.append(name)
    return tuple(phases)
