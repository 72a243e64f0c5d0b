"""Command line: ``workbench serve`` (the default), ``plan``, ``sweep``, ``export-replay``, ``snapshot`` and ``score``.

Exit codes of ``plan``: 0 verified plan; 2 bad input or an infeasible task (the
message names the waypoint, joint or limit); 1 anything else (solver failure,
verification failed).

Every command refuses bad input with exit 2 and a message naming the option or
field and quoting the value (shortened), before any planning: option values,
the scenario (:func:`workbench.task.scenario.parse_scenario`), and the output paths
(:mod:`workbench.outputs.output_paths`: :func:`~workbench.outputs.output_paths.check_writable`: a
directory, a missing or unwritable folder, the same file for two outputs;
:func:`~workbench.outputs.output_paths.check_new_directory`: a bag's path that exists).
Anything unforeseen is a one-line message and exit 1, never a traceback.
"""

from __future__ import annotations

import argparse
import math
import os
import re
import sys
from pathlib import Path

import numpy as np

from workbench.outputs.output_paths import check_new_directory, check_not_input, check_output_dir, check_writable
from workbench.planner import BACKENDS, DEFAULT_BACKEND
from workbench.task.request import (
    ENERGY_MEASURES,
    GRAVITY_SETTINGS,
    JERK_METHODS,
    LIMIT_SETS,
    SOIL_NAMES,
    PlanRequest,
    RequestError,
)
from workbench.task.request_errors import shorten
from workbench.task.scenario import load_scenario
from workbench.task.work_bounds import MAX_SWEEP_VALUES, MAX_SWEEP_WORKERS, REPLAY_FPS_RANGE

DEFAULT_SCENARIO = "lift"
SOIL_HELP = ("the soil the path cuts where the teeth are below the ground in the scene's dig area "
             "(the earthmoving equation's resistance on the teeth; default: the scenario's, else none)")
ENERGY_HELP = ("energy weighed against time: effort (dynamic effort ∫Σ((τ−g)/τ̄)² dt, s; the default), torque "
               "(∫Σ(τ/τ̄)² dt with gravity, s) or hydraulic (the pump's energy, J)")


def _plan_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("plan", help="plan one trajectory headless and print a summary")
    _plan_options(p)
    p.add_argument("--out", type=_path, help="write the trajectory JSON here")
    p.add_argument("--csv", type=_path, help="write the samples as CSV here")
    p.add_argument("--bag", type=_path, metavar="DIR",
                   help="write a ROS 2 bag (MCAP) here: a new directory with /joint_trajectory and /joint_states")


def _number(text: str) -> float:
    """argparse type: a finite number (the message quotes the value shortened)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {shorten(text)}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {shorten(text)}")
    return value


def _integer(text: str) -> int:
    """argparse type: an integer (at most 9 digits)."""
    if not re.fullmatch(r"\s*[+-]?[0-9]{1,9}\s*", text):
        raise argparse.ArgumentTypeError(f"expected an integer (at most 9 digits), got {shorten(text)}")
    return int(text)


def _path(text: str) -> Path:
    if not text or "\0" in text:
        raise argparse.ArgumentTypeError(f"expected a file name, got {shorten(text)}")
    return Path(text)


def _choice(*allowed: str):
    def parse(text: str) -> str:
        if text not in allowed:
            raise argparse.ArgumentTypeError(f"expected one of {', '.join(allowed)}, got {shorten(text)}")
        return text

    return parse


def _plan_options(p: argparse.ArgumentParser) -> None:
    """Options shared by every command that plans one request."""
    p.add_argument("--scenario", default=DEFAULT_SCENARIO, help="built-in scenario name or scenario JSON file")
    p.add_argument("--payload", type=_number, help="payload in kg (overrides the scenario)")
    p.add_argument("--eta", type=_number,
                   help="time/energy weight η₁: 1 fastest; above 0 and at most 1 (0 only with --energy torque and "
                        "gravity included: under the other measures the least-energy motion is infinitely slow)")
    p.add_argument("--grid", type=_integer, help="number of path segments N")
    p.add_argument("--gravity", type=_choice(*GRAVITY_SETTINGS), metavar="|".join(GRAVITY_SETTINGS),
                   help="torque limits and energy on τ or on τ − g")
    p.add_argument("--no-jerk", action="store_true", help="do not limit joint jerk")
    p.add_argument("--ignore-torque", action="store_true", help="drop the torque limits")
    p.add_argument("--energy", type=_choice(*ENERGY_MEASURES), metavar="|".join(ENERGY_MEASURES),
                   help=ENERGY_HELP)
    p.add_argument("--pump-power", type=_number, metavar="KW",
                   help="hydraulic power available from the pump, kW (default: the machine's default work mode)")
    p.add_argument("--jerk-method", type=_choice(*JERK_METHODS), metavar="|".join(JERK_METHODS),
                   help="scp (default), tangent (the trajectory the jerk rows bound) or the paper's one-pass")
    p.add_argument("--limits", type=_choice(*LIMIT_SETS), metavar="|".join(LIMIT_SETS),
                   help="limit set (overrides the scenario): paper (Table 3's caps) or machine (the hydraulics decide)")
    p.add_argument("--soil", type=_choice(*SOIL_NAMES), metavar="|".join(SOIL_NAMES), help=SOIL_HELP)
    p.add_argument("--backend", type=_choice(*BACKENDS), metavar="|".join(BACKENDS), default=DEFAULT_BACKEND,
                   help="convex solver: banded interior point (default) or cvxpy + Clarabel (the reference)")


def _sweep_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "sweep",
        help="plan every payload × η₁ with the baselines; write CSV, a Table-4 markdown and a plot",
        description="Plan every payload × η₁ of a scenario, with the baselines, and write three files into --out: "
                    "sweep.csv (one row per plan), sweep.md (a Table-4 markdown) and tradeoff.png (time against "
                    "energy per payload), replacing files of those names.",
    )
    p.add_argument("--scenario", default=DEFAULT_SCENARIO,
                   help=f"built-in scenario name or scenario JSON file (default: {DEFAULT_SCENARIO})")
    p.add_argument("--payloads", default="53,70,79",
                   help=f"comma-separated payloads (kg), at most {MAX_SWEEP_VALUES} (default: %(default)s)")
    p.add_argument("--etas", default="0.1,0.25,0.5,0.75,1",
                   help=f"comma-separated η₁ values, each above 0 and at most 1 (0 only with --energy torque and "
                        f"gravity included), at most {MAX_SWEEP_VALUES} (default: %(default)s)")
    p.add_argument("--gravity", type=_choice(*GRAVITY_SETTINGS), metavar="|".join(GRAVITY_SETTINGS),
                   help="torque limits and energy on τ or on τ − g (default: the scenario's)")
    p.add_argument("--grid", type=_integer, help="number of path segments N (default: the scenario's)")
    p.add_argument("--energy", type=_choice(*ENERGY_MEASURES), metavar="|".join(ENERGY_MEASURES),
                   help=ENERGY_HELP + " (default: the scenario's)")
    p.add_argument("--pump-power", type=_number, metavar="KW",
                   help="hydraulic power available from the pump, kW (default: the machine's default work mode)")
    p.add_argument("--soil", type=_choice(*SOIL_NAMES), metavar="|".join(SOIL_NAMES),
                   help=SOIL_HELP + " (default: the scenario's)")
    p.add_argument("--workers", type=_integer,
                   help=f"parallel plans, 1 to {MAX_SWEEP_WORKERS} (default: one per core)")
    p.add_argument("--limits", type=_choice(*LIMIT_SETS), metavar="|".join(LIMIT_SETS),
                   help="limit set (overrides the scenario): paper (Table 3's caps) or machine (the hydraulics decide)")
    p.add_argument("--backend", type=_choice(*BACKENDS), metavar="|".join(BACKENDS), default=DEFAULT_BACKEND,
                   help=f"convex solver (default: {DEFAULT_BACKEND})")
    p.add_argument("--cluster", metavar="ADDRESS",
                   help="plan on the dask.distributed scheduler at ADDRESS (tcp://HOST:PORT) instead of local "
                        "processes; needs the [cluster] extra; not with --workers")
    p.add_argument("--out", type=_path, default=Path("sweep"),
                   help="output directory, created if missing (default: ./sweep)")


def _replay_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("export-replay", help="plan and write a self-contained HTML replay of the animation")
    _plan_options(p)
    lo, hi = REPLAY_FPS_RANGE
    p.add_argument("--fps", type=_number, default=30.0, help=f"frames per second of the recording, {lo:g} to {hi:g}")
    p.add_argument("--out", type=_path, default=Path("replay.html"), help="output HTML file (default ./replay.html)")


def run_export_replay(args: argparse.Namespace) -> int:
    from workbench.model.robot import load_robot
    from workbench.outputs.replay import check_replay, write_replay
    from workbench.planner.pipeline import plan

    lo, hi = REPLAY_FPS_RANGE
    if not lo <= args.fps <= hi:
        raise RequestError(f"--fps: must be a number from {lo:g} to {hi:g}, got {shorten(args.fps)}")
    request = build_request(args)
    check_writable(("--out", args.out))
    robot = load_robot()
    outcome = plan(request, robot, backend=args.backend)
    if not outcome.ok:
        print(f"error: {outcome.status.value}: {outcome.message}", file=sys.stderr)
        return outcome.status.exit_code
    check_replay(outcome, args.fps)  # the frame count, before anything is rendered
    write_replay(outcome, robot, args.out, fps=args.fps)
    print(f"wrote {args.out} ({outcome.time_s:.2f} s of motion); open it in any browser")
    return 0


def _score_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("score", help="score a recorded run against the fastest the machine could have done its path")
    p.add_argument("recording", type=_path, help="CSV (t, q_<joint>), trajectory JSON, or ROS 2 bag (directory or .mcap)")
    _plan_options(p)
    p.set_defaults(eta=1.0)
    p.add_argument("--out", type=_path, help="write the report JSON here")
    p.add_argument("--md", type=_path, help="write the trainer's page (markdown) here")
    p.add_argument("--png", type=_path, help="write the plot of path speed and time lost here")


def run_score(args: argparse.Namespace) -> int:
    from workbench.model.robot import load_robot, machine_of
    from workbench.outputs.export import ExportError, strict_json, write_text_atomically
    from workbench.outputs.terminal_text import score_text
    from workbench.scoring.comparison import ScoreError, score_run
    from workbench.scoring.recording import read_recording
    from workbench.scoring.report import score_markdown, score_png

    request = build_request(args)
    check_writable(("--out", args.out), ("--md", args.md), ("--png", args.png))
    check_not_input(args.recording, ("--out", args.out), ("--md", args.md), ("--png", args.png))
    arm = load_robot()
    recording = read_recording(args.recording, machine_of(arm))
    try:
        scored = score_run(recording, request, arm, backend=args.backend)
    except ScoreError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return exc.exit_code
    doc = scored.document()
    try:  # every text rendered first: a value that cannot be written leaves no file at all
        texts = [(path, render(doc)) for path, render in
                 ((args.out, lambda d: strict_json(d, "score report", indent=1)), (args.md, score_markdown)) if path]
    except ExportError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    print(score_text(doc))
    if args.png:
        score_png(scored, args.png)
        print(f"wrote {args.png}")
    for path, content in texts:
        write_text_atomically(path, content)
        print(f"wrote {path}")
    return 0


def _snapshot_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("snapshot", help="plan, open the workbench in headless Chromium and write a PNG of the page")
    _plan_options(p)
    p.add_argument("--time", type=_number, help="playback time to pause at, s (default: 40 %% of the duration)")
    p.add_argument("--out", type=_path, default=Path("snapshot.png"), help="output PNG (default ./snapshot.png)")
    p.add_argument("--size", default="1600x900", help="browser viewport WIDTHxHEIGHT in pixels (default 1600x900)")
    p.add_argument("--tab", default="Plan", help="right-hand tab to show: Plan (default), Hydraulics, Trade-off, Jerk or Score")


def run_snapshot(args: argparse.Namespace) -> int:
    from workbench.app.snapshot import SnapshotError, parse_size, snapshot

    request = build_request(args)
    size = parse_size(args.size)
    check_writable(("--out", args.out))
    try:
        shot = snapshot(request, args.out, time_s=args.time, size=size, backend=args.backend, tab=args.tab)
    except SnapshotError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return exc.exit_code
    print(
        f"wrote {shot.path} ({shot.size[0]}x{shot.size[1]}, t = {shot.time_s:.2f} s of {shot.duration_s:.2f} s, "
        f"{shot.elapsed_s:.1f} s)"
    )
    return 0


def _numbers(text: str, name: str) -> list[float]:
    """Comma-separated finite numbers, at most :data:`~workbench.task.work_bounds.MAX_SWEEP_VALUES` of them."""
    parts = [x for x in text.split(",", MAX_SWEEP_VALUES + 1) if x.strip()]
    if len(parts) > MAX_SWEEP_VALUES:
        raise RequestError(f"{name}: at most {MAX_SWEEP_VALUES} values, got more in {shorten(text)}")
    try:
        values = [float(x) for x in parts]
    except ValueError:
        raise RequestError(f"{name}: expected comma-separated numbers, got {shorten(text)}") from None
    if not values:
        raise RequestError(f"{name}: no values given")
    if not all(math.isfinite(v) for v in values):
        raise RequestError(f"{name}: every value must be finite, got {shorten(text)}")
    return values


def run_sweep(args: argparse.Namespace) -> int:
    from workbench.outputs.export import write_text_atomically
    from workbench.studies import sweep, sweep_report
    from workbench.studies.sweep_cluster import ClusterError  # the module imports dask only when it connects

    if args.workers is not None and not 1 <= args.workers <= MAX_SWEEP_WORKERS:
        raise RequestError(f"--workers: must be an integer from 1 to {MAX_SWEEP_WORKERS}, got {args.workers}")
    base = load_scenario(args.scenario)
    changes = {"gravity": args.gravity, "grid": args.grid, "energy": args.energy, "pump_power_kw": args.pump_power,
               "limit_set": args.limits, "soil": args.soil}
    base = base.updated(**{k: v for k, v in changes.items() if v is not None}).validate()
    payloads = _numbers(args.payloads, "--payloads")
    etas = _numbers(args.etas, "--etas")
    for payload in payloads:
        try:
            base.updated(payload_kg=payload, eta=1.0).validate()
        except RequestError as exc:
            raise RequestError(f"--payloads: {exc}") from None
    for eta in etas:
        if not 0.0 <= eta <= 1.0:
            raise RequestError(f"--etas: η₁ must lie in [0, 1], got {eta:g}")
    if args.cluster is not None and args.workers is not None:
        raise RequestError("--workers: sizes the local pool; with --cluster the cluster's workers plan "
                           "(give one or the other)")
    client = None if args.cluster is None else _connect_cluster(args.cluster)  # before anything is written
    try:
        check_output_dir("--out", args.out)
        rows = sweep.run_sweep(base, payloads, etas, backend=args.backend, workers=args.workers, cluster=client)
    except ClusterError as exc:
        print(f"error: --cluster {args.cluster}: {exc}", file=sys.stderr)
        return 1
    finally:
        if client is not None:
            client.close()
    markdown = sweep_report.table4_markdown(rows, payloads, etas, base.gravity)
    sweep_report.write_csv(rows, args.out / "sweep.csv")
    write_text_atomically(args.out / "sweep.md", markdown)
    sweep_report.tradeoff_png(rows, payloads, args.out / "tradeoff.png")
    print(markdown)
    print(f"wrote {args.out / 'sweep.csv'}, {args.out / 'sweep.md'}, {args.out / 'tradeoff.png'}")
    failed = [r for r in rows if r["method"] == "optimal" and r["status"] not in ("ok", "invalid input")]
    return 1 if failed else 0


def _connect_cluster(address: str):
    """A client of the dask scheduler at ``address`` (:func:`workbench.studies.sweep_cluster.connect`); refusals name
    the option."""
    from workbench.studies.sweep_cluster import check_address, connect, quiet_logging

    try:
        check_address(address)
        quiet_logging()  # dask's reconnect tracebacks: the command says what failed in one line
        return connect(address)
    except RequestError as exc:
        raise RequestError(f"--cluster: {exc}") from None


def build_request(args: argparse.Namespace) -> PlanRequest:
    """The scenario with the command-line overrides applied (validated)."""
    request = load_scenario(args.scenario)
    changes = {
        "payload_kg": args.payload,
        "eta": args.eta,
        "grid": args.grid,
        "gravity": args.gravity,
        "jerk_method": args.jerk_method,
        "energy": args.energy,
        "pump_power_kw": args.pump_power,
        "limit_set": args.limits,
        "soil": args.soil,
    }
    changes = {k: v for k, v in changes.items() if v is not None}
    if args.no_jerk:
        changes["jerk"] = False
    if args.ignore_torque:
        changes["ignore_torque"] = True
    return request.updated(**changes).validate()


def run_plan(args: argparse.Namespace) -> int:
    from workbench.model.robot import load_robot
    from workbench.outputs.export import ExportError, trajectory_csv, trajectory_json, write_text_atomically
    from workbench.outputs.terminal_text import plan_text
    from workbench.planner.outcome import PlanStatus
    from workbench.planner.pipeline import plan

    request = build_request(args)
    check_new_directory("--bag", args.bag)
    check_writable(("--out", args.out), ("--csv", args.csv), ("--bag", args.bag))
    outcome = plan(request, load_robot(), backend=args.backend)
    robot = outcome.robot or load_robot()  # the machine with its swing for [x, y, z, pitch] waypoints
    text = plan_text(outcome, robot)
    print(text if outcome.ok else text.replace("status:", "error:", 1), file=sys.stdout if outcome.ok else sys.stderr)
    if outcome.status is not PlanStatus.OK:
        return outcome.status.exit_code
    try:  # every output rendered first: a value that cannot be written leaves no file at all
        texts = [(path, render(outcome, robot.joint_names)) for path, render in
                 ((args.out, trajectory_json), (args.csv, trajectory_csv)) if path]
        records = None
        if args.bag:
            from workbench.outputs.rosbag_export import bag_records

            records = bag_records(outcome, robot.joint_names)
    except ExportError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    if records is not None:  # before the texts: the likelier write to fail then leaves none of them
        from workbench.outputs.rosbag_export import write_bag

        try:
            write_bag(args.bag, records)
        except FileExistsError as exc:  # created by someone else while we planned
            print(f"error: --bag {exc}", file=sys.stderr)
            return 1
        print(f"wrote {args.bag} (ROS 2 bag, {len(records) - 1} joint states)")
    for path, content in texts:
        write_text_atomically(path, content)
        print(f"wrote {path}")
    return 0


def run_serve(args: argparse.Namespace) -> int:
    from workbench.app.server import serve

    request = load_scenario(args.scenario)
    if args.limits is not None:
        request = request.updated(limit_set=args.limits).validate()
    return serve(
        request,
        host=args.host,
        port=args.port,
        allow_origins=tuple(args.allow_origin),
        allow_hosts=tuple(args.allow_host),
    )


def main(argv: list[str] | None = None) -> int:
    """The ``workbench`` command: its exit code (argparse's own refusals exit 2 via SystemExit)."""
    try:
        return _main(argv)
    except RequestError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # the reader closed the pipe (`workbench plan | head`): nobody is left to tell
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # no second error when stdout is flushed
        return 1
    except MemoryError:
        print("error: out of memory (please report the input that caused it)", file=sys.stderr)
        return 1
    except Exception as exc:  # noqa: BLE001 — the contract: a short message, never a traceback
        print(f"error: internal error, {type(exc).__name__}: {shorten(str(exc), 200)} (please report it)",
              file=sys.stderr)
        return 1


def _main(argv: list[str] | None) -> int:
    parser = argparse.ArgumentParser(prog="workbench", description="Excavator time–energy trajectory workbench")
    sub = parser.add_subparsers(dest="command")
    s = sub.add_parser("serve", help="start the browser workbench (default)")
    s.add_argument("--host", default="127.0.0.1", help="address to bind (default 127.0.0.1, this machine only)")
    s.add_argument("--port", type=_integer, default=8080, help="port (a busy port is replaced by a free one)")
    s.add_argument("--scenario", default=DEFAULT_SCENARIO, help="built-in scenario name or scenario JSON file")
    s.add_argument("--limits", type=_choice(*LIMIT_SETS), metavar="|".join(LIMIT_SETS),
                   help="limit set to start with (overrides the scenario): paper or machine")
    s.add_argument("--allow-origin", action="append", default=[], metavar="URL",
                   help="also let pages of this origin (scheme://host[:port]) use the workbench; repeatable")
    s.add_argument("--allow-host", action="append", default=[], metavar="NAME",
                   help="also answer requests for this host name (e.g. a reverse proxy's); repeatable")
    _plan_parser(sub)
    _sweep_parser(sub)
    _replay_parser(sub)
    _snapshot_parser(sub)
    _score_parser(sub)
    argv = sys.argv[1:] if argv is None else list(argv)
    if not argv or argv[0] not in sub.choices and argv[0] not in ("-h", "--help"):
        argv = ["serve", *argv]  # plain `workbench [--port …]` is `workbench serve [--port …]`
    args = parser.parse_args(argv)
    np.set_printoptions(precision=4, suppress=True)
    commands = {"plan": run_plan, "sweep": run_sweep, "export-replay": run_export_replay, "serve": run_serve,
                "snapshot": run_snapshot, "score": run_score}
    return commands[args.command](args)


if __name__ == "__main__":
    sys.exit(main())
