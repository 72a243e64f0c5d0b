"""A plan outcome → the arrays the scene, plots and playback draw (numpy only, no viser).

Built once per result on the replanner's worker thread, so GUI callbacks and the
playback clock only index arrays. Every plan of the workbench is the four-joint
machine's (swing, boom, arm, bucket); a waypoint ``(x, y, z, pitch)`` lies at
``(x, y, z)`` in the base frame, its pitch in the arm's plane swung to atan2(y, x).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from workbench.model.kinematics import PlanarArm, bucket_point
from workbench.model.robot import JointLimits, RobotModel, has_swing, machine_of, planar_arm_of
from workbench.model.spatial_dynamics import SpatialDynamics
from workbench.outputs.cylinder_look import pressure_fractions, world_pins
from workbench.planner.cycle import leg_firsts
from workbench.planner.outcome import CycleOutcome, PlanOutcome, leg_rows

PATH_POINTS = 240
"""Points of the bucket-tip polyline (of each leg of a loading cycle)."""

PLOT_KINDS = ("velocity", "acceleration", "jerk", "effort")

BINDING_RATIO = 0.99
"""A limit binds at a sample where the value is at least this fraction of it."""

KIND_NAMES = {"velocity": "velocity", "acceleration": "acceleration", "jerk": "jerk", "effort": "torque"}

FAULT_POINTS = 60
"""Points of the polyline that marks a refused segment of the path."""


def task_to_world(waypoints: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """Task points (W, 4) ``(x, y, z, pitch)`` (or (W, 3) ``(x, z, pitch)``, y = 0) → base-frame
    positions (W, 3) ``(x, y, z)`` (m)."""
    wp = np.atleast_2d(np.asarray(waypoints, float))
    if wp.shape[1] == 3:
        return np.stack([wp[:, 0], np.zeros(len(wp)), wp[:, 1]], axis=1)
    return wp[:, :3].copy()


POSITION_DECIMALS = 4
"""A waypoint position is kept to 0.1 mm (decimals of a metre): a gizmo's float32 pose carries noise below it
(a drag along z left y = 1.97e-31)."""
PITCH_DECIMALS = 4
"""A saved pitch is kept to 1e-4 rad (decimals of a radian), under the 0.01° a user can set."""


def world_to_task(position: npt.ArrayLike) -> tuple[float, float, float]:
    """A base-frame position (3,) → ``(x, y, z)`` (m) of a waypoint, to :data:`POSITION_DECIMALS`."""
    p = np.asarray(position, float)
    x, y, z = (round(float(v), POSITION_DECIMALS) + 0.0 for v in p[:3])  # + 0.0: no -0.0
    return x, y, z


def rounded_waypoint(waypoint: tuple[float, ...]) -> tuple[float, ...]:
    """A waypoint ``(x[, y], z, pitch)`` with its position to :data:`POSITION_DECIMALS` and its pitch to
    :data:`PITCH_DECIMALS` (what a scenario file holds)."""
    *position, pitch = (float(v) for v in waypoint)
    return (*(round(v, POSITION_DECIMALS) + 0.0 for v in position), round(pitch, PITCH_DECIMALS) + 0.0)


def bucket_length(robot: RobotModel) -> float:
    """Distance from the bucket joint to the teeth (m)."""
    arm = planar_arm_of(robot) if has_swing(robot) else robot
    return float(np.linalg.norm(PlanarArm.from_robot(arm).vectors[2]))


def swing_of(x: float, y: float) -> float:
    """Swing angle (rad) of a point (x, y) of the base frame: the azimuth of the arm's plane through it."""
    return float(np.arctan2(y, x)) if abs(x) + abs(y) > 1e-12 else 0.0


def pitch_segment(pitch: float, length: float, swing: float = 0.0) -> npt.NDArray[np.float64]:
    """(2, 3) segment from a waypoint back to where the bucket joint would be, relative to the waypoint.

    The bucket pitch is the angle of the bucket's x axis (joint → teeth) above the horizontal, in
    the arm's plane swung by ``swing`` (rad) about the vertical.
    """
    back = -length * np.array([np.cos(pitch) * np.cos(swing), np.cos(pitch) * np.sin(swing), np.sin(pitch)])
    return np.stack([np.zeros(3), back])


def _curve(path, points: int = PATH_POINTS, lo: float = 0.0, hi: float = 1.0) -> npt.NDArray[np.float64]:
    """(points, 3) base-frame polyline of a joint path's bucket-tip curve for s ∈ [lo, hi]."""
    return task_to_world(path.cartesian(np.linspace(lo, hi, points)))


def _leg_first_waypoints(outcome: PlanOutcome) -> tuple[int, ...]:
    """0-based first waypoint of each leg of ``outcome`` (one motion: ``(0,)``)."""
    return (0,) if outcome.request.dump_waypoint is None else leg_firsts(outcome.request)


def fault_segment(outcome: PlanOutcome) -> npt.NDArray[np.float64] | None:
    """(M, 3) base-frame polyline of the segment a refused plan names (``outcome.segment``), or None.

    On the planned curve when the outcome has one (a clearance refusal: the bucket or a link hits
    an obstacle there); else the straight line between the segment's two waypoints (the curve
    could not be made, e.g. a swing that would jump). For a loading cycle the curve is the failed
    leg's (the last of ``outcome.legs``), whose waypoints start at the leg's first.
    """
    k = outcome.segment
    wps = outcome.request.waypoints
    if k is None or not 0 <= k < len(wps) - 1:
        return None
    path = outcome.path
    first = 0
    if isinstance(outcome, CycleOutcome) and outcome.legs:
        firsts = _leg_first_waypoints(outcome)
        first = firsts[min(len(outcome.legs), len(firsts)) - 1]
        path = outcome.legs[-1].path
    cartesian = getattr(path, "cartesian", None)
    knots = getattr(cartesian, "waypoint_s", None)
    local = k - first
    if knots is not None and 0 <= local < len(knots) - 1:
        return _curve(path, FAULT_POINTS, float(knots[local]), float(knots[local + 1]))
    ends = task_to_world(np.asarray([wps[k], wps[k + 1]], float))
    return np.linspace(ends[0], ends[1], FAULT_POINTS)


@dataclass(frozen=True)
class PlanView:
    """What is drawn of one plan (of the four-joint machine: n = 4, swing first).

    Attributes:
        outcome: the plan (status OK, with samples).
        t: (K,) sample times (s), uniform at ``rate_hz`` (a loading cycle's legs on one clock).
        q: (K, n) joint angles (rad), for ``ViserUrdf.update_cfg``.
        tip: (K, 3) bucket-tip position in the base frame (m).
        paths: per leg (one for a single motion) the planned bucket-tip curve (M, 3) in the base frame (m).
        series: {kind: (K, n)} joint velocity (rad/s), acceleration (rad/s²),
            jerk (rad/s³) and torque (N·m; τ − g when gravity is compensated).
        limits: {kind: (n,)} the limits the plan respects, same kinds.
        duration: plan duration T (s); a cycle's: the cycle time.
        energy: the plan's energy measure (s, or J for the pump's).
        rate_hz: sample rate.
        preview: planned at the coarse grid while dragging.
        pins: (K, C, 2, 3) per sample and cylinder its (base, rod end) pins in the base frame (m),
            or None without a hydraulic model.
        pressure_fraction: (K, A) pressure / relief of each actuator the pump feeds (the swing motor,
            then the cylinders; a cylinder's the larger of cap and rod side).
        actuator_names: (A,) their names (``swing_motor``, ``boom_cylinder``, ...).
        hydraulic_percent: {"pressure" (K, A), "pump_flow" (K, 1), "pump_power" (K, 1)} in %
            of relief, of the pump's largest flow and of the available power (``outcome.power_w``,
            or the default work mode's when the plan had no hydraulic limits).
        ratios: {label: (K,)} per sample each limit the plan respects as a fraction of it
            (labels like ``bucket velocity``, ``pump power``), for :func:`binding_shares`.
    """

    outcome: PlanOutcome
    t: npt.NDArray[np.float64]
    q: npt.NDArray[np.float64]
    tip: npt.NDArray[np.float64]
    paths: tuple[npt.NDArray[np.float64], ...]
    series: dict[str, npt.NDArray[np.float64]]
    limits: dict[str, npt.NDArray[np.float64]]
    duration: float
    energy: float
    rate_hz: float
    preview: bool = False
    pins: npt.NDArray[np.float64] | None = None
    pressure_fraction: npt.NDArray[np.float64] | None = None
    actuator_names: tuple[str, ...] = ()
    hydraulic_percent: dict[str, npt.NDArray[np.float64]] | None = None
    ratios: dict[str, npt.NDArray[np.float64]] | None = None

    def index_at(self, t: float) -> int:
        """Index of the sample at time ``t`` (s), clamped to the plan."""
        return int(np.clip(round(t * self.rate_hz), 0, len(self.t) - 1))

    @property
    def path(self) -> npt.NDArray[np.float64]:
        """(M, 3) the whole bucket-tip curve (a cycle's legs one after the other: each starts where the last ends)."""
        return np.concatenate(self.paths)

    @property
    def start_q(self) -> npt.NDArray[np.float64]:
        return self.q[0]

    @property
    def end_q(self) -> npt.NDArray[np.float64]:
        return self.q[-1]


def _gravity_torque(outcome: PlanOutcome, robot: RobotModel, q: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """(K, n) g(q) on the plan's clock, each leg of a cycle with its own payload (the return leg's empty)."""
    zero = np.zeros_like(q)
    all_legs = outcome.legs if isinstance(outcome, CycleOutcome) else ()
    legs = [leg for leg in all_legs if leg.samples is not None]
    if not legs or len(legs) != len(all_legs):
        return SpatialDynamics(robot, outcome.request.payload_kg).inverse_dynamics(q, zero, zero)
    return np.concatenate([SpatialDynamics(robot, leg.request.payload_kg).inverse_dynamics(q[rows], zero[rows], zero[rows])
                           for leg, rows in zip(legs, leg_rows(legs))])


def plan_view(outcome: PlanOutcome, robot: RobotModel, preview: bool = False) -> PlanView:
    """The drawable arrays of a planned outcome (it must hold samples).

    ``robot``: the arm or the machine the workbench plans on; the plan is drawn on the model it
    was planned on (``outcome.robot``), which is the machine for every request of the workbench.
    """
    sm = outcome.samples
    if sm is None or outcome.path is None or outcome.limits is None:
        raise ValueError(f"nothing to draw: {outcome.message}")
    machine = outcome.robot if outcome.robot is not None else robot
    if sm.q.shape[1] == len(machine.joint_names) + 1:  # a planar model named for a four-joint plan
        machine = machine_of(machine)
    q = sm.q
    tip = bucket_point(machine, q, machine.tip)
    legs = ([leg.path for leg in outcome.legs if leg.path is not None] if isinstance(outcome, CycleOutcome)
            and outcome.legs else [outcome.path])
    paths = tuple(_curve(path) for path in legs)
    torque = sm.tau
    if outcome.request.gravity == "compensated":
        torque = torque - _gravity_torque(outcome, machine, q)
    series = {"velocity": sm.qd, "acceleration": sm.qdd, "jerk": sm.qddd, "effort": torque}
    limits: JointLimits = outcome.limits
    limit_arrays = {kind: np.asarray(getattr(limits, kind), float) for kind in PLOT_KINDS}
    labels = tuple(n.removesuffix("_joint") for n in machine.joint_names)
    req = outcome.request
    ratios: dict[str, npt.NDArray[np.float64]] = {}
    for kind in PLOT_KINDS:
        if (kind == "jerk" and not req.jerk) or (kind == "effort" and req.ignore_torque):
            continue
        per_joint = np.abs(series[kind]) / limit_arrays[kind]
        for j, name in enumerate(labels):
            ratios[f"{name} {KIND_NAMES[kind]}"] = per_joint[:, j]
    pins = percent = None
    names: tuple[str, ...] = ()
    model, hyd, circuit = machine.hydraulics, outcome.hydraulic, outcome.hydraulic_model
    if model is not None:
        pins = world_pins(model, q, has_swing(machine))
    fraction = pressure_fractions(outcome)
    if hyd is not None and circuit is not None and fraction is not None:
        pump = circuit.pump
        names = tuple(circuit.actuator_names)
        power = outcome.power_w if outcome.power_w is not None else pump.default_power_w
        percent = {
            "pressure": 100.0 * fraction,
            "pump_flow": 100.0 * hyd.pump_flow[:, None] / pump.max_flow_m3s,
            "pump_power": 100.0 * hyd.pump_power[:, None] / power,
        }
        if outcome.power_w is not None:  # the plan respects the hydraulic limits
            for c, name in enumerate(names):
                ratios[f"{name.replace('_', ' ')} pressure"] = fraction[:, c]
            ratios["pump flow"] = percent["pump_flow"][:, 0] / 100.0
            ratios["pump power"] = percent["pump_power"][:, 0] / 100.0
    return PlanView(
        outcome=outcome,
        t=sm.t,
        q=q,
        tip=tip,
        paths=paths,
        series=series,
        limits=limit_arrays,
        duration=float(outcome.time_s),
        energy=float(outcome.energy),
        rate_hz=float(sm.rate_hz),
        preview=preview,
        pins=pins,
        pressure_fraction=fraction,
        actuator_names=names,
        hydraulic_percent=percent,
        ratios=ratios,
    )


def cylinder_pressure(view: PlanView, k: int) -> npt.NDArray[np.float64] | None:
    """(C,) the cylinders' pressure / relief at sample ``k`` (the columns after the swing motor's), or None."""
    if view.pressure_fraction is None:
        return None
    row = view.pressure_fraction[k]
    return row[len(row) - (view.pins.shape[1] if view.pins is not None else len(row)):]


def binding_shares(
    ratios: Mapping[str, npt.ArrayLike], threshold: float = BINDING_RATIO
) -> list[tuple[str, float]]:
    """Which limits bind where: ``(label, share of the samples where ratio ≥ threshold)`` for
    every label that binds somewhere, largest share first (ties in the given order)."""
    shares = []
    for label, ratio in ratios.items():
        r = np.asarray(ratio, float)
        if r.size:
            share = float(np.count_nonzero(r >= threshold)) / r.size
            if share > 0.0:
                shares.append((label, share))
    return sorted(shares, key=lambda item: -item[1])


def binding_text(shares: list[tuple[str, float]]) -> str:
    """``binding: bucket velocity 42 % of the path, pump power 18 %`` (or that none binds)."""
    if not shares:
        return "binding: no limit (every value below 99 % of its limit)"
    parts = [f"{label} {100 * share:.0f} %" if share >= 0.005 else f"{label} < 1 %" for label, share in shares]
    parts[0] += " of the path"
    return "binding: " + ", ".join(parts)
