"""An operator's run scored against the fastest the machine could have done the same path.

The run's own path (the bucket tip and pitch by forward kinematics of the recorded joints,
smoothed as :mod:`workbench.scoring.run_motion` says) is planned rest to rest, phase by phase
(:mod:`workbench.scoring.phases`; a phase in pieces where the machine stopped and turned back), through
waypoints taken from it (:mod:`workbench.scoring.followed_path`),
with the scenario's payload (the return leg empty, as in a loading cycle), limits and η₁. The
scene is left out of these plans, since the path is the operator's and the optimum follows it:
the run's clearance from the scene is measured and reported instead. So the time lost is the
operator's timing alone. The optimum on the scenario's own waypoints prices the path chosen.

A task that cuts soil scores a run that starts with its dig (:mod:`workbench.scoring.phases`). The
run's joint loads in the dig hold the soil's resistance and the bucket filling along the run's own
cut; the loaded leg and the dump carry the scenario's payload and that fill, and the optimum of each
phase is planned with the same loads (its dig on the scene's ground alone, where the soil is).

The report (:meth:`Score.document`, format :data:`SCORE_FORMAT`) holds the times per phase,
the limits the run broke, the energies, RMS jerk, clearance, tonnes per hour and energy per
tonne of run and optimum, the path's reproduction error and the request used. The score is
``100 · T* / T − PENALTY · V``, clipped to 0–100: T* the optimum's time, T the run's, V the
number of distinct limits broken (a kind on a joint, cylinder or the pump, or an obstacle
come too close to).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from workbench.model.hydraulic_state import hydraulic_state
from workbench.model.kinematics import PlanarArm, machine_tip_pose, tip_pose
from workbench.model.robot import RobotModel, has_swing, machine_of, planar_arm_of
from workbench.model.soil import SoilCut
from workbench.planner.objective import energy_measures
from workbench.planner.outcome import PlanOutcome, PlanStatus
from workbench.planner.pipeline import plan
from workbench.planner.trajectory import Samples
from workbench.scoring.followed_path import FollowedPath, curve_through, deviation, follow
from workbench.scoring.phases import DIG_PHASE, LateDig, Phase, found_phases, labelled_phases, turning_points
from workbench.scoring.recording import Recording, UniformRun, uniform
from workbench.scoring.run_motion import (
    FINDING_TOLERANCE,
    POLYORDER,
    WINDOWS_S,
    Carried,
    Finding,
    RunMotion,
    findings,
    rms,
    run_motion,
    smoothed,
)
from workbench.task.clearance import STEP_M, ClearanceReport, clearance_of_configurations
from workbench.task.curves import PathError
from workbench.task.request import PlanRequest
from workbench.task.spatial_path import MIN_SWING_RADIUS_M
from workbench.task.worksite import Scene

SCORE_FORMAT = "excavator-workbench/score@1"
PENALTY = 5.0
"""Points off the score per distinct limit broken."""
MIN_PHASE_LENGTH_M = 0.01
"""A phase (or a piece of one) whose path is shorter than this (m, the length measure of
:mod:`workbench.scoring.followed_path`) did not move: its optimum takes no time."""
SCORE_FORMULA = f"clip(100 * optimal_time_s / operator_time_s - {PENALTY:g} * distinct_limits_broken, 0, 100)"


EDGE_MARGIN_RAD = 0.005
"""The path to plan on is the tip's with every joint kept this far inside its range (rad): a joint held at its end
stop would otherwise put the curve through the poses (a spline) a little beyond the range, which no plan reaches.
The path's distance from the run is measured against the recorded poses, so it shows in the report."""


class ScoreError(ValueError):
    """The optimum of a phase could not be planned; ``exit_code`` as ``workbench plan``'s."""

    def __init__(self, message: str, exit_code: int):
        super().__init__(message)
        self.exit_code = exit_code


@dataclass(frozen=True)
class PhaseScore:
    """One phase of the run beside its optimum.

    Attributes:
        phase: where it is in the run.
        start_s, end_s: its time in the run (s from the run's start).
        payload_kg: what the bucket carries in it.
        followed: the waypoints of each piece the optimum was planned through (a phase is one piece, or
            several where the machine stopped and turned back; none if it did not move).
        path_error_m: largest distance of the recorded tip (unsmoothed) from the planned curves (m).
        outcomes: the optimum's plan of each piece.
        run_energies, optimum_energies: every energy measure (``effort``, ``torque`` in s, ``hydraulic_j``).
    """

    phase: Phase
    start_s: float
    end_s: float
    payload_kg: float
    followed: tuple[FollowedPath, ...]
    path_error_m: float
    outcomes: tuple[PlanOutcome, ...]
    run_energies: dict[str, float]
    optimum_energies: dict[str, float]

    @property
    def operator_time_s(self) -> float:
        return self.end_s - self.start_s

    @property
    def optimal_time_s(self) -> float:
        return float(sum(o.time_s for o in self.outcomes))

    def optimum_samples(self) -> list[Samples]:
        """The optimum's samples of each piece, each on its own clock."""
        return [o.samples for o in self.outcomes if o.samples is not None]


@dataclass(frozen=True)
class Score:
    """A scored run (see the module docstring).

    Attributes:
        request: the request the optimum was planned with (the scenario, η₁, payload, limits).
        recording: the run as read.
        run: the run on its uniform clock.
        robot: the model of the run (the arm, or the machine with its swing).
        motion: the run's smoothed motion, torques and hydraulics.
        carried: what the bucket carried at each sample (the payload, and in a dig the soil).
        phases: each phase beside its optimum.
        findings: the limits the run broke.
        clearance: the run's clearance from the scene, or None without a scene.
        scenario_outcome: the optimum on the scenario's own waypoints, or None if not planned (not asked
            for, or a task of the other form: the arm's alone against a run with the swing, or the reverse).
    """

    request: PlanRequest
    recording: Recording
    run: UniformRun
    robot: RobotModel
    motion: RunMotion
    carried: Carried
    phases: tuple[PhaseScore, ...]
    findings: tuple[Finding, ...]
    clearance: ClearanceReport | None
    scenario_outcome: PlanOutcome | None

    @property
    def operator_time_s(self) -> float:
        return float(self.run.t[-1])

    @property
    def optimal_time_s(self) -> float:
        return sum(p.optimal_time_s for p in self.phases)

    @property
    def time_lost_s(self) -> float:
        return self.operator_time_s - self.optimal_time_s

    @property
    def loaded_kg(self) -> float:
        """What the bucket carried to the dump (kg): the loaded phase's payload, else the scenario's."""
        return next((p.payload_kg for p in self.phases if p.phase.name == "loaded"), self.request.payload_kg)

    @property
    def broken_limits(self) -> int:
        """Distinct limits broken: (kind, name) of the findings and the obstacles come too close to."""
        near = set() if self.clearance is None else {c.obstacle for c in self.clearance.violations}
        return len({(f.kind, f.name) for f in self.findings}) + len(near)

    @property
    def score(self) -> float:
        timing = 100.0 * self.optimal_time_s / self.operator_time_s
        return float(np.clip(timing - PENALTY * self.broken_limits, 0.0, 100.0))

    def optimum_samples(self) -> list[Samples]:
        """The optimum's samples of every piece of every phase, in order, each on its own clock."""
        return [sm for p in self.phases for sm in p.optimum_samples()]

    def document(self) -> dict:
        """The report as a JSON-ready dict (format :data:`SCORE_FORMAT`)."""
        names = list(self.robot.joint_names)
        run_total = _summed([p.run_energies for p in self.phases])
        optimum_total = _summed([p.optimum_energies for p in self.phases])
        tonnes = self.loaded_kg / 1000.0
        cycle = tonnes > 0 and any(p.phase.name == "loaded" for p in self.phases)
        outcome = next((o for p in self.phases for o in p.outcomes), None)
        clearance_violations = [] if self.clearance is None else [
            {"joint": c.part, "kind": "clearance", "t_s": c.s * self.operator_time_s, "ratio": None,
             "obstacle": c.obstacle, "clearance_m": c.clearance_m, "margin_m": self.clearance.margin_m}
            for c in self.clearance.violations]
        scenario = None
        if self.scenario_outcome is not None:
            so = self.scenario_outcome
            scenario = {"status": so.status.value, "message": so.message,
                        "time_s": so.time_s if so.ok else None,
                        "path_choice_cost_s": self.optimal_time_s - so.time_s if so.ok else None}
        return {
            "format": SCORE_FORMAT,
            "operator_time_s": self.operator_time_s,
            "optimal_time_s": self.optimal_time_s,
            "time_lost_s": self.time_lost_s,
            "time_lost_fraction": self.time_lost_s / self.optimal_time_s if self.optimal_time_s > 0 else None,
            "score": self.score,
            "score_formula": SCORE_FORMULA,
            "fill_kg": self.carried.fill_kg,
            "phases": [{
                "name": p.phase.name,
                "start_s": p.start_s,
                "end_s": p.end_s,
                "operator_time_s": p.operator_time_s,
                "optimal_time_s": p.optimal_time_s,
                "time_lost_s": p.operator_time_s - p.optimal_time_s,
                "payload_kg": p.payload_kg,
                "found_by": p.phase.source,
                "pieces": len(p.outcomes),
                "waypoints": sum(len(f.waypoints) for f in p.followed),
                "path_error_mm": 1000.0 * p.path_error_m,
                "optimum_verified": all(o.ok for o in p.outcomes) if p.outcomes else None,
                "energies": {"run": _plain(p.run_energies), "optimum": _plain(p.optimum_energies)},
            } for p in self.phases],
            "violations": sorted([f.as_dict() for f in self.findings] + clearance_violations, key=lambda v: v["t_s"]),
            "energies": {"run": _plain(run_total), "optimum": _plain(optimum_total),
                         "units": {"effort": "s", "torque": "s", "hydraulic_j": "J"}},
            "energy_per_tonne": None if not cycle else {
                "run": _plain({k: v / tonnes for k, v in run_total.items()}),
                "optimum": _plain({k: v / tonnes for k, v in optimum_total.items()})},
            "tonnes_per_hour": None if not cycle else {
                "run": tonnes * 3600.0 / self.operator_time_s,
                "optimum": tonnes * 3600.0 / self.optimal_time_s if self.optimal_time_s > 0 else None},
            "rms_jerk": {"joint_names": names, "run": rms(self.motion.qddd, self.motion.t).tolist(),
                         "optimum": _optimum_rms_jerk(self.optimum_samples(), len(names))},
            "least_clearance_m": None if self.clearance is None or not math.isfinite(self.clearance.least)
            else self.clearance.least,
            "path_error_mm": max(1000.0 * p.path_error_m for p in self.phases),
            "scenario_optimum": scenario,
            "recording": {"source": self.recording.source, "joint_names": list(self.recording.joint_names),
                          "samples": int(len(self.recording.t)), "rate_hz": self.recording.rate_hz,
                          "duration_s": self.recording.duration_s},
            "smoothing": {"method": "savitzky-golay", "polyorder": POLYORDER,
                          "window_s": dict(zip(("q", "velocity", "acceleration", "jerk"), WINDOWS_S)),
                          "finding_tolerance": FINDING_TOLERANCE},
            "limits": None if outcome is None or outcome.limits is None else
            {"joint_names": list(outcome.robot.joint_names) if outcome.robot else names, **outcome.limits.as_dict()},
            "request": self.request.to_dict(),
        }


def _plain(energies: dict[str, float]) -> dict[str, float | None]:
    return {k: float(v) if math.isfinite(v) else None for k, v in energies.items()}


def _summed(parts: list[dict[str, float]]) -> dict[str, float]:
    keys = parts[0].keys() if parts else ()
    return {k: float(sum(p.get(k, 0.0) for p in parts)) for k in keys}


def _optimum_rms_jerk(samples: list[Samples], n: int) -> list[float] | None:
    """RMS jerk (n,) of the optimum's phases one after another on one clock (each from the previous one's last
    pose at rest), its jerk smoothed as the run's is, so that the two compare."""
    if not samples:
        return None
    q = np.concatenate([samples[0].q] + [s.q[1:] for s in samples[1:]])
    rate = samples[0].rate_hz
    t = np.arange(len(q)) / rate
    return rms(smoothed(t, q, rate)[3], t).reshape(n).tolist()


def run_robot(recording: Recording, arm: RobotModel) -> RobotModel:
    """The model a recording is of: the arm, or (with the swing) the machine it swings on."""
    return machine_of(arm) if recording.spatial else arm


def tip_poses(robot: RobotModel, q: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """``(x, z, pitch)`` (K, 3) of the arm or ``(x, y, z, pitch)`` (K, 4) of the machine for q (K, n)."""
    return machine_tip_pose(robot, q) if has_swing(robot) else tip_pose(robot, q)


def bucket_length(robot: RobotModel) -> float:
    """The bucket's length ρ (m), pivot to tip, that weighs the pitch in the planner's curve."""
    arm = planar_arm_of(robot) if has_swing(robot) else robot
    return float(np.linalg.norm(PlanarArm.from_robot(arm).vectors[2]))


def phases_of(run: UniformRun, motion: RunMotion, robot: RobotModel, cut: SoilCut | None = None) -> list[Phase]:
    """The run's phases: its phase column's, else those found from the motion (with a dig where the teeth
    are in the soil of ``cut`` in the run's first motion).

    Raises:
        ScoreError: the teeth are in the soil, but not in the run's first motion.
    """
    if run.phases is not None:
        return labelled_phases(run.phases)
    pitch = tip_poses(robot, motion.q)[:, -1]
    swing = motion.q[:, 0] if has_swing(robot) else None
    in_soil = None if cut is None else cut.depth_m(robot, motion.q) > 0.0
    try:
        return found_phases(motion.qd, robot.limits.velocity, swing, pitch, in_soil)
    except LateDig as late:
        raise ScoreError(f"the bucket's teeth enter the soil at {run.t[late.sample]:.2f} s of the run, after its first "
                         f"motion: a run of a task that cuts soil is scored from the start of its dig",
                         PlanStatus.INVALID_INPUT.exit_code) from None


def score_run(recording: Recording, request: PlanRequest, arm: RobotModel, backend: str = "banded",
              with_scenario: bool = True) -> Score:
    """Score ``recording`` against the optimum on its own path under ``request`` (see the module docstring).

    Args:
        recording: the checked run (:func:`~workbench.scoring.recording.read_recording`).
        request: the scenario with the command's overrides, validated: its payload, η₁, limits,
            grid and scene are used; its waypoints only for the optimum on them.
        arm: the planar arm (``load_robot()``); the machine is made from it for a run with the swing.
        backend: the convex solver.
        with_scenario: also plan the optimum on the request's own waypoints (when they are of the
            recording's form: the arm's ``(x, z, pitch)`` for three joints, the machine's for four).

    Raises:
        ScoreError: a phase's optimum could not be planned (the message names the phase), or the task cuts
            soil.
    """
    robot = run_robot(recording, arm)
    run = uniform(recording)
    cut = request.soil_cut
    draft = run_motion(robot, run.t, run.q, run.rate_hz, Carried(np.full(len(run.t), request.payload_kg)))
    phases = phases_of(run, draft, robot, cut)
    carried = Carried.of(robot, request.payload_kg, draft.q, phases, cut)
    motion = draft if carried.dig is None and (carried.payload_kg == request.payload_kg).all() else \
        run_motion(robot, run.t, run.q, run.rate_hz, carried)
    inside = np.clip(motion.q, robot.limits.lower + EDGE_MARGIN_RAD, robot.limits.upper - EDGE_MARGIN_RAD)
    poses = tip_poses(robot, inside)
    raw_poses = tip_poses(robot, run.q)
    if has_swing(robot):
        _check_swing_radius(poses, run.t)
    rho = bucket_length(robot)
    base = request.updated(dump_waypoint=None, dig_waypoint=None, scene=None, soil="none")
    dig_base = base if cut is None or request.scene is None else \
        request.updated(dump_waypoint=None, dig_waypoint=None, scene=Scene(ground=request.scene.ground))
    speed = (np.abs(motion.qd) / robot.limits.velocity).max(axis=1)
    way = poses * np.append(np.ones(poses.shape[1] - 1), rho)
    legs: list[tuple[Phase, float, list[tuple[int, int, FollowedPath, PlanRequest]]]] = []
    for p in phases:
        mass = float(carried.payload_kg[p.end])
        bounds = [p.start, *turning_points(speed, motion.qd, robot.limits.velocity, way, p, run.rate_hz), p.end]
        pieces = []
        for a, b in zip(bounds[:-1], bounds[1:]):
            try:
                path = follow(poses[a : b + 1], rho)
            except PathError as exc:
                raise ScoreError(f"the {p.name} phase ({run.t[a]:.2f}–{run.t[b]:.2f} s of the run) gives no path to "
                                 f"plan on: {exc}", PlanStatus.UNREACHABLE.exit_code) from None
            if path.length[-1] >= MIN_PHASE_LENGTH_M:
                waypoints = tuple(tuple(float(v) for v in w) for w in path.waypoints)
                leg = (dig_base if p.name == DIG_PHASE else base).updated(waypoints=waypoints,
                                                                          payload_kg=carried.start_kg(a))
                pieces.append((a, b, path, leg))
        legs.append((p, mass, pieces))
    moving = [leg for _, _, pieces in legs for *_, leg in pieces]
    shared = _shared_reference(moving, arm, backend) if moving and request.reference_time_s is None else None
    scored = []
    for p, mass, pieces in legs:
        outcomes, errors = [], [0.0]
        for a, b, path, leg in pieces:
            if shared is not None:
                leg = leg.updated(reference_time_s=shared[0], reference_energy=shared[1])
            outcome = plan(leg, arm, backend=backend)
            if not outcome.ok:
                raise ScoreError(f"the optimum of the {p.name} phase ({run.t[a]:.2f}–{run.t[b]:.2f} s of the run) "
                                 f"could not be planned: {outcome.status.value}: {outcome.message}",
                                 outcome.status.exit_code)
            outcomes.append(outcome)
            errors.append(float(deviation(curve_through(path.waypoints, rho), raw_poses[a : b + 1])[0].max()))
        run_energies = _run_energies(robot, motion, slice(p.start, p.end + 1), carried)
        optimum_energies = _summed([dict(o.energies) for o in outcomes]) or {k: 0.0 for k in run_energies}
        scored.append(PhaseScore(p, float(run.t[p.start]), float(run.t[p.end]), mass,
                                 tuple(path for _, _, path, _ in pieces), max(errors), tuple(outcomes), run_energies,
                                 optimum_energies))
    first = next((o for s in scored for o in s.outcomes), None)
    found: list[Finding] = []
    if first is not None and first.limits is not None and first.robot is not None:
        circuit = first.robot.pump_circuit
        found = findings(robot, motion, first.limits, "compensated" if request.gravity == "compensated" else "included",
                         carried, circuit, first.power_w if request.hydraulics else None,
                         check_jerk=request.jerk, check_effort=not request.ignore_torque)
    clearance = None if request.scene is None else _run_clearance(robot, request, motion, phases, poses)
    scenario = None
    if with_scenario and request.spatial == recording.spatial:  # the same task: the arm's, or the machine's
        scenario = plan(request, arm, backend=backend)
    return Score(request, recording, run, robot, motion, carried, tuple(scored), tuple(found), clearance, scenario)


def _check_swing_radius(poses: npt.NDArray[np.float64], t: npt.NDArray[np.float64]) -> None:
    """Refuse a run whose bucket tip (poses (K, 4), at times t (K,) s) comes nearer the swing axis than the
    machine's paths may: there the swing angle of the path is undefined."""
    r = np.hypot(poses[:, 0], poses[:, 1])
    near = np.flatnonzero(r < MIN_SWING_RADIUS_M)
    if len(near):
        k = int(near[np.argmin(r[near])])
        raise ScoreError(f"the run's bucket tip passes {r[k]:.3f} m from the swing axis ({t[near[0]]:.2f}–"
                         f"{t[near[-1]]:.2f} s of the run, nearest at {t[k]:.2f} s); a path about the swing axis keeps "
                         f"{MIN_SWING_RADIUS_M:g} m from it, so no optimum can be planned on this one",
                         PlanStatus.UNREACHABLE.exit_code)


def _shared_reference(legs: list[PlanRequest], arm: RobotModel, backend: str) -> tuple[float, float] | None:
    """ΣT_ref, ΣE_ref of the legs' task references (one objective over the whole run, as a loading
    cycle's legs share), or None if a leg has none (its plan then says why)."""
    from workbench.planner.cycle import cycle_reference

    return cycle_reference(tuple(legs), machine_of(arm) if legs[0].spatial else arm, backend)


def _run_energies(robot: RobotModel, motion: RunMotion, rows: slice, carried: Carried) -> dict[str, float]:
    """Every energy measure of the run over the samples ``rows`` of one phase, with what its last sample
    carries (in the dig, the soil along the phase)."""
    t, q, qd, qdd = motion.t[rows], motion.q[rows], motion.qd[rows], motion.qdd[rows]
    dynamics = carried.dynamics_to(robot, range(len(motion.t))[rows][-1])
    tau = dynamics.inverse_dynamics(q, qd, qdd)
    samples = Samples(t, q, qd, qdd, motion.qddd[rows], tau, 1.0 / float(motion.t[1] - motion.t[0]))
    circuit = robot.pump_circuit
    hydraulic = None if circuit is None else hydraulic_state(circuit, q, qd, tau)
    return energy_measures(samples, math.inf, robot, dynamics, hydraulic)


def _run_clearance(robot: RobotModel, request: PlanRequest, motion: RunMotion, phases: list[Phase],
                   poses: npt.NDArray[np.float64]) -> ClearanceReport:
    """The run's clearance from the request's scene, on its samples thinned to one per :data:`STEP_M` of the
    bucket tip's travel (the arm's point that moves most); a contact's ``s`` is its share of the run's time."""
    if request.scene is None:
        raise ValueError("no scene")
    travel = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(poses[:, :-1], axis=0), axis=1))])
    keep = np.unique(np.concatenate([np.searchsorted(travel, np.arange(0.0, travel[-1], STEP_M)), [len(travel) - 1]]))
    segment = np.zeros(len(motion.t), int)
    for i, p in enumerate(phases):
        segment[p.start : p.end + 1] = i
    t = motion.t
    return clearance_of_configurations(robot, request.scene, motion.q[keep], segment[keep], t[keep] / t[-1])

