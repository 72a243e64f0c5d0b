"""A loading cycle: carry the payload to the dump waypoint, tip it out, return empty.

A request with ``dump_waypoint`` d is planned as three legs, each rest to rest and verified on
its own by :func:`~workbench.planner.pipeline.plan`: the **loaded** leg through waypoints 0…d
with ``payload_kg``; the **dump**, waypoint d → d+1, where the bucket opens over the truck (with
the payload: the load leaves as the bucket turns, so the limits are held with all of it, and the
energy is that much on the safe side); and the **return** leg through waypoints d+1…W−1 with
the bucket empty. The stops are an operator's too (over the truck, before the swing back), and
they keep the turn of the bucket at the dump, a corner of the path, out of a moving leg, where
the jerk limit cannot be met at any useful speed. Such a cycle starts with the bucket filled in
the dig and ends there, open for the next fill. With ``dig_waypoint`` g it starts with the
**dig** itself, waypoints 0…g, cutting the request's soil (:mod:`workbench.model.soil`) with the
bucket filling as it goes; the loaded leg runs g…d with the payload and what the dig took in
(summed along the dig's path before any leg is planned, so the legs can still be planned at once),
and the return ends where the dig began: the cycle repeats.

The legs share one objective: each is planned with the cycle's references, the sums of the
legs' task references (T_ref, E_ref of :mod:`workbench.planner.objective`), so the solver weight
w is the same on all and ``w·ΣT + (1 − w)·ΣE``, the normalised objective of the whole cycle, is
minimised leg by leg (the legs meet at rest, so they do not constrain each other). So the legs
can be planned at once, in threads (:func:`leg_threads`), with the same outcome.

The cycle's outcome is a :class:`~workbench.planner.outcome.CycleOutcome`, whose samples,
verification, hydraulic state, duration and energies are the legs' joined on one clock (each leg
follows the previous one's last sample); its ``path``, ``problem``, ``trajectory`` and ``b`` are
the first leg's, ``legs`` holds every leg's outcome and ``cycle`` the cycle's metrics.
"""

from __future__ import annotations

import math
import os
import re
from concurrent.futures import ThreadPoolExecutor
from dataclasses import fields, replace

import numpy as np

from workbench.model.hydraulic_state import HydraulicState
from workbench.model.robot import RobotModel, machine_of
from workbench.planner import caches
from workbench.planner.leg import backend_solve, plan_leg, task_reference
from workbench.planner.outcome import CycleMetrics, CycleOutcome, PlanOutcome, PlanStatus, leg_starts_s
from workbench.planner.trajectory import Samples
from workbench.planner.verify import Verification
from workbench.task.curves import PathError
from workbench.task.request import PlanRequest, RequestError

LEG_NAMES = ("loaded leg", "dump", "return leg")
"""The legs of a cycle that starts with the bucket filled."""
DIG_LEG_NAMES = ("dig", *LEG_NAMES)
"""The legs of a cycle that starts with a dig (``dig_waypoint``)."""
DENSE_FILL_SAMPLES = 2001
"""Poses along the dig's path at which the soil it takes in is summed (the loaded leg's payload)."""

PARALLEL_MIN_GRID = 700
"""The coarsest grid whose legs :func:`leg_threads` plans at once."""

LEG_THREADS: int | None = None
"""Legs planned at once, if set (else :func:`leg_threads` decides)."""


def leg_names(request: PlanRequest) -> tuple[str, ...]:
    """The names of a cycle request's legs, in order."""
    return DIG_LEG_NAMES if request.dig_waypoint is not None else LEG_NAMES


def metric_names(request: PlanRequest) -> tuple[str, ...]:
    """The legs' names as the cycle's metrics and files write them: ``dig``, ``loaded``, ``dump``, ``return``."""
    return tuple(name.removesuffix(" leg") for name in leg_names(request))


def leg_firsts(request: PlanRequest) -> tuple[int, ...]:
    """Each leg's first waypoint (0-based) in the cycle request's waypoints."""
    d = request.dump_waypoint or 0
    return (0, request.dig_waypoint, d, d + 1) if request.dig_waypoint is not None else (0, d, d + 1)


def cycle_legs(request: PlanRequest, robot: RobotModel | None = None) -> tuple[PlanRequest, ...]:
    """The legs of a validated cycle request (``dump_waypoint`` set), in order: with ``dig_waypoint`` the dig
    (cutting the soil, the bucket filling from ``payload_kg``), then the loaded leg, the dump and the return
    leg. The loaded leg and the dump carry ``payload_kg`` and what the dig took in (the soil swept along the
    dig's path on ``robot``, which must be given then; 0 if that path cannot be made: the dig's plan says why);
    only the dig cuts soil."""
    d = request.dump_waypoint
    if d is None:
        raise ValueError("not a cycle: the request has no dump_waypoint")
    wps = request.waypoints
    g = request.dig_waypoint
    leg = request.updated(dump_waypoint=None, dig_waypoint=None, soil="none")
    if g is None:
        loaded = leg.updated(waypoints=wps[: d + 1])
        return loaded, loaded.updated(waypoints=wps[d : d + 2]), loaded.updated(waypoints=wps[d + 1 :], payload_kg=0.0)
    if robot is None:
        raise ValueError("a cycle with a dig needs the robot: the dig's fill is the loaded leg's payload")
    dig = request.updated(waypoints=wps[: g + 1], dump_waypoint=None, dig_waypoint=None)
    loaded = leg.updated(waypoints=wps[g : d + 1], payload_kg=request.payload_kg + dig_fill_kg(dig, robot))
    return dig, loaded, loaded.updated(waypoints=wps[d : d + 2]), loaded.updated(waypoints=wps[d + 1 :], payload_kg=0.0)


def dig_fill_kg(dig: PlanRequest, robot: RobotModel) -> float:
    """The soil (kg) a dig's path puts in the bucket (0 without a soil, or if its path cannot be made)."""
    cut = dig.soil_cut
    if cut is None:
        return 0.0
    try:
        path = caches.CACHES.joint_path(robot, dig.waypoints)
    except PathError:
        return 0.0
    q = path.evaluate(np.linspace(0.0, 1.0, DENSE_FILL_SAMPLES))[0]
    return float(cut.fill_kg(robot, q)[-1])


def plan_cycle(request: PlanRequest, robot: RobotModel, backend: str, warm: CycleOutcome | None = None) -> CycleOutcome:
    """Plan a loading cycle (see the module's docstring); ``warm``: a cycle's previous outcome."""

    try:
        plan_robot = machine_of(robot) if request.spatial else robot
        request = request.validate(plan_robot.joint_names)
    except RequestError as exc:
        return CycleOutcome(PlanStatus.INVALID_INPUT, str(exc), request)
    legs: tuple[PlanRequest, ...] = cycle_legs(request, plan_robot)
    reference = cycle_reference(legs, plan_robot, backend)
    if reference is not None:
        legs = tuple(leg.updated(reference_time_s=reference[0], reference_energy=reference[1]) for leg in legs)
    warm_legs = warm.legs if warm is not None and len(warm.legs) == len(legs) else (None,) * len(legs)
    outcomes: list[PlanOutcome] = []
    planned = _planned_legs(legs, robot, backend, warm_legs)
    for name, leg, first, out in zip(leg_names(request), legs, leg_firsts(request), planned):
        if not out.ok:
            where = f"{name} (waypoints {first + 1}–{first + len(leg.waypoints)})"
            return CycleOutcome.of(out, request=request, message=f"{where}: {renumbered(out.message, first)}",
                           waypoint=None if out.waypoint is None else out.waypoint + first,
                           segment=None if out.segment is None else out.segment + first, legs=tuple(outcomes) + (out,))
        outcomes.append(out)
    return joined(request, outcomes)


def leg_threads(request: PlanRequest) -> int:
    """How many legs of the cycle ``request`` are planned at once, each in a thread of its own.

    A leg's solves, link frames and inverse dynamics run in C with the GIL released, and on a
    fine grid they are most of its time: there the legs share the CPUs this process may use. On
    a coarser grid (below :data:`PARALLEL_MIN_GRID`) a leg is mostly Python, which holds the GIL,
    and threads would only take turns at it: above all in a drag, where one leg plans a new path
    and the others only replan. :data:`LEG_THREADS` overrides the count (a sweep's worker
    processes set 1: they are one per CPU already).
    """
    if LEG_THREADS is not None:
        return max(1, min(LEG_THREADS, len(DIG_LEG_NAMES)))
    if request.grid < PARALLEL_MIN_GRID:
        return 1
    cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
    return min(len(DIG_LEG_NAMES), cpus)


def _planned_legs(legs: tuple[PlanRequest, ...], robot: RobotModel, backend: str,
                  warm_legs: tuple[PlanOutcome | None, ...]) -> list[PlanOutcome]:
    """Each leg's outcome, in order: one after another up to the first that fails, or all at once
    (:func:`leg_threads`; the outcomes are the same, only the wall time differs)."""
    threads = leg_threads(legs[0])
    if threads == 1:
        outcomes = []
        for leg, warm in zip(legs, warm_legs):
            outcomes.append(plan_leg(leg, robot, backend=backend, warm=warm))
            if not outcomes[-1].ok:
                break
        return outcomes
    with ThreadPoolExecutor(threads, thread_name_prefix="cycle-leg") as pool:
        futures = [pool.submit(plan_leg, leg, robot, backend=backend, warm=warm) for leg, warm in zip(legs, warm_legs)]
        return [f.result() for f in futures]


def renumbered(message: str, first: int) -> str:
    """A leg's message with its waypoint and segment numbers as the cycle's (the leg starts at
    the cycle's 0-based waypoint ``first``)."""
    def shift(match: re.Match) -> str:
        word, k, also, m = match.groups()
        return f"{word}{int(k) + first}" + (f"{also}{int(m) + first}" if also else "")

    return re.sub(r"(segment |waypoints? |→ )(\d+)(?:( and )(\d+))?", shift, message)


def cycle_reference(legs: tuple[PlanRequest, ...], robot: RobotModel, backend: str) -> tuple[float, float] | None:
    """ΣT_ref, ΣE_ref of the legs' task references (one objective over legs planned rest to rest: a loading
    cycle's, a scored run's phases), or None if a leg has none yet (its plan says why)."""
    from workbench.planner import REFERENCE_BACKEND, scp

    first = legs[0]
    if first.reference_time_s is not None and first.reference_energy is not None:
        return first.reference_time_s, first.reference_energy
    solve = backend_solve(REFERENCE_BACKEND if first.energy == "hydraulic" else backend)
    total_t = total_e = 0.0
    for leg in legs:
        try:
            path = caches.CACHES.joint_path(robot, leg.waypoints)
            ref = task_reference(leg, robot, path, leg.joint_limits(robot.limits, robot.joint_names), solve)
        except (PathError, RequestError, scp.SolveFailed):
            return None
        total_t, total_e = total_t + ref.time_s, total_e + ref.energy
    return total_t, total_e


def _passes(request: PlanRequest, first: PlanOutcome, loaded_kg: float) -> int | None:
    """How many cycles loading ``loaded_kg`` each fill the scene's truck with the dig's soil (None: no dig that
    cuts soil, no truck, or nothing loaded)."""
    cut, scene = request.soil_cut, request.scene
    if request.dig_waypoint is None or cut is None or scene is None or scene.truck is None or loaded_kg <= 0:
        return None
    robot = first.robot
    if robot is None:
        return None
    return math.ceil(scene.truck.bed.volume_m3 * cut.density_kg_m3(robot) / loaded_kg)


def joined(request: PlanRequest, legs: list[PlanOutcome]) -> CycleOutcome:
    """The cycle's outcome from its verified legs (each leg's first sample, the previous leg's last
    pose at rest, is dropped from the joined clock)."""
    samples = [leg.samples for leg in legs if leg.samples is not None]
    vers = [leg.verification for leg in legs if leg.verification is not None]
    reports = [leg.solver for leg in legs if leg.solver is not None]
    if not len(samples) == len(vers) == len(reports) == len(legs):
        raise ValueError("every leg must be a verified plan")
    starts = leg_starts_s(legs)

    def join(arrays: list[np.ndarray]) -> np.ndarray:
        return np.concatenate([arrays[0]] + [x[1:] for x in arrays[1:]])

    def each(kind: str) -> np.ndarray:
        return join([getattr(sm, kind) for sm in samples])

    joined_samples = Samples(join([start + sm.t for start, sm in zip(starts, samples)]), each("q"), each("qd"),
                             each("qdd"), each("qddd"), each("tau"), samples[0].rate_hz)
    ver = Verification(
        ratios={k: np.max([v.ratios[k] for v in vers], axis=0) for k in vers[0].ratios},
        peaks={k: np.max([v.peaks[k] for v in vers], axis=0) for k in vers[0].peaks},
        path_error_m=max(v.path_error_m for v in vers),
        pitch_error_rad=max(v.pitch_error_rad for v in vers),
        rest_ratio=max(v.rest_ratio for v in vers),
        jerk_ratio=join([v.jerk_ratio for v in vers]),
        violations=[replace(x, time_s=x.time_s + start) for start, v in zip(starts, vers) for x in v.violations],
    )
    states = [leg.hydraulic for leg in legs if leg.hydraulic is not None]
    hydraulic = None if len(states) < len(legs) else HydraulicState(
        **{f.name: join([getattr(h, f.name) for h in states]) for f in fields(HydraulicState)})
    energies = {k: sum(leg.energies[k] for leg in legs) for k in legs[0].energies}
    time_s, energy = sum(leg.time_s for leg in legs), sum(leg.energy for leg in legs)
    solver = replace(reports[0], iterations=sum(r.iterations for r in reports),
                     scp_iterations=sum(r.scp_iterations for r in reports), solves=sum(r.solves for r in reports),
                     plan_time_s=sum(r.plan_time_s for r in reports), history=[h for r in reports for h in r.history])
    names = leg_names(request)
    loaded = legs[names.index("loaded leg")].request.payload_kg
    tonnes = loaded / 1000.0
    pump_j = energies.get("hydraulic_j", math.nan)
    metrics = CycleMetrics(
        cycle_time_s=time_s, leg_times_s=tuple(leg.time_s for leg in legs), payload_kg=loaded,
        leg_names=metric_names(request), passes_per_truck=_passes(request, legs[0], loaded),
        tonnes_per_hour=tonnes * 3600.0 / time_s,
        energy_per_tonne=energy / tonnes if tonnes > 0 else None,
        pump_energy_kj_per_tonne=pump_j / 1e3 / tonnes if tonnes > 0 and math.isfinite(pump_j) else None,
    )
    messages = [leg.message for leg in legs]
    message = messages[0] if len(set(messages)) == 1 else "; ".join(
        f"{name}: {m}" for name, m in zip(names, messages))
    return CycleOutcome.of(legs[0], request=request, message=message, samples=joined_samples, verification=ver,
                   hydraulic=hydraulic, energies=energies, time_s=time_s, energy=energy, solver=solver,
                   legs=tuple(legs), cycle=metrics, warm_started=any(leg.warm_started for leg in legs))
