"""Generate the PC1012 excavator description: ``excavator.urdf``, ``joint_limits.yaml``, ``hydraulics.yaml`` and
``bucket.yaml``.

Run ``python robot_description/generate.py`` to rewrite the three files, or with
``--check`` to print the workspace figures against the paper's Table 1, the
gravity torques behind the effort limits, the cylinder figures (swept length
against stroke, moment arms, force at relief pressure against the effort limits) and the
swing figures (upper structure, inertia about the swing axis, swing motor). Every number and its source is in
``robot_description/README.md``; this script is the single place they live.

Conventions: ``base_link`` is the undercarriage (x forward, z up, origin on the
ground under the swing centre). ``swing_joint`` turns the upper structure about
base_link's z axis (axis ``0 0 1``: a positive swing turns x towards +y, to the
left); its origin is base_link's, so at swing 0 the upper structure's frame is
base_link and every planar figure below is the same in both. The arm moves in the
x–z plane of the upper structure. Arm joint axes are ``0 -1 0`` so a positive
joint angle turns the link's x axis towards +z (raises it). Each link's x axis
points from its joint to the next joint (the "chord").
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
G = 9.81

# Geometry (m): boom pivot in the base frame and the chord lengths of the links.
BOOM_PIVOT = (0.10, 0.70)
LENGTHS = {"boom": 1.40, "arm": 0.80, "bucket": 0.42}
# Joint position limits (degrees), chosen with the lengths to match Table 1.
POSITION_LIMITS_DEG = {"boom": (-50.0, 55.0), "arm": (-150.0, -30.0), "bucket": (-165.0, 25.0)}

# Table 2: mass (kg), I_zz about the centroid (kg m^2), centroid distance (m) and
# angle (deg) from the joint, measured from the link chord (sign: + towards the
# link's +z: the boom and arm bend upwards, the bucket shell bulges to its +z side).
INERTIALS = {
    "boom": (42.0, 23.2956123962, 0.7133807774, +19.42),
    "arm": (22.0, 10.4469904262, 0.3100088159, +6.02),
    "bucket": (15.0, 4.9048047417, 0.2117531224, +38.38),
}
# Table 3 limits.
VELOCITY = {"boom": 0.488, "arm": 0.611, "bucket": 0.523}  # rad/s
ACCELERATION = {"boom": 0.174, "arm": 0.262, "bucket": 0.207}  # rad/s^2
JERK = {"boom": 0.174, "arm": 0.174, "bucket": 0.174}  # rad/s^3
# Table 3 torques: too small to hold the arm up, so they bound the dynamic torque
# tau - g when gravity is compensated (the paper preset), not the URDF effort.
DYNAMIC_EFFORT = {"boom": 105.0, "arm": 95.0, "bucket": 78.0}  # N m
# Effort limits (N m) sized to hold the rated load at full reach with gravity included:
# see --check for the static torques they cover (margin >= 1.5, rounded up to 50 N m).
RATED_PAYLOAD_KG = 88.2
EFFORT_MARGIN = 1.5
# Where the payload's point mass acts, in the bucket frame (m): inside the shell.
PAYLOAD_POINT = (0.22, 0.10)
# The bucket's cutting edge as the soil's resistance and the fill see it (assumptions, README.md section
# Soil and the bucket's cutting edge): the teeth's cutting width inside the side plates, their rake angle
# from the horizontal while cutting, and what the bucket holds heaped.
BUCKET_EDGE = {"width_m": 0.35, "rake_deg": 45.0, "capacity_m3": 0.05}

LINKS = ("boom", "arm", "bucket")

# Hydraulics (SI units; sources and assumptions in README.md, "Hydraulics").
# Cylinder bore and rod diameters (m).
CYLINDER_BORE_ROD = {"boom": (0.060, 0.035), "arm": (0.055, 0.035), "bucket": (0.050, 0.030)}
# Pin positions (x, z) in the planar frame each pin is fixed in (m).
# Boom cylinder: base pin on the upper structure (base_link), rod pin under the boom's bend.
BOOM_CYLINDER_PINS = {"base": ("base_link", (0.26, 0.41)), "rod": ("boom", (0.94, 0.28))}
# Arm cylinder: base pin on a bracket on top of the boom, rod pin on the arm's tail behind the arm joint.
ARM_CYLINDER_PINS = {"base": ("boom", (0.60, 0.43)), "rod": ("arm", (-0.25, 0.09))}
# Bucket cylinder: base pin on the arm near the arm joint; its rod end D joins the guide link
# (pivot C on the arm near its tip) and the bucket link (to pin B on the bucket).
BUCKET_CYLINDER_BASE = ("arm", (0.06, 0.08))
BUCKET_LINKAGE = {
    "guide_pivot": (0.73, 0.085),  # C, arm frame
    "bucket_pin": (0.085, 0.055),  # B, bucket frame
    "guide_link": 0.23,  # |CD| (m)
    "bucket_link": 0.155,  # |BD| (m)
    # Assembly branch: D = M + branch * h * n, M the foot of D on line C->B, h its height,
    # n the unit vector C->B turned +90 deg (towards the arm frame's +z for C->B along +x).
    "branch": -1,
}
# Each cylinder keeps this clearance (m) from both end stops over the whole joint box;
# the retracted length and the stroke are the swept range widened by it, to the mm.
CYLINDER_END_CLEARANCE = 0.005
# Pump: maximum flow (L/min), relief pressure (MPa), load-sensing margin (MPa) and the
# hydraulic power available in each work mode (W).
PUMP_MAX_FLOW_LPM = 22.0
RELIEF_PRESSURE_MPA = 20.0
LOAD_SENSING_MARGIN_MPA = 2.0
WORK_MODES_W = {"power": 5500.0, "economy": 3500.0, "fine": 1250.0}
DEFAULT_WORK_MODE = "power"

# Swing (sources and assumptions in README.md, "Swing").
SWING_SPEED_RPM = 8.5  # swing velocity limit: the middle of the 8–9 rpm of 1 t class machines
SWING_ACCEL_TIME_S = 1.5  # rest to full swing speed at the acceleration limit
SWING_JERK_TIME_S = 0.5  # zero to the full acceleration at the jerk limit
SWING_RANGE_DEG = 360.0  # ± from straight ahead: the swing turns without end; one turn either way
# Upper structure: the rigid parts that swing with it, each a solid box:
# (mass kg, size x y z m, centre x y z m in upper_structure = base_link at swing 0).
UPPER_STRUCTURE_PARTS = {
    # deck, swing bearing's inner race, swing motor, valves
    "revolving frame": (150.0, (1.00, 0.95, 0.20), (-0.15, 0.0, 0.46)),
    "counterweight": (110.0, (0.30, 0.95, 0.38), (-0.52, 0.0, 0.55)),
    "engine, pump and tanks": (140.0, (0.45, 0.60, 0.30), (-0.22, -0.12, 0.71)),  # with fuel and oil
    "boom foot": (30.0, (0.25, 0.30, 0.25), (0.10, 0.0, 0.65)),
    "canopy, seat and controls": (70.0, (0.55, 0.55, 0.80), (-0.05, 0.18, 0.95)),
    "operator": (75.0, (0.40, 0.40, 0.80), (-0.10, 0.18, 0.85)),  # ISO 6016 counts 75 kg in the operating mass
}
UNDERCARRIAGE_MASS_KG = 380.0  # tracks, track frames, rollers, travel motors, blade: fixed, in the mass budget only
OPERATING_MASS_KG = 1035.0  # Kobelco SK08, the mass budget's target
# Swing drive: a hydraulic motor turning a pinion in the swing bearing's ring gear.
SWING_MOTOR = {
    "displacement_cm3": 100.0,  # per motor revolution
    "gear_ratio": 7.0,  # motor revolutions per swing revolution (ring gear teeth / pinion teeth)
    "relief_mpa": 14.0,  # the swing circuit's crossover relief valves
    "mechanical_efficiency": 0.85,
    "volumetric_efficiency": 0.90,
}

# The machine's own limits (the `machine` limit set; sources and assumptions in README.md, section
# "The machine's own limits"): no velocity or acceleration caps on the arm, the hydraulics above decide,
# and a jerk bound per joint for the valves' response.
VALVE_RESPONSE_S = 0.4  # a lever step to the joint's full speed, its acceleration built up over the same time


def centroid(link: str) -> tuple[float, float]:
    """Centroid (x, z) of ``link`` in its own frame (m)."""
    _, _, r, ang = INERTIALS[link]
    a = math.radians(ang)
    return r * math.cos(a), r * math.sin(a)


def _planar_tip(q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Bucket joint and tip positions for joint angles q (..., 3): (wx, wz, tx, tz)."""
    f1 = q[..., 0]
    f2 = f1 + q[..., 1]
    f3 = f2 + q[..., 2]
    wx = BOOM_PIVOT[0] + LENGTHS["boom"] * np.cos(f1) + LENGTHS["arm"] * np.cos(f2)
    wz = BOOM_PIVOT[1] + LENGTHS["boom"] * np.sin(f1) + LENGTHS["arm"] * np.sin(f2)
    return wx, wz, wx + LENGTHS["bucket"] * np.cos(f3), wz + LENGTHS["bucket"] * np.sin(f3)


def _joint_grid(n: int) -> np.ndarray:
    axes = [np.radians(np.linspace(*POSITION_LIMITS_DEG[k], n)) for k in LINKS]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)


def workspace_figures(n: int = 90) -> dict[str, float]:
    """Table 1 workspace figures of the model (m), by dense sampling of the joint box.

    - depth: lowest tip position below ground;
    - height: highest tip position;
    - radius: farthest forward reach of the tip at ground level (|z| < 2 cm);
    - unloading: highest bucket-joint position less the bucket length (teeth
      hanging straight down from the highest hinge position).
    """
    q = _joint_grid(n)
    _, _, tx, tz = _planar_tip(q)
    ground = np.abs(tz) < 0.02
    wz = _planar_tip(q)[1]
    return {
        "depth": float(-tz.min()),
        "height": float(tz.max()),
        "radius": float(tx[ground].max()),
        "unloading": float(wz.max() - LENGTHS["bucket"]),
    }


def static_torques(payload_kg: float, n: int = 40) -> np.ndarray:
    """Largest static gravity torque per joint over the joint box (N m), shape (3,)."""
    q = _joint_grid(n).reshape(-1, 3)
    phi = np.cumsum(q, axis=1)  # absolute link angles
    # x position of every mass relative to each joint: torque = sum m g dx.
    joints_x = np.zeros((len(q), 3))
    masses = []  # (mass, x position)
    x = np.full(len(q), BOOM_PIVOT[0])
    for i, link in enumerate(LINKS):
        joints_x[:, i] = x
        cx, cz = centroid(link)
        c, s = np.cos(phi[:, i]), np.sin(phi[:, i])
        masses.append((INERTIALS[link][0], x + c * cx - s * cz))
        if link == "bucket":
            px, pz = PAYLOAD_POINT
            masses.append((payload_kg, x + c * px - s * pz))
        x = x + c * LENGTHS[link]
    tau = np.zeros((len(q), 3))
    for i in range(3):
        for k, (m, mx) in enumerate(masses):
            if k >= i:  # masses outboard of joint i (the list is in chain order)
                tau[:, i] += m * G * (mx - joints_x[:, i])
    return np.abs(tau).max(axis=0)


def effort_limits() -> dict[str, float]:
    """Effort limit per joint (N m): margin x static torque at rated payload, rounded up."""
    tau = static_torques(RATED_PAYLOAD_KG)
    return {k: float(50 * math.ceil(EFFORT_MARGIN * t / 50)) for k, t in zip(LINKS, tau)}


# ----------------------------------------------------------------------------- swing


def _box_inertia(mass: float, size) -> np.ndarray:
    """Inertia (3, 3) of a solid box of ``mass`` (kg) and ``size`` (x, y, z) (m) about its centre."""
    a, b, c = (float(v) ** 2 for v in size)
    return mass / 12.0 * np.diag([b + c, a + c, a + b])


def upper_structure_inertial() -> tuple[float, np.ndarray, np.ndarray]:
    """Mass (kg), centre of mass (3,) in ``upper_structure`` (m) and inertia (3, 3) about it (kg m^2)
    of the parts in UPPER_STRUCTURE_PARTS (parallel-axis sum of solid boxes: a full tensor)."""
    masses = np.array([m for m, _, _ in UPPER_STRUCTURE_PARTS.values()])
    centres = np.array([c for _, _, c in UPPER_STRUCTURE_PARTS.values()], float)
    mass = float(masses.sum())
    com = masses @ centres / mass
    inertia = np.zeros((3, 3))
    for (m, size, _), centre in zip(UPPER_STRUCTURE_PARTS.values(), centres):
        d = centre - com
        inertia += _box_inertia(m, size) + m * (d @ d * np.eye(3) - np.outer(d, d))
    return mass, com, inertia


def _link_inertia(link: str) -> np.ndarray:
    """Inertia (3, 3) of an arm link about its centroid in its own axes (ixx, iyy, izz).

    In-plane (iyy, the joint axis) is Table 2's I_zz; the out-of-plane ones matter only when
    the arm swings (the spatial dynamics): a thin plate in the arm's plane, ixx + izz = iyy."""
    _, i_plane, _, _ = INERTIALS[link]
    return np.diag([0.1 * i_plane, i_plane, 0.9 * i_plane])


def swing_limits() -> dict[str, float]:
    """Swing velocity (rad/s), acceleration (rad/s^2) and jerk (rad/s^3) limits, and the effort
    limit (N m): the swing motor's torque at its relief pressure, rounded down to the N m."""
    velocity = round(SWING_SPEED_RPM * 2 * math.pi / 60, 4)
    acceleration = round(velocity / SWING_ACCEL_TIME_S, 4)
    jerk = round(acceleration / SWING_JERK_TIME_S, 4)
    return {"velocity": velocity, "acceleration": acceleration, "jerk": jerk,
            "effort": float(math.floor(swing_motor_torque()))}


def swing_motor_torque(pressure_pa: float | None = None) -> float:
    """Torque (N m) at the swing from the motor at ``pressure_pa`` across it (default: its relief):
    p D / (2 pi) x gear ratio x mechanical efficiency."""
    m = SWING_MOTOR
    p = m["relief_mpa"] * 1e6 if pressure_pa is None else pressure_pa
    return p * m["displacement_cm3"] * 1e-6 / (2 * math.pi) * m["gear_ratio"] * m["mechanical_efficiency"]


def swing_motor_flow(swing_speed: float) -> float:
    """Oil (m^3/s) the swing motor takes at ``swing_speed`` (rad/s): D x gear ratio x speed / (2 pi)
    / volumetric efficiency."""
    m = SWING_MOTOR
    per_turn = m["displacement_cm3"] * 1e-6 * m["gear_ratio"]  # oil per swing revolution (m^3)
    return abs(swing_speed) * per_turn / (2 * math.pi) / m["volumetric_efficiency"]


def swing_axis_inertia(q: np.ndarray, payload_kg: float) -> np.ndarray:
    """Inertia (kg m^2) of the upper structure, arm and payload about the swing axis for arm angles
    q (..., 3), by the parallel-axis theorem on the planar geometry (the arm in the x-z plane)."""
    mass, com, inertia = upper_structure_inertial()
    total = inertia[2, 2] + mass * (com[0] ** 2 + com[1] ** 2)
    phi = np.cumsum(q, axis=-1)  # absolute pitch of each link's x axis
    x = np.full(q.shape[:-1], BOOM_PIVOT[0])
    for i, link in enumerate(LINKS):
        c, s = np.cos(phi[..., i]), np.sin(phi[..., i])
        i_link = _link_inertia(link)
        # world z of the link's x axis is sin(phi), of its z axis cos(phi): I_zz = ixx s^2 + izz c^2
        cx, cz = centroid(link)
        total = total + i_link[0, 0] * s**2 + i_link[2, 2] * c**2 + INERTIALS[link][0] * (x + c * cx - s * cz) ** 2
        if link == "bucket":
            px, pz = PAYLOAD_POINT
            total = total + payload_kg * (x + c * px - s * pz) ** 2
        x = x + c * LENGTHS[link]
    return total


def full_speeds() -> dict[str, float]:
    """Each joint's full speed (rad/s) on the machine: the swing's velocity limit (its motor's speed), and
    for each cylinder the pump's whole flow into its cap side over its mean moment arm (the mean of the
    smallest and largest |dL/dq| over the joint's range)."""
    fig = cylinder_figures()
    flow = PUMP_MAX_FLOW_LPM / 60000
    speeds = {"swing": swing_limits()["velocity"]}
    for link in LINKS:
        cap_area = math.pi * CYLINDER_BORE_ROD[link][0] ** 2 / 4
        speeds[link] = flow / cap_area / ((fig[link]["arm_min"] + fig[link]["arm_max"]) / 2)
    return speeds


def machine_jerk_limits() -> dict[str, float]:
    """The jerk bound (rad/s^3) of each joint in the machine limit set, rounded to 0.01: its full speed
    over the valves' response time squared, the jerk that builds the acceleration of reaching full speed
    in that time (full speed / response) within that time again."""
    return {k: round(v / VALVE_RESPONSE_S**2, 2) for k, v in full_speeds().items()}


def print_machine_check() -> None:
    """The --check lines for the machine limit set: full speeds, stroke times and the jerk bounds."""
    jerk, fig = machine_jerk_limits(), cylinder_figures()
    for k, w in full_speeds().items():
        stroke = f", full stroke in {fig[k]['stroke'] / (w * (fig[k]['arm_min'] + fig[k]['arm_max']) / 2):.2f} s" \
            if k in fig else f", half a turn in {math.pi / w:.2f} s"
        print(f"machine {k:7s} full speed {w:.4f} rad/s{stroke}; jerk bound {jerk[k]} rad/s^3 "
              f"(response {VALVE_RESPONSE_S} s)")


def print_swing_check() -> None:
    """The --check lines for the upper structure, the swing limits and the swing motor."""
    mass, com, inertia = upper_structure_inertial()
    arm_mass = sum(m for m, _, _, _ in INERTIALS.values())
    print(f"upper structure {mass:.0f} kg, centre of mass ({com[0]:.4f}, {com[1]:.4f}, {com[2]:.4f}) m, "
          f"I about it (kg m^2):")
    for row in inertia:
        print("    " + "  ".join(f"{v:9.4f}" for v in row))
    about_axis = inertia[2, 2] + mass * (com[0] ** 2 + com[1] ** 2)
    print(f"    I_zz about the swing axis {about_axis:.2f} kg m^2")
    total = mass + arm_mass + UNDERCARRIAGE_MASS_KG
    print(f"mass budget: upper structure {mass:.0f} + arm {arm_mass:.0f} + undercarriage {UNDERCARRIAGE_MASS_KG:.0f} "
          f"= {total:.0f} kg (Kobelco SK08 {OPERATING_MASS_KG:.0f} kg, {100 * (total / OPERATING_MASS_KG - 1):+.1f} %)")
    lim = swing_limits()
    print(f"swing limits: velocity {lim['velocity']} rad/s ({SWING_SPEED_RPM} rpm), acceleration {lim['acceleration']} "
          f"rad/s^2, jerk {lim['jerk']} rad/s^3, effort {lim['effort']:.0f} N m")
    q = _joint_grid(40).reshape(-1, 3)
    for payload in (0.0, RATED_PAYLOAD_KG):
        inertia_z = swing_axis_inertia(q, payload)
        need = inertia_z.max() * lim["acceleration"]
        print(f"about the swing axis with {payload:5.1f} kg: {inertia_z.min():.1f}..{inertia_z.max():.1f} kg m^2; "
              f"the acceleration limit at the largest needs {need:.0f} N m (motor x{swing_motor_torque() / need:.2f})")
    flow = swing_motor_flow(lim["velocity"])
    share = 100 * flow / (PUMP_MAX_FLOW_LPM / 60000)
    print(f"swing motor: {swing_motor_torque():.1f} N m at {SWING_MOTOR['relief_mpa']} MPa relief; at the velocity "
          f"limit {flow * 60000:.2f} L/min = {share:.1f} % of the pump's {PUMP_MAX_FLOW_LPM} L/min")


# ----------------------------------------------------------------------------- hydraulics

CYLINDERS = tuple(f"{k}_cylinder" for k in LINKS)


def _rot(phi: np.ndarray, p) -> np.ndarray:
    """Planar point p (2,) turned by angles phi (...): shape (..., 2)."""
    c, s = np.cos(phi), np.sin(phi)
    return np.stack([c * p[0] - s * p[1], s * p[0] + c * p[1]], axis=-1)


def bucket_rod_end(q3: np.ndarray) -> np.ndarray:
    """Rod end D of the bucket cylinder in the arm frame (..., 2) for bucket angles q3 (...) (rad).

    D is where the circle of the guide link about C meets the circle of the bucket link
    about B (the bucket pin, which turns with the bucket about the bucket joint).
    """
    joint = np.array([LENGTHS["arm"], 0.0])
    b = joint + _rot(np.asarray(q3, float), BUCKET_LINKAGE["bucket_pin"])
    c = np.array(BUCKET_LINKAGE["guide_pivot"])
    lg, lb = BUCKET_LINKAGE["guide_link"], BUCKET_LINKAGE["bucket_link"]
    u = b - c
    d = np.linalg.norm(u, axis=-1)
    a = (lg**2 - lb**2 + d**2) / (2 * d)
    h2 = lg**2 - a**2
    if np.any(h2 <= 0):
        raise ValueError("the bucket linkage cannot be assembled at some of these angles")
    e = u / d[..., None]
    n = np.stack([-e[..., 1], e[..., 0]], axis=-1)
    return c + a[..., None] * e + (BUCKET_LINKAGE["branch"] * np.sqrt(h2))[..., None] * n


def transmission_sine(q3: np.ndarray) -> np.ndarray:
    """|sin| of the angle at D between the guide link and the bucket link (...): 0 at toggle."""
    joint = np.array([LENGTHS["arm"], 0.0])
    b = joint + _rot(np.asarray(q3, float), BUCKET_LINKAGE["bucket_pin"])
    d = bucket_rod_end(q3)
    dc, db = np.array(BUCKET_LINKAGE["guide_pivot"]) - d, b - d
    cross = dc[..., 0] * db[..., 1] - dc[..., 1] * db[..., 0]
    return np.abs(cross) / (BUCKET_LINKAGE["guide_link"] * BUCKET_LINKAGE["bucket_link"])


def cylinder_length(link: str, q: np.ndarray) -> np.ndarray:
    """Pin-to-pin length (m) of ``link``'s cylinder for that joint's angles q (...) (rad)."""
    q = np.asarray(q, float)
    if link == "boom":
        base = np.array(BOOM_CYLINDER_PINS["base"][1]) - np.array(BOOM_PIVOT)  # about the boom pivot
        d = _rot(q, BOOM_CYLINDER_PINS["rod"][1]) - base
    elif link == "arm":
        d = np.array([LENGTHS["boom"], 0.0]) + _rot(q, ARM_CYLINDER_PINS["rod"][1]) - np.array(ARM_CYLINDER_PINS["base"][1])
    else:
        d = bucket_rod_end(q) - np.array(BUCKET_CYLINDER_BASE[1])
    return np.linalg.norm(d, axis=-1)


def cylinder_figures(n: int = 4001, h: float = 1e-6) -> dict[str, dict[str, float]]:
    """Per cylinder over its joint's range: swept length, retracted length, stroke (m),
    moment arm dL/dq (m/rad, central differences) and the smallest torque (N m) the
    cylinder gives at relief pressure on its weaker (rod) side, against the effort limit."""
    eff = effort_limits()
    out = {}
    for link in LINKS:
        q = np.radians(np.linspace(*POSITION_LIMITS_DEG[link], n))
        length = cylinder_length(link, q)
        arm = (cylinder_length(link, q + h) - cylinder_length(link, q - h)) / (2 * h)
        retracted = math.floor(1000 * (length.min() - CYLINDER_END_CLEARANCE)) / 1000
        extended = math.ceil(1000 * (length.max() + CYLINDER_END_CLEARANCE)) / 1000
        bore, rod = CYLINDER_BORE_ROD[link]
        cap_area, rod_area = math.pi * bore**2 / 4, math.pi * (bore**2 - rod**2) / 4
        relief = RELIEF_PRESSURE_MPA * 1e6
        out[link] = {
            "L_min": float(length.min()),
            "L_max": float(length.max()),
            "retracted": round(retracted, 3),
            "stroke": round(extended - retracted, 3),
            "arm_min": float(np.abs(arm).min()),
            "arm_max": float(np.abs(arm).max()),
            "arm_sign": float(np.sign(arm[0])) if np.all(np.sign(arm) == np.sign(arm[0])) else 0.0,
            "push_torque_min": float(relief * cap_area * np.abs(arm).min()),
            "pull_torque_min": float(relief * rod_area * np.abs(arm).min()),
            "effort": eff[link],
        }
    return out


def _xz(p) -> str:
    return f"[{p[0]}, {p[1]}]"


def hydraulics_text() -> str:
    """hydraulics.yaml: cylinders, their pins and the bucket linkage, the pump and its work modes."""
    fig = cylinder_figures()
    rod_pins = {
        "boom": (BOOM_CYLINDER_PINS["base"], BOOM_CYLINDER_PINS["rod"]),
        "arm": (ARM_CYLINDER_PINS["base"], ARM_CYLINDER_PINS["rod"]),
        "bucket": (BUCKET_CYLINDER_BASE, ("linkage", None)),
    }
    lines = [
        "# Generated by robot_description/generate.py; edit that script, not this file.",
        "# SI units: m, m^3/s, Pa, W. Points are (x, z) in the planar frame named (x along",
        "# the link's chord, z towards the side a positive joint angle turns it to).",
        "# Sources and assumptions: robot_description/README.md, section Hydraulics.",
        "# base_link below is the upper structure's frame at swing 0, where the two coincide.",
        "joints:  # each joint's position in its parent frame",
        f"  boom_joint: {{frame: base_link, xz: {_xz(BOOM_PIVOT)}}}",
        f"  arm_joint: {{frame: boom, xz: {_xz((LENGTHS['boom'], 0.0))}}}",
        f"  bucket_joint: {{frame: arm, xz: {_xz((LENGTHS['arm'], 0.0))}}}",
        "cylinders:",
    ]
    for link, name in zip(LINKS, CYLINDERS):
        bore, rod = CYLINDER_BORE_ROD[link]
        (base_frame, base_xz), (rod_frame, rod_xz) = rod_pins[link]
        lines += [
            f"  {name}:",
            f"    joint: {link}_joint",
            f"    bore_m: {bore}",
            f"    rod_m: {rod}",
            f"    retracted_m: {fig[link]['retracted']}",
            f"    stroke_m: {fig[link]['stroke']}",
            f"    base_pin: {{frame: {base_frame}, xz: {_xz(base_xz)}}}",
        ]
        if rod_xz is not None:
            lines.append(f"    rod_pin: {{frame: {rod_frame}, xz: {_xz(rod_xz)}}}")
        else:
            lk = BUCKET_LINKAGE
            lines += [
                "    rod_pin: {frame: linkage}  # the rod end D of the four-bar below",
                "    linkage:",
                f"      guide_pivot: {{frame: arm, xz: {_xz(lk['guide_pivot'])}}}  # C",
                f"      bucket_pin: {{frame: bucket, xz: {_xz(lk['bucket_pin'])}}}  # B",
                f"      guide_link_m: {lk['guide_link']}  # |CD|",
                f"      bucket_link_m: {lk['bucket_link']}  # |BD|",
                f"      branch: {lk['branch']}  # D = M + branch * h * n, n = (C->B) turned +90 deg",
            ]
    modes = ", ".join(f"{k}: {v}" for k, v in WORK_MODES_W.items())
    lines += [
        "pump:",
        f"  max_flow_m3s: {PUMP_MAX_FLOW_LPM / 60000!r}  # {PUMP_MAX_FLOW_LPM} L/min",
        f"  relief_pa: {RELIEF_PRESSURE_MPA * 1e6}",
        f"  margin_pa: {LOAD_SENSING_MARGIN_MPA * 1e6}  # load-sensing margin above the highest load",
        f"  work_modes_w: {{{modes}}}  # available hydraulic power per work mode",
        f"  default_mode: {DEFAULT_WORK_MODE}",
    ]
    m = SWING_MOTOR
    lim = swing_limits()
    lines += [
        "swing_motor:  # a hydraulic motor turning a pinion in the swing bearing's ring gear; oil from the pump above",
        "  joint: swing_joint",
        f"  displacement_m3: {m['displacement_cm3'] / 1e6!r}  # per motor revolution ({m['displacement_cm3']} cm^3)",
        f"  gear_ratio: {m['gear_ratio']}  # motor revolutions per swing revolution",
        f"  relief_pa: {m['relief_mpa'] * 1e6}  # the swing circuit's crossover relief",
        f"  mechanical_efficiency: {m['mechanical_efficiency']}",
        f"  volumetric_efficiency: {m['volumetric_efficiency']}",
        "  # torque at the swing = relief_pa * displacement_m3 / (2 pi) * gear_ratio * mechanical_efficiency",
        f"  #   = {swing_motor_torque():.1f} N m (the URDF effort, {lim['effort']:.0f} N m, is it rounded down)",
        "  # oil = displacement_m3 * gear_ratio * swing speed / (2 pi) / volumetric_efficiency",
        f"  #   = {swing_motor_flow(lim['velocity']) * 60000:.2f} L/min at the velocity limit {lim['velocity']} rad/s",
    ]
    return "\n".join(lines) + "\n"


def print_hydraulic_check() -> None:
    """The --check lines for the cylinders and the bucket linkage."""
    fig = cylinder_figures()
    for link in LINKS:
        f = fig[link]
        extended = f["retracted"] + f["stroke"]
        print(
            f"{link:7s} cylinder L {f['L_min']:.4f}..{f['L_max']:.4f} m within retracted {f['retracted']:.3f} / "
            f"extended {extended:.3f} m (stroke {f['stroke']:.3f}, clearance {f['L_min'] - f['retracted']:.4f} / "
            f"{extended - f['L_max']:.4f} m, dead length {f['retracted'] - f['stroke']:.3f} m)"
        )
        print(
            f"        moment arm |dL/dq| {f['arm_min']:.4f}..{f['arm_max']:.4f} m/rad, sign {f['arm_sign']:+.0f}; "
            f"at relief {RELIEF_PRESSURE_MPA} MPa: push {f['push_torque_min']:.0f} N m, pull {f['pull_torque_min']:.0f} N m "
            f"vs effort {f['effort']:.0f} N m (margin x{min(f['push_torque_min'], f['pull_torque_min']) / f['effort']:.2f})"
        )
    q3 = np.radians(np.linspace(*POSITION_LIMITS_DEG["bucket"], 4001))
    print(f"bucket linkage: smallest |sin| of the transmission angle at D {transmission_sine(q3).min():.3f} (0 = toggle)")


# ----------------------------------------------------------------------------- URDF text


def _box(size, xyz, pitch=0.0, material="yellow"):
    return (
        f'    <visual>\n      <origin xyz="{xyz[0]:.4f} {xyz[1]:.4f} {xyz[2]:.4f}" rpy="0 {pitch:.4f} 0"/>\n'
        f'      <geometry><box size="{size[0]:.4f} {size[1]:.4f} {size[2]:.4f}"/></geometry>\n'
        f'      <material name="{material}"/>\n    </visual>\n'
    )


def _cyl(radius, length, xyz, rpy=(math.pi / 2, 0, 0), material="dark"):
    return (
        f'    <visual>\n      <origin xyz="{xyz[0]:.4f} {xyz[1]:.4f} {xyz[2]:.4f}" rpy="{rpy[0]:.4f} {rpy[1]:.4f} {rpy[2]:.4f}"/>\n'
        f'      <geometry><cylinder radius="{radius:.4f}" length="{length:.4f}"/></geometry>\n'
        f'      <material name="{material}"/>\n    </visual>\n'
    )


def _bar(p0, p1, width, depth, material="yellow"):
    """A box from planar point p0 to p1 (x, z) in the link frame."""
    dx, dz = p1[0] - p0[0], p1[1] - p0[1]
    length = math.hypot(dx, dz)
    pitch = -math.atan2(dz, dx)  # rotation about +y turns x towards -z
    mid = ((p0[0] + p1[0]) / 2, 0.0, (p0[1] + p1[1]) / 2)
    return _box((length, width, depth), mid, pitch, material)


def _inertial(link: str, payload: bool = False) -> str:
    m = INERTIALS[link][0]
    cx, cz = centroid(link)
    ixx, iyy, izz = np.diag(_link_inertia(link))
    return (
        f'    <inertial>\n      <origin xyz="{cx:.10f} 0 {cz:.10f}" rpy="0 0 0"/>\n'
        f'      <mass value="{m}"/>\n'
        f'      <inertia ixx="{ixx:.10f}" ixy="0" ixz="0" iyy="{iyy:.10f}" iyz="0" izz="{izz:.10f}"/>\n'
        f"    </inertial>\n"
    )


def _tensor_inertial(mass: float, com, inertia) -> str:
    """An <inertial> with a full tensor (products of inertia included) about ``com``, link axes."""
    i = inertia
    return (
        f'    <inertial>\n      <origin xyz="{com[0]:.10f} {com[1]:.10f} {com[2]:.10f}" rpy="0 0 0"/>\n'
        f'      <mass value="{mass}"/>\n'
        f'      <inertia ixx="{i[0, 0]:.10f}" ixy="{i[0, 1]:.10f}" ixz="{i[0, 2]:.10f}" '
        f'iyy="{i[1, 1]:.10f}" iyz="{i[1, 2]:.10f}" izz="{i[2, 2]:.10f}"/>\n'
        f"    </inertial>\n"
    )


def _swing_joint() -> str:
    """The swing: revolute about base_link's z axis, its origin base_link's."""
    lim = swing_limits()
    span = math.radians(SWING_RANGE_DEG)
    return (
        '  <joint name="swing_joint" type="revolute">\n    <parent link="base_link"/>\n'
        '    <child link="upper_structure"/>\n'
        '    <origin xyz="0 0 0" rpy="0 0 0"/>\n    <axis xyz="0 0 1"/>\n'
        f'    <limit lower="{-span:.6f}" upper="{span:.6f}" velocity="{lim["velocity"]}" effort="{lim["effort"]}"/>\n'
        "  </joint>\n"
    )


def _revolute(name, parent, child, xyz, lower, upper, velocity, effort):
    return (
        f'  <joint name="{name}" type="revolute">\n    <parent link="{parent}"/>\n    <child link="{child}"/>\n'
        f'    <origin xyz="{xyz[0]:.4f} 0 {xyz[1]:.4f}" rpy="0 0 0"/>\n    <axis xyz="0 -1 0"/>\n'
        f'    <limit lower="{math.radians(lower):.6f}" upper="{math.radians(upper):.6f}" '
        f'velocity="{velocity}" effort="{effort}"/>\n  </joint>\n'
    )


def _fixed(name, parent, child, xyz):
    return (
        f'  <joint name="{name}" type="fixed">\n    <parent link="{parent}"/>\n    <child link="{child}"/>\n'
        f'    <origin xyz="{xyz[0]:.4f} 0 {xyz[1]:.4f}" rpy="0 0 0"/>\n  </joint>\n'
    )


def urdf_text() -> str:
    """The URDF document as a string."""
    eff = effort_limits()
    L1, L2, L3 = (LENGTHS[k] for k in LINKS)
    base = (
        _box((1.30, 0.22, 0.28), (0.0, 0.39, 0.14), material="dark")
        + _box((1.30, 0.22, 0.28), (0.0, -0.39, 0.14), material="dark")
        + _cyl(0.14, 0.22, (0.51, 0.39, 0.14))
        + _cyl(0.14, 0.22, (-0.51, 0.39, 0.14))
        + _cyl(0.14, 0.22, (0.51, -0.39, 0.14))
        + _cyl(0.14, 0.22, (-0.51, -0.39, 0.14))
        + _box((0.80, 0.60, 0.12), (0.0, 0.0, 0.26), material="grey")
        + _cyl(0.35, 0.06, (0.0, 0.0, 0.33), rpy=(0, 0, 0), material="grey")
    )
    upper = (
        _box((1.00, 0.95, 0.20), (-0.15, 0.0, 0.46), material="yellow")
        + _box((0.30, 0.95, 0.38), (-0.52, 0.0, 0.55), material="grey")  # counterweight
        + _box((0.25, 0.30, 0.25), (0.10, 0.0, 0.65), material="yellow")  # boom foot
    )
    cab = (
        _box((0.55, 0.55, 0.80), (-0.05, 0.18, 0.95), material="yellow")  # cabin
        + _box((0.50, 0.50, 0.55), (0.0, 0.18, 0.95), material="glass")
    )
    boom = _bar((0.0, 0.0), (0.55 * L1, 0.30), 0.14, 0.16) + _bar((0.55 * L1, 0.30), (L1, 0.0), 0.14, 0.14)
    boom += _cyl(0.06, 0.18, (0.0, 0.0, 0.0)) + _cyl(0.05, 0.16, (L1, 0.0, 0.0))
    arm = _bar((-0.12, 0.06), (L2, 0.0), 0.12, 0.12) + _cyl(0.045, 0.14, (L2, 0.0, 0.0))
    bucket = (
        _bar((0.0, 0.0), (0.10, 0.20), 0.40, 0.03, "dark")  # back
        + _bar((0.10, 0.20), (0.34, 0.16), 0.40, 0.03, "dark")  # floor
        + _bar((0.34, 0.16), (L3, 0.0), 0.40, 0.03, "dark")  # lip
        + _box((0.30, 0.02, 0.18), (0.20, 0.20, 0.09), material="dark")  # side plates
        + _box((0.30, 0.02, 0.18), (0.20, -0.20, 0.09), material="dark")
        + _box((0.05, 0.38, 0.03), (L3, 0.0, 0.0), material="grey")  # teeth
    )
    materials = (
        '  <material name="yellow"><color rgba="0.95 0.72 0.10 1"/></material>\n'
        '  <material name="dark"><color rgba="0.20 0.20 0.22 1"/></material>\n'
        '  <material name="grey"><color rgba="0.45 0.45 0.48 1"/></material>\n'
        '  <material name="glass"><color rgba="0.55 0.75 0.90 0.6"/></material>\n'
    )
    parts = [
        '<?xml version="1.0"?>\n',
        "<!-- Generated by robot_description/generate.py; edit that script, not this file. -->\n",
        '<robot name="pc1012_excavator">\n',
        materials,
        '  <link name="base_link">\n' + base + "  </link>\n",
        '  <link name="upper_structure">\n' + _tensor_inertial(*upper_structure_inertial()) + upper + "  </link>\n",
        # The cab's mass is in upper_structure's inertial; this link only places its geometry.
        '  <link name="cab">\n' + cab + "  </link>\n",
        '  <link name="boom">\n' + _inertial("boom") + boom + "  </link>\n",
        '  <link name="arm">\n' + _inertial("arm") + arm + "  </link>\n",
        '  <link name="bucket">\n' + _inertial("bucket") + bucket + "  </link>\n",
        '  <link name="bucket_tip"/>\n',
        '  <link name="payload_point"/>\n',
        _swing_joint(),
        _fixed("cab_joint", "upper_structure", "cab", (0.0, 0.0)),
        _revolute(
            "boom_joint", "upper_structure", "boom", BOOM_PIVOT, *POSITION_LIMITS_DEG["boom"], VELOCITY["boom"], eff["boom"]
        ),
        _revolute("arm_joint", "boom", "arm", (L1, 0.0), *POSITION_LIMITS_DEG["arm"], VELOCITY["arm"], eff["arm"]),
        _revolute(
            "bucket_joint", "arm", "bucket", (L2, 0.0), *POSITION_LIMITS_DEG["bucket"], VELOCITY["bucket"], eff["bucket"]
        ),
        _fixed("bucket_tip_joint", "bucket", "bucket_tip", (L3, 0.0)),
        _fixed("payload_point_joint", "bucket", "payload_point", PAYLOAD_POINT),
        "</robot>\n",
    ]
    return "".join(parts)


def joint_limits_text() -> str:
    """joint_limits.yaml in the ROS/MoveIt convention (Table 3 accelerations and jerks)."""
    lines = [
        "# Generated by robot_description/generate.py (Table 3 of the source paper).",
        "# Limits that URDF cannot hold, in the ROS/MoveIt joint_limits convention.",
        "# max_dynamic_effort (N m) is this project's addition: the bound on tau - g",
        "# used when gravity is compensated (Table 3's torques).",
        "# rated_payload_kg is Table 1's loaded material: the load the effort limits are",
        "# sized for and the task references of the objective are planned at.",
        "# swing_joint is not in the paper: its figures and sources are in README.md, section",
        "# Swing; gravity has no moment about its vertical axis, so its dynamic effort is its effort.",
        "# machine_max_velocity and machine_max_jerk are the machine limit set's (this project's, README.md,",
        "# section The machine's own limits): no acceleration or effort caps there, the hydraulics decide.",
        f"rated_payload_kg: {RATED_PAYLOAD_KG}",
        "joint_limits:",
    ]
    swing, machine_jerk = swing_limits(), machine_jerk_limits()
    lines += [
        "  swing_joint:",
        "    has_acceleration_limits: true",
        f"    max_acceleration: {swing['acceleration']}",
        "    has_jerk_limits: true",
        f"    max_jerk: {swing['jerk']}",
        f"    max_dynamic_effort: {swing['effort']}",
        f"    machine_max_velocity: {swing['velocity']}  # the swing motor's speed",
        f"    machine_max_jerk: {machine_jerk['swing']}",
    ]
    for k in LINKS:
        lines += [
            f"  {k}_joint:",
            "    has_acceleration_limits: true",
            f"    max_acceleration: {ACCELERATION[k]}",
            "    has_jerk_limits: true",
            f"    max_jerk: {JERK[k]}",
            f"    max_dynamic_effort: {DYNAMIC_EFFORT[k]}",
            "    machine_max_velocity: null  # none: the pump's flow decides",
            f"    machine_max_jerk: {machine_jerk[k]}",
        ]
    return "\n".join(lines) + "\n"


def bucket_text() -> str:
    """bucket.yaml: the bucket's cutting edge and capacity (workbench/model/soil.py)."""
    e = BUCKET_EDGE
    return "\n".join([
        "# Generated by robot_description/generate.py; edit that script, not this file.",
        "# Sources and assumptions: robot_description/README.md, section Soil and the bucket's cutting edge.",
        "cutting_edge:",
        f"  width_m: {e['width_m']}  # the teeth's cutting width",
        f"  rake_deg: {e['rake_deg']}  # the teeth's angle from the horizontal while cutting",
        f"capacity_m3: {e['capacity_m3']}  # heaped",
    ]) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="print workspace and torque figures only")
    args = parser.parse_args()
    if args.check:
        paper = {"depth": 1.6, "height": 2.5, "radius": 2.55, "unloading": 1.75}
        for k, v in workspace_figures().items():
            print(f"{k:10s} model {v:.3f} m  paper {paper[k]:.3f} m  error {100 * (v / paper[k] - 1):+.1f} %")
        for k, t0, t in zip(LINKS, static_torques(0.0), static_torques(RATED_PAYLOAD_KG)):
            print(f"{k:7s} static torque empty {t0:6.1f} N m, with {RATED_PAYLOAD_KG} kg {t:6.1f} N m")
        print("effort limits", effort_limits())
        print_hydraulic_check()
        print_swing_check()
        print_machine_check()
        return
    (HERE / "excavator.urdf").write_text(urdf_text())
    (HERE / "joint_limits.yaml").write_text(joint_limits_text())
    (HERE / "hydraulics.yaml").write_text(hydraulics_text())
    (HERE / "bucket.yaml").write_text(bucket_text())
    print("wrote", *(HERE / name for name in ("excavator.urdf", "joint_limits.yaml", "hydraulics.yaml", "bucket.yaml")))


if __name__ == "__main__":
    main()
