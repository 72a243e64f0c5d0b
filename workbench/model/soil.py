"""The soil's resistance to a cutting bucket: the Fundamental Earthmoving Equation (Reece's form, with
McKyes' factors for a flat blade in level ground), and the joint load it puts on the machine.

A blade of width w, pitched at the rake angle α from the horizontal, is pushed through the soil with its
edge a depth d below the surface. The soil ahead of it fails along a plane at an angle β from the
horizontal, and the wedge between the blade and that plane is pushed up and forward. The wedge's
equilibrium (its weight, the surcharge on it, cohesion along the failure plane, adhesion along the blade,
and the friction-tilted reactions of the blade and the intact soil) gives the blade's force

    P(β) = w (γ d² N_γ + c d N_c + q d N_q + c_a d N_a)

with D = cos(α+δ) + sin(α+δ) cot(β+φ) and

    N_γ = (cot α + cot β) / (2D),  N_c = (1 + cot β cot(β+φ)) / D,
    N_q = (cot α + cot β) / D,     N_a = (1 − cot α cot(β+φ)) / D,

where γ is the soil's unit weight (N/m³), c its cohesion, q the surcharge on the surface and c_a the
soil–metal adhesion (Pa), φ the soil's internal friction angle and δ the soil–metal friction angle. The
soil fails on the plane that needs the least force: β minimises P.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import numpy.typing as npt
import yaml
from scipy.optimize import minimize_scalar

from workbench.model.kinematics import bucket_point, link_frames
from workbench.model.robot import ROBOT_DESCRIPTION, RobotModel


@dataclass(frozen=True)
class Soil:
    """A soil's strength as the earthmoving equation needs it (sources in ``robot_description/README.md``)."""

    name: str
    unit_weight_n_m3: float
    """γ: weight of a cubic metre in place (N/m³)."""
    cohesion_pa: float
    """c: shear strength at no normal stress (Pa)."""
    friction_rad: float
    """φ: the angle of internal friction (rad)."""
    metal_friction_rad: float
    """δ: the angle of friction between the soil and the bucket's steel (rad)."""
    adhesion_pa: float
    """c_a: the soil's adhesion to steel (Pa)."""
    surcharge_pa: float = 0.0
    """q: load on the surface ahead of the blade (Pa); none on open ground."""


SOILS: dict[str, Soil | None] = {
    "none": None,
    "loose-sand": Soil("loose-sand", 15_700.0, 1_040.0, math.radians(28.0), math.radians(19.0), 0.0),
    "loam": Soil("loam", 17_000.0, 1_720.0, math.radians(29.0), math.radians(19.0), 860.0),
    "clay": Soil("clay", 18_500.0, 68_950.0, math.radians(20.0), math.radians(13.0), 20_000.0),
    "gravel": Soil("gravel", 20_000.0, 0.0, math.radians(35.5), math.radians(23.7), 0.0),
}
"""The soils a task may name; ``none``: no soil is cut."""

BUCKET_YAML = ROBOT_DESCRIPTION / "bucket.yaml"
"""The bundled machine's bucket (written by ``robot_description/generate.py``, like the rest of its figures)."""
_BUCKET = yaml.safe_load(BUCKET_YAML.read_text())
BUCKET_WIDTH_M = float(_BUCKET["cutting_edge"]["width_m"])
"""Width of the bucket's cutting edge (m)."""
BUCKET_CAPACITY_M3 = float(_BUCKET["capacity_m3"])
"""Soil the bucket holds, heaped (m³)."""
TEETH_RAKE_RAD = math.radians(float(_BUCKET["cutting_edge"]["rake_deg"]))
"""The teeth's rake angle α from the horizontal while cutting (rad); the earthmoving equation treats the
bucket as a flat blade at this angle."""


@dataclass(frozen=True)
class NFactors:
    """McKyes' dimensionless factors of the earthmoving equation at one failure-plane angle."""

    gamma: float
    cohesion: float
    surcharge: float
    adhesion: float


def n_factors(rake_rad: float, soil: Soil, beta_rad: float) -> NFactors:
    """The factors for a blade at rake angle α = ``rake_rad`` and a failure plane at β = ``beta_rad``
    (both from the horizontal, in (0, π/2]); the denominator D must be positive (a wedge that can fail)."""
    a, b, phi, delta = rake_rad, beta_rad, soil.friction_rad, soil.metal_friction_rad
    cot_a, cot_b, cot_bf = 1.0 / math.tan(a), 1.0 / math.tan(b), 1.0 / math.tan(b + phi)
    d = math.cos(a + delta) + math.sin(a + delta) * cot_bf
    return NFactors((cot_a + cot_b) / (2 * d), (1 + cot_b * cot_bf) / d, (cot_a + cot_b) / d, (1 - cot_a * cot_bf) / d)


def blade_force_at(soil: Soil, width_m: float, depth_m: float, rake_rad: float, beta_rad: float) -> float:
    """P(β) (N): the blade's force on the soil wedge that fails on the plane at ``beta_rad``."""
    n = n_factors(rake_rad, soil, beta_rad)
    d = depth_m
    return width_m * (soil.unit_weight_n_m3 * d * d * n.gamma + soil.cohesion_pa * d * n.cohesion
                      + soil.surcharge_pa * d * n.surcharge + soil.adhesion_pa * d * n.adhesion)


@dataclass(frozen=True)
class Cut:
    """The soil's failure under a blade.

    Attributes:
        blade_force_n: P, the blade's force on the wedge at the angle δ from the blade's normal (N).
        beta_rad: the failure plane's angle from the horizontal (rad).
        resultant_n: the magnitude of the soil's whole force on the blade, P and the adhesion along the
            blade c_a w d / sin α together (N).
    """

    blade_force_n: float
    beta_rad: float
    resultant_n: float


def cut(soil: Soil, width_m: float, depth_m: float, rake_rad: float) -> Cut:
    """How the soil fails ahead of a blade ``width_m`` wide at ``depth_m`` (m) and rake angle ``rake_rad``:
    the failure plane of least force, found over the angles where the wedge can fail (D > 0)."""
    if depth_m <= 0.0:
        return Cut(0.0, math.pi / 4 - soil.friction_rad / 2, 0.0)
    phi = soil.friction_rad
    # D > 0 ⇔ β + φ < π − (α + δ); the force grows without bound as β → 0 and as D → 0, so the least
    # force is inside (0, π − φ − α − δ) ∩ (0, π/2].
    upper = min(math.pi / 2, math.pi - phi - rake_rad - soil.metal_friction_rad) - 1e-9
    best = minimize_scalar(lambda b: blade_force_at(soil, width_m, depth_m, rake_rad, b),
                           bounds=(1e-3, upper), method="bounded", options={"xatol": 1e-10})
    beta = float(best.x)
    p = float(best.fun)
    adhesion = soil.adhesion_pa * width_m * depth_m / math.sin(rake_rad)
    a, delta = rake_rad, soil.metal_friction_rad
    on_wedge = p * np.array([math.sin(a + delta), math.cos(a + delta)]) + adhesion * np.array([math.cos(a), -math.sin(a)])
    return Cut(p, beta, float(np.linalg.norm(on_wedge)))


@dataclass(frozen=True)
class SoilRegion:
    """Where the soil is: below ``surface_z_m`` inside the dig area's x and y ranges (base frame, m)."""

    surface_z_m: float
    x_m: tuple[float, float]
    y_m: tuple[float, float]

    def depth(self, tip: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """Depth of the teeth below the surface (m, 0 outside the soil) at tip positions (K, 3)."""
        inside = ((tip[:, 0] >= self.x_m[0]) & (tip[:, 0] <= self.x_m[1])
                  & (tip[:, 1] >= self.y_m[0]) & (tip[:, 1] <= self.y_m[1]))
        return np.where(inside, np.maximum(self.surface_z_m - tip[:, 2], 0.0), 0.0)


def tip_jacobian(robot: RobotModel, q: npt.NDArray[np.float64]) -> tuple[np.ndarray, np.ndarray]:
    """The teeth's positions (K, 3) (m) and their Jacobian ∂x/∂q (K, 3, n) (m/rad) at joint angles q (K, n):
    each revolute joint's column is its axis × (teeth − joint), all in the base frame."""
    rots, origins = link_frames(robot, q)
    tip = origins[:, -1] + rots[:, -1] @ robot.tip
    axes = np.stack([rots[:, j] @ link.axis for j, link in enumerate(robot.links)], axis=2)  # (K, 3, n)
    arms = tip[:, :, None] - np.transpose(origins, (0, 2, 1))  # (K, 3, n)
    return tip, np.cross(axes, arms, axisa=1, axisb=1, axisc=1)


@dataclass(frozen=True)
class SoilCut:
    """A path cut through ``soil`` where the teeth are in ``region``, by a blade ``width_m`` wide at
    ``rake_rad``: the external load of a dig (hashable, so plans keyed by it can be kept)."""

    soil: Soil
    region: SoilRegion
    width_m: float = BUCKET_WIDTH_M
    rake_rad: float = TEETH_RAKE_RAD
    capacity_m3: float = BUCKET_CAPACITY_M3

    def fill_kg(self, robot: RobotModel, q: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """Soil (K,) in kg in the bucket at each of the poses q (K, n), a motion in order: the volume the
        teeth sweep below the surface (the blade's width × their depth × their travel, by the trapezoid rule)
        since the first pose, capped at the bucket's capacity, at the soil's density γ/|g|."""
        tip = bucket_point(robot, np.atleast_2d(np.asarray(q, float)), robot.tip)
        depth = self.region.depth(tip)
        swept = self.width_m * (depth[1:] + depth[:-1]) / 2 * np.linalg.norm(np.diff(tip, axis=0), axis=1)
        volume = np.minimum(np.concatenate([[0.0], np.cumsum(swept)]), self.capacity_m3)
        return volume * self.density_kg_m3(robot)

    def depth_m(self, robot: RobotModel, q: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """Depth (K,) of the teeth below the soil's surface (m, 0 out of it) at joint angles q (K, n)."""
        return self.region.depth(bucket_point(robot, np.atleast_2d(np.asarray(q, float)), robot.tip))

    def density_kg_m3(self, robot: RobotModel) -> float:
        """The soil's density (kg/m³): its unit weight over the robot's gravity."""
        return self.soil.unit_weight_n_m3 / float(np.linalg.norm(robot.gravity))

    def along(self, robot: RobotModel, q: npt.NDArray[np.float64],
              qd: npt.NDArray[np.float64]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Where the teeth cut at joint angles q (K, n) moving along qd (K, n): their depth (K,) (m), the
        soil's force on them (K, 3) (N, against their motion J q̇; 0 where they are out of the soil or
        still) and the Jacobian (K, 3, n) of their position."""
        q = np.atleast_2d(np.asarray(q, float))
        tip, jac = tip_jacobian(robot, q)
        depth = self.region.depth(tip)
        motion = np.einsum("kij,kj->ki", jac, np.atleast_2d(qd))
        speed = np.linalg.norm(motion, axis=1)
        force = np.zeros_like(tip)
        rows = np.flatnonzero((depth > 0.0) & (speed > 0.0))
        force[rows] = -self.resultant(depth[rows])[:, None] * motion[rows] / speed[rows, None]
        return depth, force, jac

    def torque(self, robot: RobotModel, q: npt.NDArray[np.float64], qd: npt.NDArray[np.float64]) -> np.ndarray:
        """(K, n) joint torques (N·m) that hold the soil's resistance at joint angles q (K, n) moving along
        qd (K, n; rad/s or rad per unit s): τ = −Jᵀ F, F the soil's force on the teeth (:meth:`along`). Only
        the direction of qd counts (the load is quasi-static: where the teeth are, not how fast they go), so
        on a path it adds to the joints' load as gravity does; where the teeth stand still it is 0."""
        _, force, jac = self.along(robot, q, qd)
        return -np.einsum("kij,ki->kj", jac, force)

    def resultant(self, depth_m: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """The cut's resultant (N) at depths (K,) (m): the resultant per metre of depth, close to linear in
        the depth, interpolated in a table at :data:`TABLE_DEPTHS_M`; exact beyond it."""
        depth_m = np.asarray(depth_m, float)
        out = depth_m * np.interp(depth_m, TABLE_DEPTHS_M, _per_metre(self.soil, self.width_m, self.rake_rad))
        for k in np.flatnonzero(depth_m > TABLE_DEPTHS_M[-1]):
            out[k] = cut(self.soil, self.width_m, float(depth_m[k]), self.rake_rad).resultant_n
        return out


TABLE_DEPTHS_M = np.linspace(0.0, 3.0, 301)
"""Depths (m) at which a cut's resultant is solved and kept: every 1 cm to 3 m."""


@lru_cache(maxsize=32)
def _per_metre(soil: Soil, width_m: float, rake_rad: float) -> npt.NDArray[np.float64]:
    """A cut's resultant per metre of depth (N/m) at each of :data:`TABLE_DEPTHS_M` (its limit at 0)."""
    depths = np.maximum(TABLE_DEPTHS_M, 1e-6)
    return np.array([cut(soil, width_m, float(d), rake_rad).resultant_n / d for d in depths])
