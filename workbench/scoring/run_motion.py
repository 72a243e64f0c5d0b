"""A recorded run's derivatives by a stated smoothing, its torques and hydraulics, and the limits it broke.

**Smoothing.** Joint angles on the run's uniform clock are smoothed and differentiated by
Savitzky–Golay filters (scipy.signal.savgol_filter: a least-squares cubic over a sliding window,
its value and derivatives at the window's centre; the ends are fitted by the cubic of the
first and last window). The window grows with the order of the derivative, because each order
multiplies sample noise by another ``1/h``: :data:`WINDOWS_S` = 0.4 s for the angle (whose
bucket-tip path is planned), 0.2 s for the velocity, 0.4 s for the acceleration and 0.5 s for
the jerk. At 50 Hz, white encoder noise of 5e-5 rad comes out at most about 0.003 rad/s,
0.012 rad/s² and 0.1 rad/s³ over ten minutes; a jab of 0.3 s (hundreds of rad/s³ in the raw
samples) still stands out at its time, at tens of rad/s³.

**Findings.** Velocity, acceleration and jerk per joint, the effort (τ by inverse dynamics of the
smoothed motion with what the bucket carries in each sample's phase (:class:`Carried`), and in a dig
the soil's resistance and the fill; τ − g with gravity compensated), cylinder
pressure against relief, pump flow and pump power are compared with the limits the optimum
was planned under. Each stretch of samples above :data:`FINDING_TOLERANCE` of a limit is one
:class:`Finding`, at its peak.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.signal import savgol_filter

from workbench.model.dynamics import Gravity, RobotDynamics, dynamics_of
from workbench.model.hydraulic_state import HydraulicState, PumpCircuit, hydraulic_state
from workbench.model.robot import JointLimits, RobotModel
from workbench.model.soil import SoilCut
from workbench.scoring.phases import DIG_PHASE, EMPTY_PHASES, Phase

POLYORDER = 3
WINDOWS_S = (0.4, 0.2, 0.4, 0.5)
"""Savitzky–Golay window (s) for the angle, velocity, acceleration and jerk."""
FINDING_TOLERANCE = 0.02
"""A limit counts as broken above 1.02 of it: a smoothed peak of a motion that sits on its limit
(the optimum itself) can come out a little over it."""


@dataclass(frozen=True)
class Carried:
    """What the bucket carries at each of a run's K samples.

    Attributes:
        payload_kg: (K,) the payload (kg) of each sample.
        dig: the samples of the dig (a slice of the K, a motion in order), or None: there the soil ``cut``
            resists the teeth and the bucket fills from the dig's first sample on top of ``payload_kg``.
        cut: the soil the dig cuts (:class:`~workbench.model.soil.SoilCut`), or None.
        dig_fill_kg: (D,) the soil in the bucket at each of the dig's D samples (kg), or None.
    """

    payload_kg: npt.NDArray[np.float64]
    dig: slice | None = None
    cut: SoilCut | None = None
    dig_fill_kg: npt.NDArray[np.float64] | None = None

    @classmethod
    def of(cls, robot: RobotModel, payload_kg: float, q: npt.NDArray[np.float64], phases: list[Phase],
           cut: SoilCut | None) -> Carried:
        """What a run of poses q (K, n) in ``phases`` carries: ``payload_kg``; in its dig (a phase ``dig``, with a
        soil ``cut``) the soil it cuts, after it that payload and the run's own fill; nothing on the way back
        (:data:`~workbench.scoring.phases.EMPTY_PHASES`, from the sample after the phase's first: that one ends the
        phase before)."""
        payload = np.full(len(q), payload_kg)
        dig = next((p for p in phases if p.name == DIG_PHASE), None)
        rows = fill = None
        if dig is not None and cut is not None:
            rows = slice(dig.start, dig.end + 1)
            fill = cut.fill_kg(robot, q[rows])
            payload[dig.end + 1 :] += fill[-1]
        for p in phases:
            if p.name in EMPTY_PHASES:
                payload[p.start + (p.start > 0) : p.end + 1] = 0.0
        return cls(payload, rows, cut, fill)

    @property
    def fill_kg(self) -> float | None:
        """The soil the dig put in the bucket (kg), or None without a dig."""
        return None if self.dig_fill_kg is None else float(self.dig_fill_kg[-1])

    def start_kg(self, k: int) -> float:
        """The payload (kg) a stretch of the run from sample ``k`` starts with: in the dig, the payload and the fill
        so far; elsewhere the stretch's (its next sample's: a phase's first sample ends the one before)."""
        if self.dig is not None and self.dig_fill_kg is not None and self.dig.start <= k < self.dig.stop:
            return float(self.payload_kg[k] + self.dig_fill_kg[k - self.dig.start])
        return float(self.payload_kg[min(k + 1, len(self.payload_kg) - 1)])

    def dynamics_to(self, robot: RobotModel, end: int) -> RobotDynamics:
        """The inverse dynamics of a phase that ends at sample ``end``, with what that sample carries (in the
        dig, the soil along the dig, which the phase's rows must then be)."""
        if self.dig is not None and self.cut is not None and self.dig.start <= end < self.dig.stop:
            return dynamics_of(robot, float(self.payload_kg[end]), self.cut)
        return dynamics_of(robot, float(self.payload_kg[end]))

    def parts(self, robot: RobotModel) -> list[tuple[npt.NDArray[np.intp], RobotDynamics]]:
        """The samples (indices) and the inverse dynamics that hold for them: the dig's as one motion, the
        others grouped by payload."""
        index = np.arange(len(self.payload_kg))
        dug = np.zeros(len(index), bool)
        out = []
        if self.dig is not None and self.cut is not None:
            dug[self.dig] = True
            if dug.any():
                rows = index[dug]
                out.append((rows, dynamics_of(robot, float(self.payload_kg[rows[0]]), self.cut)))
        for mass in np.unique(self.payload_kg[~dug]):
            out.append((index[~dug & (self.payload_kg == mass)], dynamics_of(robot, float(mass))))
        return out


@dataclass(frozen=True)
class RunMotion:
    """A run's smoothed motion on its uniform clock: K samples, n joints (SI units).

    Attributes:
        t: (K,) time (s).
        q, qd, qdd, qddd: (K, n) angle and its derivatives.
        tau: (K, n) joint torque, gravity included (N·m), with what each sample carries (and in a dig the
            soil's resistance).
        hydraulic: cylinder and pump state, or None without a hydraulic model.
    """

    t: npt.NDArray[np.float64]
    q: npt.NDArray[np.float64]
    qd: npt.NDArray[np.float64]
    qdd: npt.NDArray[np.float64]
    qddd: npt.NDArray[np.float64]
    tau: npt.NDArray[np.float64]
    hydraulic: HydraulicState | None


def window_samples(seconds: float, rate_hz: float, count: int) -> int:
    """An odd window of about ``seconds`` at ``rate_hz``, at least POLYORDER + 2 and at most ``count``."""
    w = max(int(round(seconds * rate_hz)) | 1, POLYORDER + 2 | 1)
    return min(w, count if count % 2 else count - 1)


def smoothed(t: npt.NDArray[np.float64], q: npt.NDArray[np.float64],
             rate_hz: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """q, q̇, q̈, q⃛ (K, n) of angles q (K, n) on an even clock t (K,) at ``rate_hz`` (see the module docstring)."""
    h = 1.0 / rate_hz
    out = []
    for deriv, seconds in enumerate(WINDOWS_S):
        w = window_samples(seconds, rate_hz, len(t))
        out.append(savgol_filter(q, w, POLYORDER, deriv=deriv, delta=h, axis=0, mode="interp"))
    return out[0], out[1], out[2], out[3]


def run_motion(robot: RobotModel, t: npt.NDArray[np.float64], q: npt.NDArray[np.float64], rate_hz: float,
               carried: Carried) -> RunMotion:
    """The smoothed motion of angles q (K, n) on the even clock t (K,), with torques for what each sample
    carries and the hydraulic state of ``robot``'s pump circuit."""
    qs, qd, qdd, qddd = smoothed(t, q, rate_hz)
    tau = np.empty_like(qs)
    for rows, dynamics in carried.parts(robot):
        tau[rows] = dynamics.inverse_dynamics(qs[rows], qd[rows], qdd[rows])
    circuit = robot.pump_circuit
    hydraulic = None if circuit is None else hydraulic_state(circuit, qs, qd, tau)
    return RunMotion(t, qs, qd, qdd, qddd, tau, hydraulic)


@dataclass(frozen=True)
class Finding:
    """A limit the run broke: the quantity, what (joint, cylinder or ``pump``), when and how far.

    Attributes:
        kind: velocity, acceleration, jerk, effort, pressure, pump_flow or pump_power.
        name: the joint, cylinder (or swing motor) or ``pump``.
        t_s: time of the peak (s from the run's start).
        ratio: peak over the limit.
        start_s, end_s: the stretch above the limit (s).
    """

    kind: str
    name: str
    t_s: float
    ratio: float
    start_s: float
    end_s: float

    def as_dict(self) -> dict[str, object]:
        return {"joint": self.name, "kind": self.kind, "t_s": self.t_s, "ratio": self.ratio,
                "start_s": self.start_s, "end_s": self.end_s}


def findings(robot: RobotModel, motion: RunMotion, limits: JointLimits, gravity: Gravity,
             carried: Carried, circuit: PumpCircuit | None, power_w: float | None,
             check_jerk: bool = True, check_effort: bool = True) -> list[Finding]:
    """Every stretch of ``motion`` over a limit (see the module docstring), in time order.

    Args:
        robot: the model the motion is of.
        motion: the run's smoothed motion.
        limits: the limits the optimum respects (``PlanOutcome.limits``).
        gravity: ``compensated`` compares τ − g with the effort limit.
        carried: what each sample carries (for g under ``compensated``).
        circuit, power_w: the pump circuit and the power available; None skips the hydraulic kinds.
        check_jerk, check_effort: False when the optimum was not held to them either.
    """
    tau = motion.tau
    if gravity == "compensated":
        tau = tau.copy()
        for rows, dynamics in carried.parts(robot):
            tau[rows] -= dynamics.gravity_torque(motion.q[rows])
    values: dict[str, tuple[np.ndarray, np.ndarray, tuple[str, ...]]] = {
        "velocity": (motion.qd, limits.velocity, robot.joint_names),
        "acceleration": (motion.qdd, limits.acceleration, robot.joint_names),
    }
    if check_jerk:
        values["jerk"] = (motion.qddd, limits.jerk, robot.joint_names)
    if check_effort:
        values["effort"] = (tau, limits.effort, robot.joint_names)
    state = motion.hydraulic
    if state is not None and circuit is not None and power_w is not None:
        pump = circuit.pump
        values |= {
            "pressure": (np.maximum(state.cap_pressure, state.rod_pressure), np.asarray(circuit.relief_pa),
                         circuit.actuator_names),
            "pump_flow": (state.pump_flow[:, None], np.array([pump.max_flow_m3s]), ("pump",)),
            "pump_power": (state.pump_power[:, None], np.array([power_w]), ("pump",)),
        }
    out = []
    t = motion.t
    for kind, (value, bound, names) in values.items():
        ratio = np.abs(value) / np.broadcast_to(bound, value.shape[1:])
        for j, name in enumerate(names):
            over = ratio[:, j] > 1 + FINDING_TOLERANCE
            for first, last in _runs(over):
                k = first + int(np.argmax(ratio[first : last + 1, j]))
                out.append(Finding(kind, name, float(t[k]), float(ratio[k, j]), float(t[first]), float(t[last])))
    return sorted(out, key=lambda f: (f.t_s, f.kind, f.name))


def _runs(mask: npt.NDArray[np.bool_]) -> list[tuple[int, int]]:
    """(first, last) index of each run of True in ``mask`` (K,)."""
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(edges == 1).tolist(), (np.flatnonzero(edges == -1) - 1).tolist()))


def rms(values: npt.NDArray[np.float64], t: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """Root mean square over time (n,) of values (K, n) sampled at t (K,) (trapezoid rule)."""
    span = float(t[-1] - t[0])
    return np.sqrt(np.trapezoid(values**2, t, axis=0) / span)
