"""A run split into the legs the planner plans: ``dig``, ``loaded``, ``dump``, ``return`` (or one ``path``).

From a ``phase`` column (or a trajectory file's legs), each run of one name is a phase, and a
phase starts at its first sample. Otherwise the phases are found from the motion itself:

- **rests**: stretches where every joint moves slower than :data:`REST_SPEED` of its velocity
  limit; a rest inside the run (not at either end) is where one motion ends and the next begins;
- a run whose bucket teeth are in the soil during its first motion (before its first rest) starts
  with a **dig**, up to the first rest after the teeth leave the soil; the rest of the run is split
  as below;
- a run **with the swing** that turns through at least :data:`MIN_CYCLE_SWING_RAD` is a loading
  cycle: its **dump** is the motion between two rests in which the bucket opens most (its pitch
  rises by at least :data:`MIN_DUMP_OPENING_RAD`) while the swing stands near its far end
  (within a quarter of the swing's range of its farthest point from the start, and turning by
  less than a quarter of the range); before it the **loaded** leg, after it the **return** leg.
  Without such a motion (the bucket opened on the move), the cycle is split where the **swing
  reverses**, at its farthest point from the start, into ``loaded`` and ``return``;
- anything else is one phase, ``path``.

Inside a phase, a rest after which the bucket turns back (:func:`turning_points`) splits the phase's
optimum into pieces planned rest to rest: a reversal needs a stop, and the planner's curve would
round it off. A hold that goes on the same way leaves the phase one piece.

Two phases meet in the middle of the stillest stretch of the rest between them (where two legs
planned rest to rest meet; the time of a hold between them is shared); the first phase starts at the run's first sample and the last ends at its last, so the
phases' times add up to the run's.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

REST_SPEED = 0.02
"""A joint rests below this share of its velocity limit."""
MIN_CYCLE_SWING_RAD = np.radians(20.0)
MIN_DUMP_OPENING_RAD = 0.3
SINGLE_PHASE = "path"
DIG_PHASE = "dig"
EMPTY_PHASES = ("return",)
"""Phases the bucket travels empty (the load was tipped out in the dump)."""
TURN_WINDOW_S = 0.5
"""How far either side of a rest the way in and the way on are taken (s)."""
STILL_SPEED = 0.002
"""Standing still: below this share of every joint's velocity limit."""


class LateDig(ValueError):
    """The bucket's teeth enter the soil at sample ``sample``, after the run's first motion."""

    def __init__(self, sample: int):
        super().__init__(f"the teeth enter the soil at sample {sample}, after the run's first motion")
        self.sample = sample


@dataclass(frozen=True)
class Phase:
    """One leg of the run.

    Attributes:
        name: ``dig``, ``loaded``, ``dump``, ``return`` or ``path``.
        start, end: first and last sample index (the end is the next phase's start).
        source: how it was found: ``phase column``, ``soil`` (the dig: the teeth in the soil), ``rests``,
            ``swing reversal`` or ``single path``.
    """

    name: str
    start: int
    end: int
    source: str


def rests(qd: npt.NDArray[np.float64], velocity_limit: npt.NDArray[np.float64]) -> list[tuple[int, int]]:
    """(first, last) sample of each rest of the smoothed velocities qd (K, n) under limits (n,)."""
    still = (np.abs(qd) / velocity_limit).max(axis=1) < REST_SPEED
    edges = np.diff(np.concatenate([[0], still.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(edges == 1).tolist(), (np.flatnonzero(edges == -1) - 1).tolist()))


def labelled_phases(labels: tuple[str, ...]) -> list[Phase]:
    """The phases of a per-sample phase column (K,): each run of one name, from its first sample."""
    starts = [0] + [k for k in range(1, len(labels)) if labels[k] != labels[k - 1]]
    ends = starts[1:] + [len(labels) - 1]
    return [Phase(labels[a], a, b, "phase column") for a, b in zip(starts, ends)]


def meeting(speed: npt.NDArray[np.float64], first: int, last: int) -> int:
    """Where two motions meet in the rest ``first``…``last`` (sample indices) of the normalised speed (K,):
    the middle of its stillest stretch, from the first to the last sample below :data:`STILL_SPEED` (two
    legs planned rest to rest meet in the middle of it, a hold is shared by the phases on either side),
    or, if none is that still, its stillest sample."""
    rest = speed[first : last + 1]
    still = np.flatnonzero(rest < STILL_SPEED)
    if len(still):
        return first + int(still[0] + still[-1]) // 2
    return first + int(np.argmin(rest))


def found_phases(qd: npt.NDArray[np.float64], velocity_limit: npt.NDArray[np.float64],
                 swing: npt.NDArray[np.float64] | None, pitch: npt.NDArray[np.float64],
                 in_soil: npt.NDArray[np.bool_] | None = None) -> list[Phase]:
    """The phases found from the motion (see the module docstring).

    Args:
        qd: (K, n) smoothed joint velocities (rad/s).
        velocity_limit: (n,) the joints' velocity limits (rad/s).
        swing: (K,) the swing angle (rad), or None for the arm alone.
        pitch: (K,) the bucket's pitch (rad), rising as the bucket opens.
        in_soil: (K,) whether the bucket's teeth are below the soil's surface, or None for a task
            without soil.

    Raises:
        LateDig: the teeth are in the soil, but not in the run's first motion (a dig is scored from its
            start).
    """
    last = len(qd) - 1
    speed = (np.abs(qd) / velocity_limit).max(axis=1)
    cuts = [meeting(speed, a, b) for a, b in rests(qd, velocity_limit) if a > 0 and b < last]
    start = 0 if in_soil is None else dig_end(in_soil, cuts, last)
    if start == last:
        return [Phase(DIG_PHASE, 0, last, "soil")]
    dig = [Phase(DIG_PHASE, 0, start, "soil")] if start else []
    return dig + _carrying_phases(swing, pitch, [c for c in cuts if c > start], start, last)


def dig_end(in_soil: npt.NDArray[np.bool_], cuts: list[int], last: int) -> int:
    """The sample at which the run's dig ends (0: the run has none): the first of the rests ``cuts`` after the
    teeth, in the soil (``in_soil`` (K,)) during the first motion, leave it, or ``last``."""
    inside = np.flatnonzero(in_soil)
    if not len(inside):
        return 0
    first = int(inside[0])
    if cuts and first > cuts[0]:
        raise LateDig(first)
    out = np.flatnonzero(~in_soil[first:])
    left = last if not len(out) else first + int(out[0])
    return next((c for c in cuts if c >= left), last)


def _carrying_phases(swing: npt.NDArray[np.float64] | None, pitch: npt.NDArray[np.float64], cuts: list[int],
                     start: int, last: int) -> list[Phase]:
    """The phases of samples ``start``…``last`` that carry the load and return (see the module docstring), split
    at the rests ``cuts`` inside them."""
    if swing is None or np.ptp(swing[start:]) < MIN_CYCLE_SWING_RAD:
        return [Phase(SINGLE_PHASE, start, last, "single path")]
    away = np.abs(swing - swing[start])
    far = float(away[start:].max())
    bounds = [start, *cuts, last]
    best, opening = None, MIN_DUMP_OPENING_RAD
    for a, b in zip(bounds[:-1], bounds[1:]):
        rise = float(pitch[b] - pitch[a])
        near_far_end = away[a : b + 1].min() >= 0.75 * far
        turn = float(np.ptp(swing[a : b + 1]))
        if rise >= opening and near_far_end and turn < 0.25 * far:
            best, opening = (a, b), rise
    if best is not None:
        a, b = best
        legs = [("loaded", start, a), ("dump", a, b), ("return", b, last)]
        return [Phase(name, s, e, "rests") for name, s, e in legs if e > s]
    k = start + int(np.argmax(away[start:]))
    if start < k < last:
        return [Phase("loaded", start, k, "swing reversal"), Phase("return", k, last, "swing reversal")]
    return [Phase(SINGLE_PHASE, start, last, "single path")]


def turning_points(speed: npt.NDArray[np.float64], qd: npt.NDArray[np.float64], velocity_limit: npt.NDArray[np.float64],
                   way: npt.NDArray[np.float64], phase: Phase, rate_hz: float) -> list[int]:
    """Where the machine stopped and turned back inside ``phase``: the meeting point (:func:`meeting`) of each
    rest inside it after which the bucket's way on is more than 90° from its way in (over
    :data:`TURN_WINDOW_S` either side). The optimum must stop there too, so the phase is planned in pieces.

    Args:
        speed: (K,) the normalised speed (the largest share of a joint's velocity limit).
        qd: (K, n) smoothed joint velocities; velocity_limit: (n,) their limits.
        way: (K, d) the bucket's pose as a point in which distance is the planner's length measure
            (position, and the pitch times the bucket's length).
        phase: the phase; rate_hz: the samples' rate.
    """
    span = max(1, int(round(TURN_WINDOW_S * rate_hz)))
    cuts = []
    for a, b in rests(qd[phase.start : phase.end + 1], velocity_limit):
        a, b = a + phase.start, b + phase.start
        if a <= phase.start or b >= phase.end:
            continue
        before = way[a] - way[max(phase.start, a - span)]
        after = way[min(phase.end, b + span)] - way[b]
        size = np.linalg.norm(before) * np.linalg.norm(after)
        if size > 0 and float(before @ after) < 0.0:
            cuts.append(meeting(speed, a, b))
    return cuts
