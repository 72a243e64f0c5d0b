"""Scenario files: their schema, the one parser of scenario JSON, and the built-in scenarios.

A scenario file is a JSON object with ``waypoints`` (a list of ``[x, z, pitch]``, or of
``[x, y, z, pitch]`` about the swing axis) and
any other field of :class:`~workbench.task.request.PlanRequest`; :class:`ScenarioFile` is
its schema, published as ``workbench/task/scenario.schema.json`` (:func:`json_schema`).
A trajectory file (``format`` :data:`TRAJECTORY_FORMAT`) is read for its ``request``
block, so a plan can be replanned from its output.

:func:`parse_scenario` is the one parser (CLI, GUI upload, Python). It refuses, each
with a :class:`~workbench.task.request.RequestError` naming the field and quoting the value
shortened: more than :data:`MAX_SCENARIO_BYTES` (a trajectory file up to
:data:`MAX_TRAJECTORY_BYTES`, of which only ``format`` and ``request`` are decoded),
bytes that are not UTF-8, text that is not strict JSON (``NaN``, ``Infinity``),
numbers beyond float range (``1e999``, a 400-digit integer), nesting deeper than
:data:`MAX_DEPTH`, unknown keys and wrong JSON types (the schema, decoded by msgspec);
then :meth:`PlanRequest.validate` checks ranges and choices.
"""

from __future__ import annotations

import ast
import inspect
import json
import types
import typing
from dataclasses import MISSING, fields, is_dataclass
from pathlib import Path
from typing import Annotated, Any

import msgspec
from msgspec import UNSET, UnsetType

from workbench.task import request as request_module
from workbench.task import worksite
from workbench.task.request import (
    CHOICES,
    EFFECTIVELY_ABSENT,
    LIMIT_RANGES,
    LIMIT_UNITS,
    MAX_WAYPOINTS,
    RANGES,
    PlanRequest,
    RequestError,
)
from workbench.task.request_errors import MAX_QUOTE, shorten, shorten_path
from workbench.task.scenario_errors import MAX_DEPTH as MAX_DEPTH  # re-exported: the limit belongs to the file format
from workbench.task.scenario_errors import Schema, decode, utf8
from workbench.task.work_bounds import COORDINATE_RANGE_M, PITCH_RANGE_RAD
from workbench.task.worksite import SCENE_RANGES

MAX_SCENARIO_BYTES = 1_000_000
"""Largest scenario file (and largest ``request`` block of a trajectory file), bytes; refused before reading."""
MAX_TRAJECTORY_BYTES = 256_000_000
"""Largest trajectory file read as a scenario (only its ``format`` and ``request`` are decoded)."""
TRAJECTORY_FORMAT = "excavator-workbench/trajectory@1"
SCHEMA_PATH = Path(__file__).with_name("scenario.schema.json")
"""The published JSON Schema of :class:`ScenarioFile` (regenerate: ``python -m workbench.task.scenario``)."""


# ---------------------------------------------------------------------------------------------
# The schema: JSON types here; ranges and choices are PlanRequest.validate's, shown in the JSON
# Schema from the same constants (RANGES, LIMIT_RANGES, CHOICES).


def _number(key: str) -> Any:
    lo, hi = RANGES[key]
    return Annotated[float, msgspec.Meta(extra_json_schema={"minimum": lo, "maximum": hi})]


def _choice(key: str) -> Any:
    return Annotated[str, msgspec.Meta(extra_json_schema={"enum": list(CHOICES[key])})]


def _limit(kind: str) -> dict[str, Any]:
    lo, hi = LIMIT_RANGES[kind]
    return {"type": "object", "description": f"{kind} limit per joint name, {LIMIT_UNITS[kind]}",
            "additionalProperties": {"anyOf": [{"type": "number", "minimum": lo, "maximum": hi},
                                               {"type": "number", "minimum": EFFECTIVELY_ABSENT}]}}


# [x, z, pitch] or [x, y, z, pitch]; PlanRequest.validate wants every waypoint of one form.
Waypoint = Annotated[list[float], msgspec.Meta(min_length=3, max_length=4)]
Waypoints = Annotated[list[Waypoint], msgspec.Meta(extra_json_schema={"minItems": 2, "maxItems": MAX_WAYPOINTS})]
Limits = dict[str, dict[str, float]]

def _scene_struct(cls: type, path: str, made: dict[str, tuple[type, type]]) -> type:
    """The msgspec struct of scene class ``cls`` (at ``path`` in the file), made from its declaration
    (:func:`~workbench.task.worksite.measured`): absent fields UNSET, so the dataclass's own defaults apply;
    ``made`` gains it and the structs of the classes it holds, by path."""
    members: list[tuple[Any, ...]] = []
    for f in fields(cls):
        kind, may_be_none = worksite.scene_field_type(cls, f.name)
        wire = _scene_wire(kind, f, f"{path}.{f.name}", made)
        wire = wire | None if may_be_none else wire
        required = f.default is MISSING and f.default_factory is MISSING
        members.append((f.name, wire) if required else (f.name, wire | UnsetType, UNSET))
    struct = msgspec.defstruct(cls.__name__, members, forbid_unknown_fields=True, module=__name__)
    made[path] = (struct, cls)
    return struct


def _scene_wire(kind: Any, f: Any, path: str, made: dict[str, tuple[type, type]]) -> Any:
    """The JSON type of one scene field of declared type ``kind`` (its None aside)."""
    if is_dataclass(kind):
        return _scene_struct(kind, path, made)  # type: ignore[arg-type]
    if kind is str:
        return Annotated[str, msgspec.Meta(extra_json_schema={"minLength": 1, "maxLength": MAX_QUOTE})]
    args = typing.get_args(kind)
    if args[-1:] == (Ellipsis,):
        return Annotated[list[_scene_struct(args[0], path, made)],  # type: ignore[misc]
                         msgspec.Meta(extra_json_schema={"maxItems": f.metadata["most"]})]
    lo, hi = SCENE_RANGES[f.metadata["kind"]]
    number = Annotated[float, msgspec.Meta(extra_json_schema={"minimum": lo, "maximum": hi})]
    return tuple[(number,) * len(args)] if args else number  # type: ignore[misc]


SCENE_STRUCTS: dict[str, tuple[type, type]] = {}
"""The scene's schema, by its path in the file: each struct, made from the :mod:`workbench.task.worksite`
dataclass it decodes to (its one declaration)."""
Scene = _scene_struct(worksite.Scene, "scene", SCENE_STRUCTS)
_SCENE_CLASSES = {struct: target for struct, target in SCENE_STRUCTS.values()}


def _to_worksite(value: Any) -> Any:
    """A decoded scene struct as its :mod:`workbench.task.worksite` dataclass; lists as tuples (hashable)."""
    if isinstance(value, msgspec.Struct):
        given = {f: _to_worksite(getattr(value, f)) for f in value.__struct_fields__ if getattr(value, f) is not UNSET}
        return _SCENE_CLASSES[type(value)](**given)
    if isinstance(value, (list, tuple)):
        return tuple(_to_worksite(v) for v in value)
    return value


def _to_request(self: Any) -> PlanRequest:
    """The request (not yet validated); integral ``grid`` numbers become ints."""
    given = {f: getattr(self, f) for f in self.__struct_fields__ if getattr(self, f) is not UNSET}
    if given.get("scene") is not None:
        given["scene"] = _to_worksite(given["scene"])
    grid = given.get("grid")
    if isinstance(grid, float) and grid.is_integer():
        given["grid"] = int(grid)
    return PlanRequest(**given)


def _request_wire(name: str, hint: Any) -> Any:
    """The JSON type of :class:`PlanRequest`'s field ``name``, declared there as ``hint``: its range
    (:data:`~workbench.task.request.RANGES`) or choices (:data:`~workbench.task.request.CHOICES`) shown."""
    special = {"waypoints": Waypoints, "limits": Limits, "scene": Scene | None}
    if name in special:
        return special[name]
    if name in CHOICES:
        return _choice(name)
    if name not in RANGES:
        return hint  # a flag, or a waypoint's index
    optional = isinstance(hint, types.UnionType) and type(None) in hint.__args__
    return _number(name) | None if optional else _number(name)


def _file_fields() -> list[tuple[Any, ...]]:
    """(name, JSON type[, UNSET]) of each of :class:`PlanRequest`'s fields, in its order; those with a default
    may be left out of a file."""
    hints = typing.get_type_hints(PlanRequest)
    out: list[tuple[Any, ...]] = []
    for f in fields(PlanRequest):
        wire = _request_wire(f.name, hints[f.name])
        required = f.default is MISSING and f.default_factory is MISSING
        out.append((f.name, wire) if required else (f.name, wire | UnsetType, UNSET))
    return out


ScenarioFile = msgspec.defstruct(
    "ScenarioFile", _file_fields(), forbid_unknown_fields=True, module=__name__,
    namespace={"to_request": _to_request, "__doc__": """A scenario file as decoded, made from :class:`PlanRequest`'s
    fields (see their docstrings): absent ones UNSET so the request's own defaults apply. ``grid`` is decoded as a
    number so that files may write ``200.0``; :meth:`PlanRequest.validate` wants it integral."""})


class _TrajectoryHead(msgspec.Struct):
    """The two keys of a trajectory file read as a scenario; everything else is skipped undecoded."""

    format: msgspec.Raw | UnsetType = UNSET
    request: msgspec.Raw | UnsetType = UNSET


_SCENARIO = msgspec.json.Decoder(ScenarioFile)
_HEAD = msgspec.json.Decoder(_TrajectoryHead)
_ANY = msgspec.json.Decoder()
_SCHEMA = Schema(ScenarioFile, _SCENARIO, {path: struct for path, (struct, _) in SCENE_STRUCTS.items()})


def json_schema() -> dict[str, Any]:
    """The JSON Schema (2020-12) of a scenario file, with each field's description and default
    taken from :class:`PlanRequest` (its field docstrings and defaults)."""
    schema = msgspec.json.schema(ScenarioFile)
    body = schema["$defs"]["ScenarioFile"]
    body["title"] = "excavator-workbench scenario"
    body["description"] = (
        "A plan request: the bucket-tip path and the planner's settings (workbench.task.request.PlanRequest). "
        "Strict JSON; unknown keys are refused.")
    docs = _field_docs(PlanRequest)
    for f in fields(PlanRequest):
        prop = body["properties"][f.name]
        prop["description"] = " ".join(docs.get(f.name, "").split())
        default = f.default_factory() if f.default_factory is not MISSING else f.default
        if default is not MISSING:
            prop["default"] = dict(default) if isinstance(default, dict) else default
    props = body["properties"]
    # Where the schema says more than msgspec's types (msgspec's own keys win over extra_json_schema).
    props["grid"]["type"] = "integer"  # JSON Schema's integer includes 200.0, which files may write
    coordinate = {"type": "number", "minimum": -COORDINATE_RANGE_M, "maximum": COORDINATE_RANGE_M}
    pitch = {"type": "number", "minimum": -PITCH_RANGE_RAD, "maximum": PITCH_RANGE_RAD}
    props["waypoints"]["items"] = {"anyOf": [
        {"type": "array", "prefixItems": [coordinate] * width + [pitch], "minItems": width + 1,
         "maxItems": width + 1, "description": form}
        for width, form in ((2, "[x, z, pitch]: in the arm's plane, the swing at 0"),
                            (3, "[x, y, z, pitch]: anywhere about the swing axis"))]}
    props["limits"]["properties"] = {kind: _limit(kind) for kind in LIMIT_RANGES}
    props["limits"]["additionalProperties"] = False
    for struct, target in SCENE_STRUCTS.values():
        body = schema["$defs"][struct.__name__]
        body["description"] = " ".join((target.__doc__ or "").split())
        docs = _field_docs(target, worksite)
        for f in fields(target):
            prop = body["properties"][f.name]
            prop["description"] = " ".join(docs.get(f.name, "").split())
            if f.default is not MISSING and not is_dataclass(f.default):
                prop["default"] = list(f.default) if isinstance(f.default, tuple) else f.default
    return {"$schema": "https://json-schema.org/draft/2020-12/schema", **schema}


def json_schema_text() -> str:
    """:func:`json_schema` as the text of :data:`SCHEMA_PATH`."""
    return json.dumps(json_schema(), indent=2, ensure_ascii=False) + "\n"


def _field_docs(cls: type, module: Any = request_module) -> dict[str, str]:
    """``{field: docstring}`` of a dataclass of ``module`` whose fields are each followed by a string literal."""
    tree = ast.parse(inspect.getsource(module))
    body = next(node for node in tree.body if isinstance(node, ast.ClassDef) and node.name == cls.__name__).body
    docs = {}
    for node, after in zip(body, body[1:]):
        if (isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name) and isinstance(after, ast.Expr)
                and isinstance(after.value, ast.Constant) and isinstance(after.value.value, str)):
            docs[node.target.id] = after.value.value
    return docs


# ---------------------------------------------------------------------------------------------
# Parsing


def parse_scenario(data: str | bytes, where: str = "scenario") -> PlanRequest:
    """The request of a scenario file's text (or of a trajectory file's ``request`` block), validated.

    Args:
        data: the file's bytes (UTF-8, a BOM allowed) or text.
        where: what to call it in messages (the file name).

    Raises:
        RequestError: naming the key and quoting the value; see the module docstring.
    """
    size = len(data)
    if size > MAX_TRAJECTORY_BYTES:
        raise RequestError(f"{where}: {size} bytes, larger than the {MAX_TRAJECTORY_BYTES} a file may hold")
    text = utf8(data, where, check=size <= MAX_SCENARIO_BYTES)
    too_big = f"{where}: larger than {MAX_SCENARIO_BYTES} bytes, the most a scenario file may hold"
    head = decode(text, _HEAD, where, _SCHEMA, too_big if size > MAX_SCENARIO_BYTES else None)
    if head.format is not UNSET and head.request is not UNSET:
        fmt = _ANY.decode(head.format)
        if fmt != TRAJECTORY_FORMAT:
            raise RequestError(f"{where}: format {shorten(fmt)} is not {TRAJECTORY_FORMAT!r}")
        text, where = bytes(head.request), f"{where}: request"
        if len(text) > MAX_SCENARIO_BYTES:
            raise RequestError(f"{where}: larger than {MAX_SCENARIO_BYTES} bytes, the most a scenario may hold")
    elif size > MAX_SCENARIO_BYTES:
        raise RequestError(f"{too_big}, and not a trajectory file (no 'format' and 'request')")
    scenario = decode(text, _SCENARIO, where, _SCHEMA)
    try:
        return scenario.to_request().validate()
    except RequestError as exc:
        raise RequestError(f"{where}: {exc}") from None


def read_scenario_file(path: str | Path) -> PlanRequest:
    """:func:`parse_scenario` of a file; its size is checked before it is read."""
    path = Path(path)
    where = shorten(str(path))
    try:
        if not path.is_file():
            raise RequestError(f"{where}: not a regular file")
        size = path.stat().st_size
        if size > MAX_TRAJECTORY_BYTES:
            raise RequestError(f"{where}: {size} bytes, larger than the {MAX_TRAJECTORY_BYTES} a file may hold")
        with path.open("rb") as f:
            data = f.read(MAX_TRAJECTORY_BYTES + 1)
    except OSError as exc:
        raise RequestError(f"{where}: cannot read ({exc.strerror or exc})") from None
    return parse_scenario(data, where=where)


# lift: the paper's Figure 2 task, lifting material from near digging depth to unloading height.
# lift-to-truck: the same lift out of a trench (the paper's maximum digging depth, 1.6 m, Table 1)
# and over the near side of a truck standing broadside beyond it (worksite's assumed carrier dumper,
# rim 0.9 m). In the arm's plane the truck cannot stand where the digging is, so the trench is between
# the tracks and the truck, and the lift ends reaching out over the truck's near side: the bucket's
# shell from 1.69 to 2.06 m, the bed's inside from 1.89 m.
# truck-loading-no-dig: the loading cycle about the swing axis without its dig. The bucket, filled in the
# trench in front (as in lift-to-truck), lifts out of it while swinging 90° to the left, to a truck standing
# broadside beside the machine (its bed's near side at y = 1.85 m, its cab towards the back); it stops
# reaching out over the near side, tips the load out reaching further in (the dump, a leg of its own), and
# swings back with the bucket open, over the trench's end and down into it, ready for the next fill.
# dig: one digging stroke in the arm's plane, cutting loam: the teeth enter the ground 2 m out, pitched
# down, cut towards the machine up to 0.25 m deep while the bucket curls, and leave it curled near the
# tracks. The dig area is the ground the bucket may enter; with a soil named, it cuts it below the surface.
# truck-loading: the whole cycle, closed: that stroke fills the bucket, which then swings 90° to the left
# to the truck of truck-loading-no-dig, tips the load out and swings back to where the dig began, for the
# next one.
BUILTIN_SCENARIOS: dict[str, dict[str, Any]] = {
    "lift": {
        "waypoints": [[1.2, -1.1, -1.9], [1.35, -0.3, -2.3], [1.5, 0.8, -2.6], [1.5, 1.45, -2.6]],
        "payload_kg": 70.0,
        "eta": 0.5,
    },
    "lift-to-truck": {
        "waypoints": [[1.2, -1.1, -1.9], [1.25, -0.3, -2.3], [1.3, 0.9, -2.6], [1.7, 1.3, -2.2]],
        "payload_kg": 70.0,
        "eta": 0.5,
        "scene": {
            "ground": {"height_m": 0.0, "dig_area": {"x_m": [0.7, 1.8], "y_m": [-0.6, 0.6], "depth_m": 1.6}},
            "truck": {"position_m": [2.35, 0.0], "yaw_rad": 1.5707963267948966},
        },
    },
    "dig": {
        "waypoints": [[2.0, 0.05, -1.2], [1.75, -0.2, -1.6], [1.4, -0.25, -2.0], [1.1, -0.1, -2.5], [1.0, 0.3, -2.8]],
        "payload_kg": 0.0,
        "eta": 0.5,
        "soil": "loam",
        "scene": {"ground": {"height_m": 0.0, "dig_area": {"x_m": [0.6, 2.3], "y_m": [-0.6, 0.6], "depth_m": 1.0}}},
    },
    "truck-loading": {
        "waypoints": [[2.0, 0.0, 0.05, -1.2], [1.75, 0.0, -0.2, -1.6], [1.4, 0.0, -0.25, -2.0], [1.1, 0.0, -0.1, -2.5],
                      [1.0, 0.0, 0.3, -2.8], [1.1, 0.9, 0.9, -2.6], [0.0, 1.7, 1.3, -2.2], [0.0, 1.9, 1.2, -1.0],
                      [1.27, 1.27, 0.9, -1.0], [1.9, 0.0, 0.45, -1.2], [2.0, 0.0, 0.05, -1.2]],
        "dig_waypoint": 4,
        "dump_waypoint": 6,
        "payload_kg": 0.0,
        "eta": 0.5,
        "soil": "loam",
        "scene": {
            "ground": {"height_m": 0.0, "dig_area": {"x_m": [0.6, 2.3], "y_m": [-0.6, 0.6], "depth_m": 1.0}},
            "truck": {"position_m": [0.0, 2.35], "yaw_rad": 3.141592653589793},
        },
    },
    "truck-loading-no-dig": {
        "waypoints": [[1.2, 0.0, -1.1, -1.9], [1.25, 0.0, -0.3, -2.3], [1.1, 0.9, 0.9, -2.6], [0.0, 1.7, 1.3, -2.2],
                      [0.0, 1.9, 1.2, -1.0], [1.27, 1.27, 0.9, -1.0], [1.6, 0.0, 0.35, -1.4], [1.45, 0.0, -1.05, -1.6]],
        "dump_waypoint": 3,
        "payload_kg": 70.0,
        "eta": 0.5,
        "scene": {
            "ground": {"height_m": 0.0, "dig_area": {"x_m": [0.7, 1.8], "y_m": [-0.6, 0.6], "depth_m": 1.6}},
            "truck": {"position_m": [0.0, 2.35], "yaw_rad": 3.141592653589793},
        },
    },
}


def load_scenario(name_or_file: str | Path) -> PlanRequest:
    """A built-in scenario by name, or a scenario JSON file (or a trajectory file, replanned)."""
    if str(name_or_file) in BUILTIN_SCENARIOS:
        return parse_scenario(json.dumps(BUILTIN_SCENARIOS[str(name_or_file)]), where=f"scenario {name_or_file!r}")
    path = Path(name_or_file)
    try:
        exists = path.exists()
    except (OSError, ValueError):  # a name too long for the file system, or a NUL byte
        exists = False
    if not exists:
        raise RequestError(
            f"scenario {shorten_path(name_or_file)}: no such built-in scenario ({', '.join(BUILTIN_SCENARIOS)}) or file"
        )
    return read_scenario_file(path)


if __name__ == "__main__":
    SCHEMA_PATH.write_text(json_schema_text(), encoding="utf-8")
    print(f"wrote {SCHEMA_PATH}")
