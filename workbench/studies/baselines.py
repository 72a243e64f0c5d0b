"""The "manual operation" baseline: how a skilled operator drives the same path.

Model (a steady joystick): the operator holds one path speed for most of the
motion and eases in and out of it smoothly. The path speed is

    ṡ(t) = v · r(t / T_r)            while speeding up,
    ṡ(t) = v                         while cruising,
    ṡ(t) = v · r((T − t) / T_r)      while slowing down,

with the quintic smoothstep ``r(x) = 10x³ − 15x⁴ + 6x⁵`` (its first two
derivatives vanish at both ends, so acceleration and jerk start and end at 0).
An operator keeps a margin: ``v`` is the largest constant speed at which every
joint stays within ``fraction`` of its velocity, acceleration and jerk limits
while cruising, and ``T_r`` the shortest ramp that keeps the whole motion
within the same fraction. Time and energy come from the same dynamics and the
same energy measure as the optimised plans.

:func:`manual_baseline` drives a whole request so: one path, or a loading cycle
(``dump_waypoint``) leg by leg as :func:`workbench.planner.cycle.cycle_legs` cuts it (the
loaded leg and the dump with the payload, the return empty), each leg from rest to rest as
the planned legs, its times and energies summed and its metrics those of
:class:`~workbench.planner.outcome.CycleMetrics`, so the sweep's and the workbench's manual row
stands beside the planned cycle on the same terms.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from workbench.model.robot import JointLimits, RobotModel
from workbench.planner.trajectory import TimedTrajectory
from workbench.task.curves import JointPath

if TYPE_CHECKING:
    from workbench.model.hydraulic_state import PumpCircuit
    from workbench.planner.outcome import CycleMetrics
    from workbench.planner.verify import Verification
    from workbench.task.request import PlanRequest

DEFAULT_FRACTION = 0.7  # share of each limit a careful operator uses


def _smoothstep(x: np.ndarray, k: int) -> np.ndarray:
    """k-th derivative of r(x) = 10x³ − 15x⁴ + 6x⁵ (k = 0 … 3)."""
    return [
        10 * x**3 - 15 * x**4 + 6 * x**5,
        30 * x**2 - 60 * x**3 + 30 * x**4,
        60 * x - 180 * x**2 + 120 * x**3,
        60 - 360 * x + 360 * x**2,
    ][k]


def _ramp_integral(x: np.ndarray) -> np.ndarray:
    """∫₀ˣ r(u) du."""
    return 2.5 * x**4 - 3 * x**5 + x**6


@dataclass(frozen=True)
class SteadyJoystick:
    """s(t) of the manual model; call as ``profile(t, k)`` for the k-th derivative.

    Attributes:
        speed: cruise path speed v (1/s).
        ramp_s: ramp time T_r (s).
    """

    speed: float
    ramp_s: float

    @property
    def duration(self) -> float:
        # 1 = v T_r/2 (up) + v T_c + v T_r/2 (down)  ⇒  T = 1/v + T_r
        return 1.0 / self.speed + self.ramp_s

    def __call__(self, t: npt.NDArray[np.float64], k: int = 0) -> npt.NDArray[np.float64]:
        t = np.clip(np.asarray(t, float), 0.0, self.duration)
        v, tr, total = self.speed, self.ramp_s, self.duration
        up, down = t < tr, t > total - tr
        out = np.zeros_like(t)
        x_up, x_down = t / tr, (total - t) / tr
        if k == 0:
            out[:] = v * (t - tr / 2)
            out[up] = v * tr * _ramp_integral(x_up[up])
            out[down] = 1.0 - v * tr * _ramp_integral(x_down[down])
        elif k == 1:
            out[:] = v
            out[up] = v * _smoothstep(x_up[up], 0)
            out[down] = v * _smoothstep(x_down[down], 0)
        else:
            out[up] = v * _smoothstep(x_up[up], k - 1) / tr ** (k - 1)
            out[down] = v * _smoothstep(x_down[down], k - 1) * (-1.0 / tr) ** (k - 1)
        return out


def _peak_ratio(path: JointPath, profile: SteadyJoystick, limits: JointLimits, samples: int = 4000) -> float:
    traj = TimedTrajectory(path, profile, np.array([0.0, profile.duration]), np.array([0.0, 1.0]), profile.duration)
    _, qd, qdd, qddd = traj.at(np.linspace(0.0, profile.duration, samples))
    return max(
        (np.abs(qd) / limits.velocity).max(),
        (np.abs(qdd) / limits.acceleration).max(),
        (np.abs(qddd) / limits.jerk).max(),
    )


def manual_operation(path: JointPath, limits: JointLimits, fraction: float = DEFAULT_FRACTION,
                     max_speed: float = math.inf) -> TimedTrajectory:
    """The steady-joystick trajectory along ``path`` within ``fraction`` of ``limits``, its cruise path
    speed at most ``max_speed`` (1/s; e.g. :func:`pump_flow_speed`)."""
    s = np.linspace(0.0, 1.0, 2001)
    _, d1, d2, d3 = path.evaluate(s)
    # Cruise: |q'| v ≤ f q̇max, |q''| v² ≤ f q̈max, |q'''| v³ ≤ f q⃛max at every s.
    with np.errstate(divide="ignore"):
        v = min(
            max_speed,
            np.min(fraction * limits.velocity / np.abs(d1)),
            np.min(np.sqrt(fraction * limits.acceleration / np.abs(d2))),
            np.min(np.cbrt(fraction * limits.jerk / np.abs(d3))),
        )
    # Shortest ramp within the fraction, by bisection on T_r (longer ramps are gentler).
    lo, hi = 0.0, 1.0
    while _peak_ratio(path, SteadyJoystick(v, hi), limits) > fraction:
        lo, hi = hi, 2 * hi
    for _ in range(40):
        mid = (lo + hi) / 2
        lo, hi = (lo, mid) if _peak_ratio(path, SteadyJoystick(v, mid), limits) <= fraction else (mid, hi)
    profile = SteadyJoystick(float(v), hi)
    return TimedTrajectory(path, profile, np.array([0.0, profile.duration]), np.array([0.0, 1.0]), profile.duration)


def pump_flow_speed(path: JointPath, circuit: PumpCircuit, fraction: float = DEFAULT_FRACTION) -> float:
    """The path speed ṡ (1/s) at which the oil the moving actuators take, ``V(s) ṡ`` with ``V`` the flow per
    unit ṡ (:func:`~workbench.planner.hydraulic_limits.flow_per_speed`), reaches ``fraction`` of the pump's flow
    somewhere on ``path``: the operator's cruise where no joint velocity limit holds (the machine limit set)."""
    from workbench.planner.hydraulic_limits import flow_per_speed

    q, d1, _, _ = path.evaluate(np.linspace(0.0, 1.0, 2001))
    volume = flow_per_speed(d1, circuit.flow_arms(q), circuit.cap_areas, circuit.rod_areas)
    return float(fraction * circuit.pump.max_flow_m3s / volume.max()) if volume.max() > 0 else math.inf


MANUAL_MESSAGE = f"steady joystick at {100 * DEFAULT_FRACTION:.0f} % of the limits"


@dataclass(frozen=True)
class ManualLeg:
    """The manual operation of one path (a cycle's leg, or the whole request).

    Attributes:
        name: ``path`` for a single path, else the leg's name (``loaded leg``, ``dump``, ``return leg``).
        payload_kg: the load it carries (kg).
        trajectory: the steady-joystick trajectory.
        verification: its time-domain check (the same :func:`workbench.planner.verify.verify` as a plan's).
        energies: every energy measure of it (:func:`workbench.planner.objective.energy_measures`'
            keys: ``effort``, ``torque`` (s), ``hydraulic_j`` (J, NaN without a hydraulic model)).
    """

    name: str
    payload_kg: float
    trajectory: TimedTrajectory
    verification: Verification
    energies: dict[str, float]

    @property
    def time_s(self) -> float:
        return float(self.trajectory.duration)


@dataclass(frozen=True)
class ManualBaseline:
    """The manual-operation baseline of a request: its path, or each leg of its loading cycle.

    Attributes:
        request: the request it drives (validated).
        legs: one :class:`ManualLeg` per leg (a single one for a request without ``dump_waypoint``).
        energy_key: the key in ``energies`` of the request's energy measure.
        cycle: a cycle's metrics (cycle time = Σ leg times, t/h, energy per tonne), else None.
        plan_time_s: wall time it took (s).
    """

    request: PlanRequest
    legs: tuple[ManualLeg, ...]
    energy_key: str
    cycle: CycleMetrics | None
    plan_time_s: float

    @property
    def time_s(self) -> float:
        """Duration (s), a cycle's legs summed."""
        return sum(leg.time_s for leg in self.legs)

    @property
    def energies(self) -> dict[str, float]:
        """Every energy measure summed over the legs."""
        return {k: sum(leg.energies[k] for leg in self.legs) for k in self.legs[0].energies}

    @property
    def energy(self) -> float:
        """The request's energy measure (its unit: s for ``effort`` and ``torque``, J for ``hydraulic``)."""
        return self.energies[self.energy_key]

    @property
    def verified(self) -> bool:
        return all(leg.verification.passed for leg in self.legs)

    def peak_ratio(self, kind: str) -> float:
        """Largest peak/limit of ``kind`` (``velocity``, ``acceleration``, ``jerk``, ``effort``) over
        joints and legs."""
        return max(float(leg.verification.ratios[kind].max()) for leg in self.legs)

    def failures(self) -> list[str]:
        """Why it did not verify, each reason prefixed by its leg in a cycle."""
        return [reason if leg.name == "path" else f"{leg.name}: {reason}"
                for leg in self.legs for reason in leg.verification.failures()]


def manual_baseline(request: PlanRequest, robot: RobotModel, fraction: float = DEFAULT_FRACTION) -> ManualBaseline:
    """The steady-joystick operation of ``request`` on ``robot`` (the machine with its swing for
    ``(x, y, z, pitch)`` waypoints), verified leg by leg.

    Raises :class:`~workbench.task.request.RequestError` for a request that does not validate and
    :class:`~workbench.task.curves.PathError` for a path that cannot be built (the plan says the same).
    """
    from workbench.model.dynamics import dynamics_of
    from workbench.model.hydraulic_state import hydraulic_state
    from workbench.model.robot import machine_of
    from workbench.planner.cycle import cycle_legs, leg_names, metric_names
    from workbench.planner.objective import MEASURE_KEYS, energy_measures
    from workbench.planner.outcome import CycleMetrics
    from workbench.planner.verify import verify
    from workbench.task.path import joint_path

    start = time.perf_counter()
    robot = machine_of(robot) if request.spatial else robot
    request = request.validate(robot.joint_names)
    named = ([("path", request)] if request.dump_waypoint is None
             else list(zip(leg_names(request), cycle_legs(request, robot))))
    legs = []
    for name, leg in named:
        limits = leg.joint_limits(robot.limits, robot.joint_names)
        path = joint_path(robot, np.array(leg.waypoints))
        circuit = robot.pump_circuit
        # Where the set holds no velocity limit the operator keeps within the fraction of the pump's flow instead.
        cap = pump_flow_speed(path, circuit, fraction) if leg.limit_set == "machine" and circuit is not None else math.inf
        traj = manual_operation(path, limits, fraction, cap)
        dynamics = dynamics_of(robot, leg.payload_kg, leg.soil_cut)
        samples = traj.sample(leg.sample_rate_hz, dynamics)
        # PlanRequest.gravity is typed str, but validate() keeps it one of Gravity's values (request.py owns the type).
        ver = verify(robot, limits, samples.t, samples.q, leg.payload_kg, leg.gravity, path.cartesian,  # type: ignore[arg-type]
                     load=leg.soil_cut)
        hydraulic = None if circuit is None else hydraulic_state(circuit, samples.q, samples.qd, samples.tau)
        energies = energy_measures(samples, traj.duration, robot, dynamics, hydraulic)
        legs.append(ManualLeg(name, float(leg.payload_kg), traj, ver, energies))
    key = MEASURE_KEYS[request.energy]
    cycle = None
    if request.dump_waypoint is not None:
        total = sum(leg.time_s for leg in legs)
        names = metric_names(request)
        carried = legs[names.index("loaded")].payload_kg
        tonnes = carried / 1000.0
        energy = sum(leg.energies[key] for leg in legs)
        pump_j = sum(leg.energies["hydraulic_j"] for leg in legs)
        cycle = CycleMetrics(
            cycle_time_s=total, leg_times_s=tuple(leg.time_s for leg in legs), payload_kg=carried, leg_names=names,
            tonnes_per_hour=tonnes * 3600.0 / total, energy_per_tonne=energy / tonnes if tonnes > 0 else None,
            pump_energy_kj_per_tonne=pump_j / 1e3 / tonnes if tonnes > 0 and math.isfinite(pump_j) else None,
        )
    return ManualBaseline(request, tuple(legs), key, cycle, time.perf_counter() - start)
