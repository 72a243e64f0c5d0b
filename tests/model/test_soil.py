"""The soil's resistance: the earthmoving equation's closed form against the wedge's equilibrium solved
directly (Coulomb's trial wedge over the failure plane's angle), and its joint load against virtual work."""

from __future__ import annotations

import math

import numpy as np
import pytest

from workbench.model.kinematics import bucket_point
from workbench.model.robot import load_machine, load_robot
from workbench.model.soil import SOILS, Soil, SoilCut, SoilRegion, blade_force_at, cut, tip_jacobian

SOIL_NAMES = [name for name, soil in SOILS.items() if soil is not None]


def wedge_forces(soil: Soil, width: float, depth: float, rake: float, beta: float) -> tuple[float, float]:
    """The blade's force P and the intact soil's reaction R (N) on the wedge failing at ``beta``, from the
    wedge's two equations of equilibrium (x forward, z up) solved as a linear system: weight and surcharge
    down, cohesion along the failure plane and adhesion along the blade against the wedge's sliding."""
    a, d = rake, soil.metal_friction_rad
    phi = soil.friction_rad
    area = depth * depth * (1 / math.tan(a) + 1 / math.tan(beta)) / 2
    weight = soil.unit_weight_n_m3 * width * area
    surcharge = soil.surcharge_pa * width * depth * (1 / math.tan(a) + 1 / math.tan(beta))
    cohesion = soil.cohesion_pa * width * depth / math.sin(beta)
    adhesion = soil.adhesion_pa * width * depth / math.sin(a)
    p_dir = np.array([math.sin(a + d), math.cos(a + d)])  # the blade's push, δ off its normal
    r_dir = np.array([-math.sin(beta + phi), math.cos(beta + phi)])  # the intact soil's, φ off the plane's normal
    known = (adhesion * np.array([math.cos(a), -math.sin(a)]) + cohesion * np.array([-math.cos(beta), -math.sin(beta)])
             + np.array([0.0, -(weight + surcharge)]))
    p, r = np.linalg.solve(np.column_stack([p_dir, r_dir]), -known)
    return float(p), float(r)


@pytest.mark.parametrize("name", SOIL_NAMES)
def test_the_closed_form_is_the_wedge_in_equilibrium_at_every_failure_angle(name):
    soil = SOILS[name]
    rng = np.random.default_rng(3)
    for _ in range(50):
        width, depth, rake = rng.uniform(0.1, 1.0), rng.uniform(0.02, 1.5), math.radians(rng.uniform(20, 80))
        upper = min(math.pi / 2, math.pi - soil.friction_rad - rake - soil.metal_friction_rad)
        beta = rng.uniform(0.05, upper - 0.05)
        p, r = wedge_forces(soil, width, depth, rake, beta)
        assert blade_force_at(soil, width, depth, rake, beta) == pytest.approx(p, rel=1e-9)


@pytest.mark.parametrize("name", SOIL_NAMES)
def test_the_soil_fails_on_the_plane_of_least_force_found_by_trial_wedges(name):
    soil = SOILS[name]
    for depth, rake in [(0.05, 30.0), (0.2, 45.0), (0.6, 60.0), (1.2, 75.0)]:
        rake = math.radians(rake)
        upper = min(math.pi / 2, math.pi - soil.friction_rad - rake - soil.metal_friction_rad)
        betas = np.linspace(0.01, upper - 1e-6, 200_001)
        trials = np.array([wedge_forces(soil, 0.35, depth, rake, b)[0] for b in betas[::100]])
        k = int(np.argmin(trials)) * 100  # then refined on the fine grid about the coarse minimum
        fine = betas[max(k - 200, 0): k + 200]
        p = np.array([wedge_forces(soil, 0.35, depth, rake, b)[0] for b in fine])
        found = cut(soil, 0.35, depth, rake)
        assert found.blade_force_n == pytest.approx(p.min(), rel=1e-7)
        assert found.beta_rad == pytest.approx(fine[int(np.argmin(p))], abs=2e-4)
        assert wedge_forces(soil, 0.35, depth, rake, found.beta_rad)[1] > 0  # the intact soil pushes on the wedge
    # Rankine's passive earth pressure: against a smooth vertical wall (α = 90°, δ = 0) in cohesionless soil
    # the wedge fails on a plane 45° − φ/2 from the horizontal, and the wall's force is ½ γ H² K_p.
    smooth_wall = Soil("wall", 18_000.0, 0.0, soil.friction_rad, 0.0, 0.0)
    wall = cut(smooth_wall, 1.0, 1.0, math.pi / 2)
    assert wall.beta_rad == pytest.approx(math.pi / 4 - soil.friction_rad / 2, abs=1e-6)
    kp = math.tan(math.pi / 4 + soil.friction_rad / 2) ** 2  # Rankine's passive pressure coefficient
    assert wall.blade_force_n == pytest.approx(0.5 * 18_000.0 * kp, rel=1e-9)


def test_the_force_grows_with_depth_and_with_the_soils_strength():
    depths = np.linspace(0.01, 1.0, 30)
    for name in SOIL_NAMES:
        force = [cut(SOILS[name], 0.35, d, math.radians(45)).resultant_n for d in depths]
        assert np.all(np.diff(force) > 0)
    at = [cut(SOILS[n], 0.35, 0.2, math.radians(45)).resultant_n for n in ("loose-sand", "loam", "clay")]
    assert at[0] < at[1] < at[2]


@pytest.mark.parametrize("loader", [load_robot, load_machine])
def test_the_teeth_jacobian_is_the_derivative_of_their_position(loader):
    robot = loader()
    rng = np.random.default_rng(5)
    q = rng.uniform(-1.0, 1.0, (20, robot.dof))
    tip, jac = tip_jacobian(robot, q)
    assert np.allclose(tip, bucket_point(robot, q, robot.tip), atol=1e-12)
    h = 1e-6
    for j in range(robot.dof):
        step = np.zeros(robot.dof)
        step[j] = h
        fd = (bucket_point(robot, q + step, robot.tip) - bucket_point(robot, q - step, robot.tip)) / (2 * h)
        assert np.allclose(jac[:, :, j], fd, atol=1e-8)


@pytest.mark.parametrize("loader", [load_robot, load_machine])
def test_the_joint_load_does_the_work_of_the_tip_force(loader):
    """Virtual work: τ · δq = F · δx for every joint motion δq, with F the soil's force against the teeth's
    motion along q' and x(q) the teeth's position; and the load turns with the motion's direction only."""
    robot = loader()
    region = SoilRegion(0.5, (-5.0, 5.0), (-5.0, 5.0))  # soil everywhere below z = 0.5 m
    load = SoilCut(SOILS["loam"], region)
    rng = np.random.default_rng(11)
    q = rng.uniform(-1.0, 1.0, (30, robot.dof))
    dq = rng.normal(size=(30, robot.dof))
    tau = load.torque(robot, q, dq)
    tip, jac = tip_jacobian(robot, q)
    depth = region.depth(tip)
    assert np.any(depth > 0) and np.any(depth == 0)
    assert np.allclose(load.torque(robot, q, 3.7 * dq), tau, rtol=1e-12, atol=1e-12)
    assert np.all(tau[depth == 0] == 0)
    h = 1e-6
    for k in np.flatnonzero(depth > 0):
        motion = jac[k] @ dq[k]
        force = -load.resultant(depth[k : k + 1]) * motion / np.linalg.norm(motion)  # on the teeth, against their motion
        for _ in range(3):
            dqv = rng.normal(size=robot.dof)
            x = lambda e: bucket_point(robot, (q[k] + e * dqv)[None], robot.tip)[0]  # noqa: E731
            dx = (x(h) - x(-h)) / (2 * h)
            # The joints hold the soil's force: their torque does the work the force takes from the teeth.
            assert tau[k] @ dqv == pytest.approx(-force @ dx, rel=1e-8, abs=1e-8)


def test_the_kept_table_matches_the_exact_cut():
    rng = np.random.default_rng(2)
    depths = rng.uniform(0.0, 3.5, 200)
    for name in SOIL_NAMES:
        load = SoilCut(SOILS[name], SoilRegion(0.0, (0, 1), (0, 1)))
        exact = np.array([cut(load.soil, load.width_m, d, load.rake_rad).resultant_n for d in depths])
        assert np.allclose(load.resultant(depths), exact, rtol=1e-4, atol=1e-9)


def test_the_bucket_fills_with_the_volume_the_teeth_sweep_up_to_its_capacity():
    """Teeth drawn straight and level through the soil, d deep over a length L, take in ρ w d L, until the
    bucket is full; out of the soil they take in nothing."""
    from workbench.model.kinematics import inverse_kinematics

    robot = load_robot()
    region = SoilRegion(0.0, (0.5, 2.5), (-1.0, 1.0))
    load = SoilCut(SOILS["loam"], region)
    density = SOILS["loam"].unit_weight_n_m3 / np.linalg.norm(robot.gravity)
    depth = 0.1
    x = np.linspace(1.9, 1.3, 61)
    targets = np.column_stack([x, np.full_like(x, -depth), np.full_like(x, -1.7)])
    ik = inverse_kinematics(robot, targets)
    q = ik.q
    assert np.allclose(bucket_point(robot, q, robot.tip)[:, [0, 2]], targets[:, :2], atol=1e-9)
    fill = load.fill_kg(robot, q)
    expected = np.minimum(load.width_m * depth * (x[0] - x), load.capacity_m3) * density
    assert np.allclose(fill, expected, rtol=1e-9, atol=1e-9)
    assert fill[-1] < load.capacity_m3 * density  # not full yet: 0.35 × 0.1 × 0.6 = 0.021 m³
    deeper = SoilCut(SOILS["loam"], SoilRegion(0.5, (0.5, 2.5), (-1.0, 1.0)))  # the surface 0.6 m above the teeth
    full = deeper.fill_kg(robot, q)
    assert full[-1] == pytest.approx(deeper.capacity_m3 * density) and np.all(np.diff(full) >= 0)
    out = SoilCut(SOILS["loam"], SoilRegion(-0.5, (0.5, 2.5), (-1.0, 1.0)))  # the teeth above the soil
    assert np.all(out.fill_kg(robot, q) == 0)


@pytest.mark.parametrize("depth", [0.05, 0.2, 0.6])
def test_a_cohesionless_soils_force_grows_with_the_square_of_the_depth(depth):
    """Gravel has no cohesion or adhesion: only γ d² N_γ is left, so twice as deep is four times the force, on
    the same failure plane."""
    gravel = SOILS["gravel"]
    assert gravel.cohesion_pa == gravel.adhesion_pa == 0.0
    shallow, deep = (cut(gravel, 0.35, d, math.radians(45)) for d in (depth, 2 * depth))
    assert deep.resultant_n == pytest.approx(4 * shallow.resultant_n, rel=1e-7)
    assert deep.beta_rad == pytest.approx(shallow.beta_rad, abs=1e-5)
