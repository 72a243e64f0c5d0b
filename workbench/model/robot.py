"""URDF + ``joint_limits.yaml`` → :class:`RobotModel`, the arm as the planner sees it.

:func:`load_robot` reads the serial chain ``base → boom_joint → arm_joint →
bucket_joint`` from the URDF (joint origins, axes, inertials, limits), with the
fixed frames ``bucket_tip`` and ``payload_point`` expressed in the bucket link. The
``swing_joint`` above the arm is taken at 0 (folded into ``base_to_first``): this
is the planar arm every plan uses. :func:`load_machine` reads the whole four-joint
chain ``swing_joint → boom_joint → arm_joint → bucket_joint`` into the same
:class:`RobotModel` (the upper structure as its first link, and the swing motor),
for the spatial dynamics (:mod:`workbench.model.spatial_dynamics`).
Acceleration and jerk limits come from ``joint_limits.yaml`` (ROS/MoveIt form);
the cylinders and pump from ``hydraulics.yaml`` next to the URDF, when it exists.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass, field, fields, replace
from pathlib import Path

import numpy as np
import numpy.typing as npt
import yaml
import yourdfpy

from workbench.model.hydraulic_state import PumpCircuit
from workbench.model.hydraulics import HydraulicModel
from workbench.model.hydraulics_yaml import load_hydraulics
from workbench.model.machine_hydraulics import MachineHydraulics
from workbench.model.memo import LruCache, fingerprint
from workbench.model.swing_drive import SWING_JOINT, SwingDriveError, SwingMotor, load_swing_motor

ROBOT_DESCRIPTION = Path(__file__).resolve().parents[2] / "robot_description"
DEFAULT_URDF = ROBOT_DESCRIPTION / "excavator.urdf"
JOINT_NAMES = ("boom_joint", "arm_joint", "bucket_joint")
MACHINE_JOINT_NAMES = (SWING_JOINT, *JOINT_NAMES)
"""The four-joint chain of :func:`load_machine`: the swing, then the arm."""
TIP_FRAME = "bucket_tip"
PAYLOAD_FRAME = "payload_point"


@dataclass(frozen=True)
class JointLimits:
    """Per-joint limits, each an array of shape (3,) in joint order (SI units).

    Attributes:
        lower: position lower limits (rad).
        upper: position upper limits (rad).
        velocity: |q̇| limits (rad/s).
        acceleration: |q̈| limits (rad/s²).
        jerk: |q⃛| limits (rad/s³).
        effort: |τ| limits (N·m), gravity included (the URDF's effort).
        dynamic_effort: |τ − g| limits (N·m) for gravity compensated (Table 3).
        machine_velocity: |q̇| limits of the machine limit set (rad/s): the swing motor's speed; inf
            for a joint no velocity limit holds there (a cylinder's: the pump's flow decides).
        machine_jerk: |q⃛| bounds of the machine limit set (rad/s³), standing for the valves' response;
            NaN where the description gives none.
    """

    lower: npt.NDArray[np.float64]
    upper: npt.NDArray[np.float64]
    velocity: npt.NDArray[np.float64]
    acceleration: npt.NDArray[np.float64]
    jerk: npt.NDArray[np.float64]
    effort: npt.NDArray[np.float64]
    dynamic_effort: npt.NDArray[np.float64]
    machine_velocity: npt.NDArray[np.float64]
    machine_jerk: npt.NDArray[np.float64]

    KINDS = ("velocity", "acceleration", "jerk", "effort")

    def for_gravity(self, gravity: str) -> JointLimits:
        """The limits a plan uses: with ``compensated`` the effort bounds τ − g."""
        return replace(self, effort=self.dynamic_effort) if gravity == "compensated" else self

    def machine(self, unlimited: dict[str, float]) -> JointLimits:
        """The machine limit set: :attr:`machine_velocity` and :attr:`machine_jerk`, and no acceleration
        or effort limit (the hydraulics bound them: cylinder and swing-motor pressure at relief, the pump's
        flow and power). ``unlimited`` gives the value that stands for "no limit" per kind of :attr:`KINDS`
        (finite: the solvers take no infinite bound). Raises ValueError when a joint has no machine jerk."""
        if not np.all(np.isfinite(self.machine_jerk)):
            raise ValueError("the robot description gives no machine_max_jerk for some joint")
        none = {kind: np.full_like(self.velocity, unlimited[kind]) for kind in ("acceleration", "effort")}
        velocity = np.where(np.isfinite(self.machine_velocity), self.machine_velocity, unlimited["velocity"])
        return replace(self, velocity=velocity, jerk=self.machine_jerk.copy(), dynamic_effort=none["effort"], **none)

    def with_overrides(
        self, overrides: dict[str, dict[str, float]], joint_names: tuple[str, ...] = JOINT_NAMES
    ) -> JointLimits:
        """Copy with ``{kind: {joint_name: value}}`` replaced (kinds of :attr:`KINDS`);
        ``joint_names``: the joints in the arrays' order (the arm's; ``robot.joint_names``)."""
        if len(joint_names) != len(self.velocity):
            raise ValueError(f"{len(joint_names)} joint names for limits of {len(self.velocity)} joints")
        changes = {}
        for kind, per_joint in overrides.items():
            values = getattr(self, kind).copy()
            for joint, value in per_joint.items():
                values[joint_names.index(joint)] = float(value)
            changes[kind] = values
        return replace(self, **changes)

    def as_dict(self) -> dict[str, list[float]]:
        """The four dynamic limits as plain lists (for the trajectory file)."""
        return {k: getattr(self, k).tolist() for k in self.KINDS}


@dataclass(frozen=True)
class Link:
    """One moving link of the chain, in its parent's and its own frame.

    Attributes:
        name: URDF link name.
        origin_rotation: (3, 3) rotation of the joint origin in the parent frame.
        origin_translation: (3,) joint origin in the parent frame (m).
        axis: (3,) unit joint axis in the link frame.
        mass: link mass (kg).
        com: (3,) centre of mass in the link frame (m).
        inertia: (3, 3) inertia about the centre of mass, link axes (kg·m²).
    """

    name: str
    origin_rotation: npt.NDArray[np.float64]
    origin_translation: npt.NDArray[np.float64]
    axis: npt.NDArray[np.float64]
    mass: float
    com: npt.NDArray[np.float64]
    inertia: npt.NDArray[np.float64]

    @functools.cached_property
    def turn_parts(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """O, O[a]× and O[a]×² (3, 3) for the origin rotation O and axis a, so that the joint's
        frame at angle q is origin · Rot(a, q) = O + sin q · O[a]× + (1 − cos q) · O[a]×² (Rodrigues).
        Kept: the link frames are computed from them many times a plan."""
        a, o = self.axis, self.origin_rotation
        skew = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
        return o, o @ skew, o @ skew @ skew


@dataclass(frozen=True)
class RobotModel:
    """The excavator's serial chain: links, frames and limits, all arrays in joint order.

    :func:`load_robot` gives the planar arm (three joints, the swing at 0);
    :func:`load_machine` the four-joint chain with the swing first.

    Attributes:
        urdf_path: the URDF file it was read from.
        joint_names: actuated joints in chain order.
        base_to_first: (4, 4) transform from ``base_link`` to the first joint's frame at
            q = 0 (its origin; the first link's own origin is the identity).
        links: the moving links, one per joint.
        tip: (3,) bucket-tip position in the bucket frame (m).
        payload_point: (3,) payload point in the bucket frame (m).
        limits: the joint limits.
        gravity: (3,) gravity acceleration in the base frame (m/s²).
        hydraulics: cylinders and pump from ``hydraulics.yaml`` next to the URDF, or None
            when there is no such file.
        rated_payload_kg: the load the machine is rated for (kg): the task references of the
            objective are planned at it.
        swing_motor: the swing drive from ``hydraulics.yaml``'s ``swing_motor`` (the
            machine from :func:`load_machine` only; None for the planar arm).
    """

    urdf_path: Path
    joint_names: tuple[str, ...]
    base_to_first: npt.NDArray[np.float64]
    links: tuple[Link, ...]
    tip: npt.NDArray[np.float64]
    payload_point: npt.NDArray[np.float64]
    limits: JointLimits
    rated_payload_kg: float
    gravity: npt.NDArray[np.float64] = field(default_factory=lambda: np.array([0.0, 0.0, -9.81]))
    hydraulics: HydraulicModel | None = None
    swing_motor: SwingMotor | None = None

    @property
    def dof(self) -> int:
        return len(self.joint_names)

    @functools.cached_property
    def key(self) -> str:
        """:func:`~workbench.model.memo.fingerprint` of the whole description: what results computed from this
        robot are kept by (an equal robot finds them again; one with other limits does not)."""
        return fingerprint(self)

    @property
    def pump_circuit(self) -> PumpCircuit | None:
        """What the pump feeds, one actuator per joint: the cylinders (the arm), the swing motor and
        the cylinders (the machine); None without hydraulics.yaml."""
        if self.hydraulics is None or self.swing_motor is None:
            return self.hydraulics
        return MachineHydraulics(self.hydraulics, self.swing_motor)


class RobotDescriptionError(ValueError):
    """The URDF or joint_limits.yaml does not describe a usable excavator arm."""


def _rest_transform_to(urdf: yourdfpy.URDF, child_link: str) -> np.ndarray:
    """Product of joint origins from the root down to ``child_link``: the transform at rest.

    Every joint on the way must be fixed, except the swing, which is taken at 0 (where its
    transform is its origin).
    """
    chain = []
    link = child_link
    parents = {j.child: j for j in urdf.robot.joints}
    while link in parents:
        joint = parents[link]
        chain.append(joint)
        link = joint.parent
    transform = np.eye(4)
    for joint in reversed(chain):
        if joint.type != "fixed" and joint.name != SWING_JOINT:
            raise RobotDescriptionError(f"joint {joint.name!r} above the arm must be fixed, is {joint.type}")
        transform = transform @ (joint.origin if joint.origin is not None else np.eye(4))
    return transform


def _carried_mass(urdf: yourdfpy.URDF, link: str) -> str | None:
    """A link with mass hanging from ``link`` by fixed joints, or None (the chain would miss it)."""
    children = [j.child for j in urdf.robot.joints if j.parent == link and j.type == "fixed"]
    for child in children:
        inertial = urdf.link_map[child].inertial
        if inertial is not None and inertial.mass and inertial.mass > 0:
            return child
        deeper = _carried_mass(urdf, child)
        if deeper:
            return deeper
    return None


def load_robot(urdf_path: str | Path = DEFAULT_URDF, joint_limits_path: str | Path | None = None) -> RobotModel:
    """Read the excavator arm from its URDF and ``joint_limits.yaml`` (default: next to the URDF).

    The three arm joints, with the swing (if the URDF has one) taken at 0: the planar arm.
    """
    return _load_chain(Path(urdf_path), JOINT_NAMES, joint_limits_path)


@functools.cache
def bundled_robot() -> RobotModel:
    """:func:`load_robot` of the bundled excavator, once per process: one model, so the planner's caches
    (kept per model) serve every plan made with it (a sweep's jobs, the analysis process's plans)."""
    return load_robot()


def load_machine(urdf_path: str | Path = DEFAULT_URDF, joint_limits_path: str | Path | None = None) -> RobotModel:
    """Read the four-joint chain ``swing_joint, boom_joint, arm_joint, bucket_joint``.

    The first link is the upper structure (counterweight, cab and all that swings); the
    limits are the four joints' (the swing's from the URDF and ``joint_limits.yaml`` like
    the arm's), and ``swing_motor`` the swing drive from ``hydraulics.yaml`` next to the
    URDF (None without that file). The planar
    kinematics and :class:`~workbench.model.dynamics.ArmDynamics` refuse this model (its first
    axis is vertical); :class:`~workbench.model.spatial_dynamics.SpatialDynamics` and
    :func:`~workbench.model.kinematics.link_frames` take it.

    Raises:
        RobotDescriptionError: the URDF has no swing joint above the boom, or a file is unusable.
    """
    urdf_path = Path(urdf_path)
    robot = _load_chain(urdf_path, MACHINE_JOINT_NAMES, joint_limits_path)
    hydraulics_path = urdf_path.parent / "hydraulics.yaml"
    if not hydraulics_path.exists():
        return robot
    try:
        motor = load_swing_motor(hydraulics_path)
    except SwingDriveError as exc:
        raise RobotDescriptionError(str(exc)) from exc
    return replace(robot, swing_motor=motor)


def has_swing(robot: RobotModel) -> bool:
    """Whether ``robot`` is the four-joint machine (its first joint the swing)."""
    return robot.joint_names[0] == SWING_JOINT


def planar_arm_of(machine: RobotModel) -> RobotModel:
    """The machine's arm with the swing at 0: :func:`load_robot`'s model, built from ``machine``.

    The boom joint's origin (in the upper structure, which is base_link's frame at swing 0)
    is folded into ``base_to_first``, as :func:`load_robot` does; the limits are the arm's
    three columns of the machine's, so a machine with changed ranges keeps them here.
    """
    if not has_swing(machine):
        raise ValueError(f"not a machine with a swing: joints {machine.joint_names}")
    return _derived(_PLANAR_ARMS, machine, _planar_arm)


def _planar_arm(machine: RobotModel) -> RobotModel:
    boom = machine.links[1]
    origin = np.eye(4)
    origin[:3, :3], origin[:3, 3] = boom.origin_rotation, boom.origin_translation
    limits = JointLimits(**{f.name: getattr(machine.limits, f.name)[1:] for f in fields(JointLimits)})
    first = replace(boom, origin_rotation=np.eye(3), origin_translation=np.zeros(3))
    return replace(machine, joint_names=machine.joint_names[1:], base_to_first=machine.base_to_first @ origin,
                   links=(first, *machine.links[2:]), limits=limits, swing_motor=None)


def machine_of(robot: RobotModel) -> RobotModel:
    """The four-joint machine that ``robot``, the planar arm, swings on (``robot`` itself if it is one).

    Its swing comes from ``robot``'s URDF (the upper structure, the swing's limits and motor,
    read once per URDF); the arm's limits, hydraulics and rated payload are ``robot``'s own, so
    an arm with changed limits keeps them on the machine.
    """
    if has_swing(robot):
        return robot
    return _derived(_MACHINES, robot, _machine)


def _machine(robot: RobotModel) -> RobotModel:
    machine = _machine_at(robot.urdf_path)
    limits = JointLimits(**{f.name: np.concatenate([getattr(machine.limits, f.name)[:1], getattr(robot.limits, f.name)])
                            for f in fields(JointLimits)})
    return replace(machine, limits=limits, hydraulics=robot.hydraulics, rated_payload_kg=robot.rated_payload_kg)


@functools.lru_cache(maxsize=4)
def _machine_at(urdf_path: Path) -> RobotModel:
    return load_machine(urdf_path)


_MACHINES: LruCache[RobotModel] = LruCache(16)
"""The machine made from each arm (by the arm's key): the same object every time, so what is kept per robot
object downstream (its link frames' turning parts) is found again."""
_PLANAR_ARMS: LruCache[RobotModel] = LruCache(16)
"""The planar arm of each machine, by the machine's key."""


def _derived(cache: LruCache[RobotModel], model: RobotModel, build: Callable[[RobotModel], RobotModel]) -> RobotModel:
    return cache.get(model.key, lambda: build(model))


def _optional(entry: dict, key: str, absent: float) -> float:
    """``entry[key]`` as a float; ``absent`` when the key is missing or null."""
    value = entry.get(key)
    return absent if value is None else float(value)


def _load_chain(urdf_path: Path, joint_names: tuple[str, ...], joint_limits_path: str | Path | None) -> RobotModel:
    """The serial chain of ``joint_names`` (each hanging from the previous one's link)."""
    urdf = yourdfpy.URDF.load(str(urdf_path), load_meshes=False, build_scene_graph=False)
    joints = {j.name: j for j in urdf.robot.joints}
    missing = [n for n in joint_names if n not in joints]
    if missing:
        raise RobotDescriptionError(f"{urdf_path}: missing joints {missing}")
    links = []
    for i, name in enumerate(joint_names):
        joint = joints[name]
        if joint.type != "revolute":
            raise RobotDescriptionError(f"{name} must be revolute, is {joint.type}")
        if i > 0 and joint.parent != joints[joint_names[i - 1]].child:
            raise RobotDescriptionError(f"{name} must hang from {joints[joint_names[i - 1]].child}")
        inertial = urdf.link_map[joint.child].inertial
        if inertial is None:
            raise RobotDescriptionError(f"link {joint.child!r} has no <inertial>")
        carried = _carried_mass(urdf, joint.child)
        if carried is not None:
            raise RobotDescriptionError(
                f"link {carried!r} is fixed to {joint.child!r} and has mass: merge it into {joint.child!r}'s <inertial>"
            )
        com_t = inertial.origin if inertial.origin is not None else np.eye(4)
        rot = com_t[:3, :3]
        origin = joint.origin if (i > 0 and joint.origin is not None) else np.eye(4)
        links.append(
            Link(
                name=joint.child,
                origin_rotation=origin[:3, :3].copy(),
                origin_translation=origin[:3, 3].copy(),
                axis=np.asarray(joint.axis, float) / np.linalg.norm(joint.axis),
                mass=float(inertial.mass),
                com=com_t[:3, 3].copy(),
                inertia=rot @ np.asarray(inertial.inertia, float) @ rot.T,
            )
        )
    first = joints[joint_names[0]]
    base_to_first = _rest_transform_to(urdf, first.parent) @ (first.origin if first.origin is not None else np.eye(4))
    bucket = joints[joint_names[-1]].child
    frames = {}
    for frame in (TIP_FRAME, PAYLOAD_FRAME):
        joint = next((j for j in urdf.robot.joints if j.child == frame), None)
        if joint is None or joint.parent != bucket or joint.type != "fixed":
            raise RobotDescriptionError(f"frame {frame!r} must be a fixed child of {bucket!r}")
        frames[frame] = joint.origin[:3, 3].copy()

    limits_path = Path(joint_limits_path) if joint_limits_path else urdf_path.parent / "joint_limits.yaml"
    try:
        description = yaml.safe_load(limits_path.read_text())
        extra = description["joint_limits"]
        rated_payload_kg = float(description["rated_payload_kg"])
        acceleration = [float(extra[n]["max_acceleration"]) for n in joint_names]
        jerk = [float(extra[n]["max_jerk"]) for n in joint_names]
        dynamic_effort = [float(extra[n]["max_dynamic_effort"]) for n in joint_names]
        machine_velocity = [_optional(extra[n], "machine_max_velocity", np.inf) for n in joint_names]
        machine_jerk = [_optional(extra[n], "machine_max_jerk", np.nan) for n in joint_names]
    except (OSError, KeyError, TypeError, ValueError) as exc:
        raise RobotDescriptionError(f"{limits_path}: cannot read acceleration/jerk limits ({exc})") from exc
    lim = [joints[n].limit for n in joint_names]
    limits = JointLimits(
        lower=np.array([x.lower for x in lim], float),
        upper=np.array([x.upper for x in lim], float),
        velocity=np.array([x.velocity for x in lim], float),
        acceleration=np.array(acceleration),
        jerk=np.array(jerk),
        effort=np.array([x.effort for x in lim], float),
        dynamic_effort=np.array(dynamic_effort),
        machine_velocity=np.array(machine_velocity),
        machine_jerk=np.array(machine_jerk),
    )
    hydraulics_path = urdf_path.parent / "hydraulics.yaml"
    hydraulics = load_hydraulics(hydraulics_path) if hydraulics_path.exists() else None
    return RobotModel(
        urdf_path=urdf_path,
        joint_names=joint_names,
        base_to_first=base_to_first,
        links=tuple(links),
        tip=frames[TIP_FRAME],
        payload_point=frames[PAYLOAD_FRAME],
        limits=limits,
        hydraulics=hydraulics,
        rated_payload_kg=rated_payload_kg,
    )
