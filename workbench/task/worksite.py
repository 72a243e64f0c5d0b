"""The work site around the machine: the ground with its dig area, a truck, keep-out boxes.

Plain frozen data (hashable, so a :class:`~workbench.task.request.PlanRequest` holding one stays
hashable). Each field is declared once (:func:`measured`: its kind of number, span or list bound), and
both the file's schema (:mod:`workbench.task.scenario`) and :func:`check_scene`, part of the request's
one input contract (:meth:`PlanRequest.validate <workbench.task.request.PlanRequest.validate>`), read
that declaration: types and ranges (:data:`SCENE_RANGES`, :data:`MAX_KEEP_OUT`; positions within
:data:`~workbench.task.work_bounds.COORDINATE_RANGE_M`, the waypoints' range), each refusal a
:class:`~workbench.task.request.RequestError` naming the field; :mod:`workbench.task.clearance_geometry`
turns it into trimesh boxes, and :mod:`workbench.app.scene` draws the same boxes. Everything is
in ``base_link`` metres (x forward, y left, z up; the tracks stand on z = 0) and radians.

Every solid is a box: :meth:`Scene.boxes` lists them, each with the name a clearance message
uses. The ground outside the dig area is four slabs around the dug-out box and one under its
floor (they overlap, so no seam is left open).

The default truck is an assumption, not a data sheet: a tracked carrier dumper of the size a
1 t excavator loads (the PC1012 class of the paper), its skip rim at 0.9 m, 0.85 m below the
paper's maximum unloading height of 1.75 m (Table 1), so the bucket, 0.42 m from joint to teeth,
can pass over it.
"""

from __future__ import annotations

import math
import types
import typing
from dataclasses import MISSING, dataclass, field, fields, is_dataclass
from typing import Any

import numpy as np

from workbench.task.request_errors import MAX_QUOTE, RequestError, finite_float, shorten
from workbench.task.work_bounds import COORDINATE_RANGE_M, PITCH_RANGE_RAD

GROUND_EXTENT_M = 40.0
"""Half-width of the ground slabs around base_link (m): far beyond the arm's reach of ~3 m."""
GROUND_THICKNESS_M = 5.0
"""Thickness of the ground slabs (m): deeper than any trench the arm reaches (1.6 m)."""
SCENE_RANGES: dict[str, tuple[float, float]] = {
    "margin_m": (0.0, 1.0),
    "height_m": (-COORDINATE_RANGE_M, COORDINATE_RANGE_M),
    "coordinate_m": (-COORDINATE_RANGE_M, COORDINATE_RANGE_M),
    "depth_m": (0.01, 100.0),
    "size_m": (0.01, 100.0),
    "floor_height_m": (0.0, 20.0),
    "gap_m": (0.0, 20.0),
    "yaw_rad": (-PITCH_RANGE_RAD, PITCH_RANGE_RAD),
}
"""Closed range of each kind of number in a ``scene`` (m, rad): positions within the waypoints' range,
sizes from 1 cm to 100 m."""
MAX_KEEP_OUT = 100
"""Most keep-out boxes in a scene."""


def measured(kind: str | None = None, default: Any = MISSING, span: bool = False, most: int | None = None) -> Any:
    """A scene field declared once for its checks and its file schema: its numbers are of ``kind``
    (:data:`SCENE_RANGES`), a ``span`` is ``[low, high]`` with high at least a size above low, and ``most``
    bounds a list's length. ``default``: the field's default (none: the field is required)."""
    meta = {"kind": kind, "span": span, "most": most}
    return field(metadata=meta) if default is MISSING else field(default=default, metadata=meta)


@dataclass(frozen=True)
class DigArea:
    """Where the bucket may go below the ground: a box dug out of it, from the surface to its floor."""

    x_m: tuple[float, float] = measured("coordinate_m", span=True)
    """(x_min, x_max) of the dug-out box in base_link (m)."""
    y_m: tuple[float, float] = measured("coordinate_m", (-1.0, 1.0), span=True)
    """(y_min, y_max) of the dug-out box (m)."""
    depth_m: float = measured("depth_m", 2.0)
    """Depth of its floor below the ground surface (m)."""


@dataclass(frozen=True)
class Ground:
    """The ground: solid below ``height_m`` except in the dig area."""

    height_m: float = measured("height_m", 0.0)
    """z of the ground surface in base_link (m); the tracks stand on 0."""
    dig_area: DigArea | None = None
    """The dug-out box; None: nothing may go below the surface."""


@dataclass(frozen=True)
class TruckBed:
    """The truck's bed (skip): a floor on a solid chassis and four side walls."""

    length_m: float = measured("size_m", 1.2)
    """Outer length along the truck (m). Assumed: a 1 t carrier dumper's skip."""
    width_m: float = measured("size_m", 1.0)
    """Outer width across the truck (m). Assumed."""
    floor_height_m: float = measured("floor_height_m", 0.55)
    """Height of the bed's floor above the ground (m); everything below it (chassis, tracks) is solid. Assumed."""
    side_height_m: float = measured("size_m", 0.35)
    """Height of the side walls above the floor (m): the rim is at floor + side. Assumed."""
    wall_m: float = measured("size_m", 0.04)
    """Thickness of the side walls (m). Assumed."""

    @property
    def volume_m3(self) -> float:
        """What the bed holds struck level with its rim (m³): its inside, floor to rim."""
        return (self.length_m - 2 * self.wall_m) * (self.width_m - 2 * self.wall_m) * self.side_height_m


@dataclass(frozen=True)
class TruckCab:
    """The truck's cab (or engine and operator's platform): a box ahead of the bed, standing on the ground."""

    length_m: float = measured("size_m", 0.6)
    """Length along the truck (m). Assumed."""
    width_m: float = measured("size_m", 1.0)
    """Width across the truck (m). Assumed."""
    height_m: float = measured("size_m", 1.5)
    """Height of its top above the ground (m), a carrier's roll-over frame. Assumed."""
    gap_m: float = measured("gap_m", 0.1)
    """Gap between the bed's front wall and the cab (m). Assumed."""


@dataclass(frozen=True)
class Truck:
    """A truck standing on the ground; its own frame has x forward (bed → cab), z up."""

    position_m: tuple[float, float] = measured("coordinate_m")
    """(x, y) of the bed's centre in base_link (m)."""
    yaw_rad: float = measured("yaw_rad", 0.0)
    """Heading of the truck's forward axis from base_link's +x about z (rad)."""
    bed: TruckBed = TruckBed()
    """The bed."""
    cab: TruckCab | None = TruckCab()
    """The cab ahead of the bed; None: no cab."""


@dataclass(frozen=True)
class KeepOut:
    """A box no part of the arm may enter (a wall, a pipe, a person's place)."""

    name: str
    """What to call it in messages."""
    center_m: tuple[float, float, float] = measured("coordinate_m")
    """Centre in base_link (m)."""
    size_m: tuple[float, float, float] = measured("size_m")
    """Extents along its own x, y, z (m)."""
    yaw_rad: float = measured("yaw_rad", 0.0)
    """Turn of its x axis from base_link's +x about z (rad)."""


@dataclass(frozen=True)
class SolidBox:
    """One solid box of the scene, as the clearance check and the 3D view take it.

    Attributes:
        name: the obstacle it belongs to, as a message names it (``"truck's near side"``).
        group: ``ground``, ``truck`` or ``keep-out`` (the colour it is drawn in).
        center: (3,) centre in base_link (m).
        size: (3,) extents along its own axes (m).
        yaw: turn about z of its axes from base_link's (rad).
        drawn: whether the 3D view draws it (the ground slabs are shown by the grid instead).
    """

    name: str
    group: str
    center: tuple[float, float, float]
    size: tuple[float, float, float]
    yaw: float = 0.0
    drawn: bool = True

    def transform(self) -> np.ndarray:
        """(4, 4) pose of the box's centre in base_link."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        t = np.eye(4)
        t[:2, :2] = [[c, -s], [s, c]]
        t[:3, 3] = self.center
        return t


@dataclass(frozen=True)
class Scene:
    """The obstacles around the machine (all optional; an empty scene has none)."""

    ground: Ground | None = None
    """The ground and its dig area; None: no ground check."""
    truck: Truck | None = None
    """The truck to load; None: no truck."""
    keep_out: tuple[KeepOut, ...] = measured(default=(), most=MAX_KEEP_OUT)
    """Boxes the arm must keep out of."""
    margin_m: float = measured("margin_m", 0.05)
    """Clearance the arm keeps from every obstacle (m); less is refused."""

    def boxes(self) -> tuple[SolidBox, ...]:
        """Every solid of the scene as a box."""
        out: list[SolidBox] = []
        if self.ground is not None:
            out += _ground_boxes(self.ground)
        if self.truck is not None:
            out += _truck_boxes(self.truck, self.ground.height_m if self.ground is not None else 0.0)
        out += [SolidBox(f"keep-out box {k.name!r}", "keep-out", k.center_m, k.size_m, k.yaw_rad) for k in self.keep_out]
        return tuple(out)


def _ground_boxes(ground: Ground) -> list[SolidBox]:
    h, e, d = ground.height_m, GROUND_EXTENT_M, GROUND_THICKNESS_M
    name = "ground outside the dig area"
    dig = ground.dig_area
    if dig is None:
        return [SolidBox("ground", "ground", (0.0, 0.0, h - d / 2), (2 * e, 2 * e, d), drawn=False)]
    (x0, x1), (y0, y1) = dig.x_m, dig.y_m
    floor = h - dig.depth_m

    def slab(xa: float, xb: float, ya: float, yb: float, za: float, zb: float, what: str = name) -> SolidBox:
        return SolidBox(what, "ground", ((xa + xb) / 2, (ya + yb) / 2, (za + zb) / 2), (xb - xa, yb - ya, zb - za),
                        drawn=False)

    bottom = min(floor, h) - d
    return [
        slab(-e, x0, -e, e, bottom, h),  # behind the dig area (under the machine)
        slab(x1, e, -e, e, bottom, h),  # beyond it
        slab(x0 - d, x1 + d, -e, y0, bottom, h),  # to its right (overlapping the two above by d)
        slab(x0 - d, x1 + d, y1, e, bottom, h),  # to its left
        slab(x0 - d, x1 + d, y0 - d, y1 + d, bottom, floor, "floor of the dig area"),
    ]


def _truck_boxes(truck: Truck, ground_z: float) -> list[SolidBox]:
    """Bed chassis, four walls and cab, laid out in the truck's frame (on the ground at ``ground_z``)
    and turned by its yaw."""
    bed, cab = truck.bed, truck.cab
    half_l, half_w, w = bed.length_m / 2, bed.width_m / 2, bed.wall_m
    wall_z = bed.floor_height_m + bed.side_height_m / 2
    local = [  # (name, centre (x, y, z) in the truck's frame, size along its axes)
        ("truck's bed floor and chassis", (0.0, 0.0, bed.floor_height_m / 2), (bed.length_m, bed.width_m, bed.floor_height_m)),
        ("truck's rear wall", (-half_l + w / 2, 0.0, wall_z), (w, bed.width_m, bed.side_height_m)),
        ("truck's front wall", (half_l - w / 2, 0.0, wall_z), (w, bed.width_m, bed.side_height_m)),
        ("truck's right side", (0.0, -half_w + w / 2, wall_z), (bed.length_m, w, bed.side_height_m)),
        ("truck's left side", (0.0, half_w - w / 2, wall_z), (bed.length_m, w, bed.side_height_m)),
    ]
    if cab is not None:
        local.append(("truck's cab", (half_l + cab.gap_m + cab.length_m / 2, 0.0, cab.height_m / 2),
                      (cab.length_m, cab.width_m, cab.height_m)))
    c, s = math.cos(truck.yaw_rad), math.sin(truck.yaw_rad)
    x, y = truck.position_m
    return [SolidBox(name, "truck", (x + c * px - s * py, y + s * px + c * py, ground_z + pz), size, truck.yaw_rad)
            for name, (px, py, pz), size in local]


# ---------------------------------------------------------------------------------------------
# The scene's checks: types and ranges, each refusal naming the field as the file writes it.


def _scene_number(where: str, value: Any, kind: str) -> float:
    lo, hi = SCENE_RANGES[kind]
    f = finite_float(value)
    if f is None or not lo <= f <= hi:
        raise RequestError(f"{where}: must be a finite number from {lo:g} to {hi:g}, got {shorten(value)}")
    return f


def _scene_vector(where: str, value: Any, n: int, kind: str) -> tuple[float, ...]:
    if not (isinstance(value, tuple) and len(value) == n):
        raise RequestError(f"{where}: expected {n} numbers, got {shorten(value)}")
    return tuple(_scene_number(f"{where}[{i}]", v, kind) for i, v in enumerate(value))


def _scene_range(where: str, value: Any) -> None:
    lo, hi = _scene_vector(where, value, 2, "coordinate_m")
    if not hi - lo >= SCENE_RANGES["size_m"][0]:
        raise RequestError(f"{where}: must be [low, high] with high at least {SCENE_RANGES['size_m'][0]:g} m above low, "
                           f"got {shorten(list(value))}")


def _of_type(where: str, value: Any, cls: type, optional: bool = False) -> bool:
    """Whether ``value`` is to be checked (an instance of ``cls``; None when optional is skipped)."""
    if optional and value is None:
        return False
    if not isinstance(value, cls):
        none = " or null" if optional else ""
        raise RequestError(f"{where}: expected a {cls.__name__}{none}, got {shorten(value)}")
    return True


def scene_field_type(cls: type, name: str) -> tuple[Any, bool]:
    """The declared type of field ``name`` of scene class ``cls`` without ``None``, and whether None may stand
    for it."""
    hint = typing.get_type_hints(cls)[name]
    if isinstance(hint, types.UnionType) and type(None) in hint.__args__:
        (inner,) = [a for a in hint.__args__ if a is not type(None)]
        return inner, True
    return hint, False


def check_scene(scene: Any) -> None:
    """Raise :class:`RequestError` naming the first bad field of ``scene`` (``scene.truck.bed.width_m``…), in the
    order its classes declare them, by what each field's declaration says (:func:`measured`)."""
    _check(scene, Scene, "scene")


def _check(value: Any, cls: type, where: str, optional: bool = False) -> None:
    if not _of_type(where, value, cls, optional):
        return
    for f in fields(cls):
        at, v = f"{where}.{f.name}", getattr(value, f.name)
        kind, may_be_none = scene_field_type(cls, f.name)
        if is_dataclass(kind):
            _check(v, kind, at, may_be_none)  # type: ignore[arg-type]
        elif kind is str:  # a keep-out box's name
            if not (isinstance(v, str) and 1 <= len(v) <= MAX_QUOTE):
                raise RequestError(f"{at}: must be a string of 1 to {MAX_QUOTE} characters, got {shorten(v)}")
        elif typing.get_args(kind)[-1:] == (Ellipsis,):  # a list of boxes
            most = f.metadata["most"]
            if not isinstance(v, tuple) or len(v) > most:
                raise RequestError(f"{at}: expected at most {most} boxes, got {shorten(v)}")
            for k, item in enumerate(v):
                _check(item, typing.get_args(kind)[0], f"{at}[{k}]")
        elif typing.get_origin(kind) is tuple:
            if f.metadata["span"]:
                _scene_range(at, v)
            else:
                _scene_vector(at, v, len(typing.get_args(kind)), f.metadata["kind"])
        else:
            _scene_number(at, v, f.metadata["kind"])
    if cls is TruckBed and not 2 * value.wall_m < min(value.length_m, value.width_m):
        raise RequestError(f"{where}.wall_m: two walls of {value.wall_m:g} m must fit in the bed's "
                           f"length and width, got {shorten(value.wall_m)}")
