"""``nestsearch``: fly missions, show trees, generate plumes, start emulators, benchmark.

A user's mistake (bad tree, mission, plume file, link URL) ends with one clear message on stderr
and exit status 2, never a traceback.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
from pathlib import Path

from autonomy.argtypes import bounded
from autonomy.errors import UserError


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("nestsearch")
    except PackageNotFoundError:  # run from a source tree that was never installed
        return "unknown (not installed)"


#: a seed: a whole number >= 0 (numpy's generators take no negative seeds)
_seed = bounded(int, lambda v: v >= 0, "a whole number >= 0")
_positive_int = bounded(int, lambda v: v >= 1, "a whole number >= 1")
_fraction = bounded(float, lambda v: 0.0 <= v <= 1.0, "a fraction in 0..1")
_seconds = bounded(float, lambda v: 0.0 <= v < float("inf"), "a number of seconds >= 0")
_system_id = bounded(int, lambda v: 1 <= v <= 255, "a MAVLink system id 1..255")
_component_id = bounded(int, lambda v: 1 <= v <= 255, "a MAVLink component id 1..255")
#: worlds drawn for a family (each is generated, seconds to minutes, before any mission flies)
MAX_WORLDS = 100_000
_worlds = bounded(int, lambda v: 1 <= v <= MAX_WORLDS, f"a whole number 1..{MAX_WORLDS} (limit MAX_WORLDS)")


FRONTSEAT_HELP = """usage: nestsearch frontseat {iver2,mavlink} [options]

Start a vehicle emulator to rehearse against (Ctrl-C stops it):
  iver2     an Iver2 frontseat speaking Remote Helm (TCP or a pseudo-terminal); default port 10030
  mavlink   an ArduSub-like MAVLink vehicle over UDP; default port 14550

'nestsearch frontseat iver2 --help' and 'nestsearch frontseat mavlink --help' list each one's options."""


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="nestsearch", description="Autonomous nested search for plume sources.")
    p.add_argument("--version", action="version", version=f"nestsearch {_version()}")
    sub = p.add_subparsers(dest="command", required=True)

    r = sub.add_parser("run", help="fly a mission (default: the Chesapeake 2019 demo on the simulator)")
    r.add_argument("mission", nargs="?", help="mission .toml (default: trees/chesapeake_2019.toml)")
    r.add_argument("--tree", help="behaviour tree .xml (default: the mission's, else trees/nested_search.xml)")
    r.add_argument("--seed", type=_seed, help="override the mission's seed (a whole number >= 0)")
    r.add_argument("--summary", metavar="PATH.json", help="write the summary JSON here")
    r.add_argument("--vehicle", default="sim", help="sim (default), iver2+tcp://HOST:PORT, "
                   "iver2+serial:///dev/ttyUSB0?baud=19200, mavlink+udpin://127.0.0.1:14550")
    r.add_argument("--signing-key", metavar="FILE", help="MAVLink 2 signing key file (MAVLink links)")
    r.add_argument("--system-id", type=_system_id, default=1, help="MAVLink system id to obey (default 1)")
    r.add_argument("--component-id", type=_component_id, default=1, help="MAVLink component id to obey (default 1)")
    r.add_argument("--rrd", metavar="PATH", help="save a rerun recording")
    r.add_argument("--spawn", action="store_true", help="stream to a native rerun viewer")
    r.add_argument("--connect", metavar="URL", help="stream to a running rerun viewer (gRPC URL)")
    r.add_argument("--serve", action="store_true", help="serve a web viewer on loopback")
    r.add_argument("--plot", metavar="PATH.png", help="write a picture of the mission")
    r.add_argument("--geojson", metavar="PATH.geojson", help="write what was flown as GeoJSON, for a chart or GIS "
                   "(region, track with depth, GPS fixes, survey blocks, candidates)")
    r.add_argument("--log", metavar="PATH.jsonl", help="write the mission log (flushed every tick)")
    r.add_argument("--resume", metavar="LOG", help="continue the mission in this log (appends to it)")
    r.add_argument("--samples", metavar="PATH.nc", help="write the samples as a CF trajectory netCDF")
    r.add_argument("--fault", action="append", default=[], metavar="KIND@T[+DUR][:VALUE]",
                   help="inject a fault in simulation (repeatable), e.g. battery_drop@3600:300")
    r.add_argument("-q", "--quiet", action="store_true", help="print only the outcome line")
    r.add_argument("--progress", type=_seconds, metavar="S",
                   help="print a progress line every S s of vehicle time (default 60 on a vehicle link "
                        "unless --quiet, off in simulation; 0 turns it off)")

    t = sub.add_parser("tree", help="show or check behaviour trees")
    tsub = t.add_subparsers(dest="tree_command", required=True)
    ts = tsub.add_parser("show", help="print a tree; with --at, its statuses and feedback at that time")
    ts.add_argument("tree", nargs="?", help="tree .xml (default: trees/nested_search.xml)")
    ts.add_argument("--tree", dest="tree_option", metavar="TREE", help="the same, as run and plan name it")
    ts.add_argument("--at", type=_seconds, metavar="SECONDS",
                    help="fly the mission in simulation to this mission time and show each node's status "
                         "and feedback message then")
    ts.add_argument("--mission", help="mission .toml for --at (default: trees/chesapeake_2019.toml)")
    tc = tsub.add_parser("check", help="check a tree and say what is wrong")
    tc.add_argument("tree", nargs="?", help="tree .xml to check (and the files it includes)")
    tc.add_argument("--tree", dest="tree_option", metavar="TREE", help="the same, as run and plan name it")
    tn = tsub.add_parser("nodes", help="list the nodes a tree may use, with their ports")
    tn.add_argument("--groot", metavar="FILE", help="write the node palette as a Groot2 <TreeNodesModel> to FILE")

    b = sub.add_parser("bench", help="Monte Carlo comparison of strategies; 'bench speed' for speed")
    b.add_argument("what", nargs="?", default="missions", choices=["missions", "speed", "recording"],
                   help="missions (default): fly N missions per strategy; speed: simulation speed and tick "
                        "time; recording: the cost of a rerun recording")
    b.add_argument("--missions", type=_positive_int, default=20, help="missions per strategy (default 20)")
    b.add_argument("--strategies", default="nested,lawnmower,moth,oracle",
                   help="comma-separated strategy names (nested, robust, nested_closed, lawnmower, moth, oracle, "
                        "oracle_top, ...; an unknown name lists them all) or paths to tree .xml files "
                        "(default nested,lawnmower,moth,oracle)")
    b.add_argument("--mission", "--world", dest="mission", metavar="FILE", help="mission .toml (default: the demo)")
    b.add_argument("--family", metavar="FAMILY.toml",
                   help="fly a family of generated worlds (e.g. trees/world_family.toml) instead of one world")
    b.add_argument("--worlds", type=_worlds, default=None, help="with --family: how many worlds to draw (default 20)")
    b.add_argument("--seed", type=_seed, default=1, help="one seed fixes every variation (default 1)")
    b.add_argument("--decoys", type=_fraction, default=0.3, help="fraction of missions with a decoy patch (0.3)")
    b.add_argument("--decoy-strength", default="0.2,0.5", metavar="LO,HI",
                   help="a decoy's peak as a fraction of the source's, drawn in LO..HI (0.2,0.5)")
    b.add_argument("--start-side", default=None, choices=("south", "east", "north", "west", "any"),
                   help="one world: where the start lies from the source, 350-650 m off (default south, "
                        "as the paper's missions; any: a bearing drawn per mission)")
    b.add_argument("--workers", type=_positive_int, help="local worker processes (default: one per core)")
    b.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="run on a Dask distributed cluster")
    b.add_argument("--json", metavar="PATH.json", help="write the results (or bench speed's figures) as JSON")
    b.add_argument("--csv", metavar="PATH.csv", help="write one row per mission flown as CSV")
    b.add_argument("--plot", metavar="PATH.png", help="draw the comparison (png, pdf, svg, ...)")
    b.add_argument("--repeat", type=_positive_int, default=3, help="bench speed: repeats (default 3)")

    c = sub.add_parser("compare", help="pair strategies mission for mission from bench --json files: "
                                       "gained, lost, sign test")
    c.add_argument("files", nargs="+", metavar="RUN.json", help="files written by nestsearch bench --json (or "
                   "bench/particle_worlds.py --json); a strategy in several files is merged over them")
    c.add_argument("--base", metavar="STRATEGY", help="the strategy the others are paired with (default: the "
                   "first in the first file)")
    c.add_argument("--against", metavar="A,B", help="comma-separated strategies to pair with the base "
                   "(default: every other)")
    c.add_argument("--list", action="store_true", help="list each mission whose outcome changed")
    c.add_argument("--json", metavar="PATH.json", help="write the comparison as JSON")

    fm = sub.add_parser("family", help="write the missions of a world family's worlds, to fly one with 'run'")
    fm.add_argument("family", metavar="FAMILY.toml", help="family file (e.g. trees/world_family.toml)")
    fm.add_argument("--seed", type=_seed, default=1, help="the seed the worlds are drawn with, as in bench (default 1)")
    fm.add_argument("--worlds", type=_worlds, default=20, help="how many worlds are drawn, as in bench (default 20)")
    fm.add_argument("--world", type=int, action="append", metavar="I",
                    help="write only world I (0-based, as in its name NAME-sS-III); repeatable")
    fm.add_argument("--out", required=True, metavar="DIR", help="folder to write NAME.toml into")
    fm.add_argument("--workers", type=_positive_int, help="processes generating worlds (default: one per core)")
    fv = sub.add_parser("fvcom", help="what the reader makes of an FVCOM file: mesh, layers, times, variables, "
                                      "and a [plume] table to start a mission from")
    fv.add_argument("file", metavar="FILE.nc", help="FVCOM output (netCDF)")
    fv.add_argument("--variable", help="the variable to read (default DYE, else the file's first layered one)")
    fv.add_argument("--coordinates", default="auto", choices=("auto", "xy", "lonlat"),
                    help="how the mesh is placed, as [plume] coordinates (default auto)")
    pl = sub.add_parser("plan", help="what a mission asks of the vehicle, from the mission file alone: region and "
                                     "points in lat/lon, the spiral, time, GPS, depth and range")
    pl.add_argument("mission", nargs="?", help="mission .toml (default: trees/chesapeake_2019.toml)")
    pl.add_argument("--tree", help="behaviour tree .xml to check (default: the mission's)")
    pl.add_argument("--geojson", metavar="PATH.geojson", help="also write the region, start, recovery and planned "
                    "spiral as GeoJSON")
    sy = sub.add_parser("synth", help="generate a synthetic FVCOM-format plume", add_help=False)
    sy.add_argument("rest", nargs=argparse.REMAINDER)
    fs = sub.add_parser("frontseat", help="start a vehicle emulator (iver2 | mavlink)", add_help=False)
    fs.add_argument("rest", nargs=argparse.REMAINDER)
    return p


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["synth"]:
        return _guard(lambda: _synth(argv[1:]))
    if argv[:1] == ["frontseat"]:
        if argv[1:2] in (["-h"], ["--help"]):
            print(FRONTSEAT_HELP)
            return 0
        if not argv[1:]:
            print(FRONTSEAT_HELP, file=sys.stderr)
            print("nestsearch: error: frontseat: say which emulator (iver2 or mavlink)", file=sys.stderr)
            return 2
        return _guard(lambda: _frontseat(argv[1:]))
    args = _parser().parse_args(argv)
    return _guard(lambda: _dispatch(args))


def _guard(fn) -> int:
    try:
        return int(fn() or 0)
    except UserError as e:
        print(f"nestsearch: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("nestsearch: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # output piped into head & co.
        sys.stderr.close()
        return 0


def _synth(rest: list[str]) -> int:
    from sim.synth import cli_main

    return cli_main(rest)


def _frontseat(rest: list[str]) -> int:
    if not rest or rest[0] not in ("iver2", "mavlink"):
        raise UserError(f"frontseat: unknown emulator {rest[0]!r}; say which: nestsearch frontseat iver2|mavlink "
                        "[options] (nestsearch frontseat --help)")
    if rest[0] == "iver2":
        from sim.frontseat_iver2 import cli_main
    else:
        from sim.frontseat_mavlink import cli_main
    return cli_main(rest[1:])


def _dispatch(args: argparse.Namespace) -> int:
    if args.command == "run":
        return _run(args)
    if args.command == "tree":
        return _tree(args)
    if args.command == "plan":
        return _plan(args)
    if args.command == "fvcom":
        from sim.fvcom import describe_fvcom

        print(describe_fvcom(Path(args.file), args.variable, args.coordinates))
        return 0
    if args.command == "family":
        from autonomy.benchmark import write_family_missions
        from autonomy.outputs import check_output_folder

        check_output_folder(args.out, "the missions", "--out")
        paths = write_family_missions(args.family, args.seed, args.worlds, args.out, args.world, args.workers)
        for path in paths:
            print(path)
        if paths:
            from autonomy.config import PACKAGE_TREES

            robust = os.path.relpath(PACKAGE_TREES / "robust_search.xml")  # short from the project...
            if robust.startswith(".."):
                robust = str(PACKAGE_TREES / "robust_search.xml")  # ...and whole from anywhere else
            print(f"fly one: nestsearch run {paths[0]} --tree {robust} --plot world.png", file=sys.stderr)
        return 0
    if args.command == "compare":
        from autonomy.compare import compare_files
        from autonomy.outputs import check_output, make_parent

        if args.json:
            check_output(args.json, "the comparison", "--json", None)
            make_parent(args.json, "the comparison")
        against = [s.strip() for s in args.against.split(",") if s.strip()] if args.against else None
        if args.against is not None and not against:
            raise UserError("--against: name at least one strategy")
        compare_files(args.files, args.base, against, args.json, args.list)
        return 0
    if args.command == "bench":
        from autonomy.outputs import PLOT_FORMATS, check_output, make_parent

        for option, path, what, formats in (("--json", args.json, "the results", None),
                                            ("--csv", args.csv, "the results", None),
                                            ("--plot", args.plot, "the picture", PLOT_FORMATS)):
            if path:
                if args.what != "missions" and option != "--json":
                    raise UserError(f"{option}: bench {args.what} writes only --json")
                check_output(path, what, option, formats)
                make_parent(path, what)  # as run's outputs do
        if args.what == "speed":
            from autonomy.bench import speed

            return speed(args.mission, args.repeat, args.json)
        if args.what == "recording":
            from autonomy.bench_recording import recording

            return recording(args.mission, args.json)
        from autonomy.benchmark import bench

        names = [s.strip() for s in args.strategies.split(",") if s.strip()]
        if not names:
            raise UserError("--strategies: name at least one strategy")
        twice = sorted({n for n in names if names.count(n) > 1})
        if twice:
            raise UserError(f"--strategies names {', '.join(twice)} twice: each strategy flies every mission once")
        if args.family is None and args.worlds is not None:
            raise UserError("--worlds is for --family (worlds drawn from a family); for one world use --missions")
        try:
            lo, hi = (float(v) for v in args.decoy_strength.split(","))
        except ValueError:
            raise UserError(f"--decoy-strength: expected LO,HI like 0.2,0.5, got {args.decoy_strength!r}") from None
        bench(args.mission, names, args.missions, args.seed, args.json, args.csv, args.plot, args.scheduler,
              args.workers, decoy_fraction=args.decoys, decoy_strength=(lo, hi), family_path=args.family,
              worlds=(args.worlds or 20) if args.family else None, start_side=args.start_side)
        return 0
    return 0


def _check_run_outputs(args: argparse.Namespace) -> None:
    """Every output of ``run`` checked before anything is loaded or flown."""
    from autonomy.outputs import PLOT_FORMATS, check_output

    for option, path, what, formats in (("--summary", args.summary, "the summary", None),
                                        ("--plot", args.plot, "the picture", PLOT_FORMATS),
                                        ("--log", args.log, "the mission log", None),
                                        ("--samples", args.samples, "the samples file", None),
                                        ("--rrd", args.rrd, "the recording", None),
                                        ("--geojson", args.geojson, "the GeoJSON", None)):
        if path is not None:  # an empty name is a mistake, not "no file"
            check_output(path, what, option, formats)


def _plan(args: argparse.Namespace) -> int:
    """``nestsearch plan``: the mission's plan, checked and printed; optionally as GeoJSON."""
    from autonomy import geojson
    from autonomy.config import DEFAULT_MISSION, load_mission
    from autonomy.outputs import check_output
    from autonomy.plan import describe_plan, spiral_plan
    from autonomy.tree import check_tree
    from sim.iver2 import params_from_table

    if args.geojson is not None:
        check_output(args.geojson, "the GeoJSON", "--geojson")
    mission = load_mission(args.mission or DEFAULT_MISSION)
    tree = Path(args.tree or mission.tree)
    check_tree(tree, mission_tree=True)
    _check_hard_stop(mission, args.tree)
    iver2 = params_from_table(mission.sim.iver2, f"{mission.path}: [vehicle] iver2")
    print(describe_plan(mission, str(tree), iver2.endurance_m(), iver2.max_speed))
    if args.geojson:
        geojson.write(geojson.plan_features(mission, spiral_plan(mission)), args.geojson)
        print(f"  GeoJSON: {args.geojson}")
    return 0


def _check_hard_stop(mission, tree_arg: str | None) -> None:
    """A tree without a timeout guard flies to a 72 h hard stop: bound its ticks as the loader
    bounds a mission's (MAX_TICKS), before a vehicle is opened."""
    from autonomy.config import MAX_TICKS
    from autonomy.mission import default_hard_stop
    from autonomy.tree import load_tree

    tree = tree_arg or mission.tree
    hard = mission.safety.max_mission_s or default_hard_stop(load_tree(tree), mission)
    if hard / mission.tick_s > MAX_TICKS:
        raise UserError(f"{mission.path}: [mission] tick_s: {mission.tick_s:g} s up to the hard stop at {hard:g} s "
                        f"(tree {tree} has no timeout guard) is {hard / mission.tick_s:.3g} ticks; at most "
                        f"{MAX_TICKS:,} (limit MAX_TICKS): set [safety] max_mission_s or a longer tick_s")


def _resume_inputs(args: argparse.Namespace):
    """The mission, tree and seed a resumed run flies: the log's, refusing different ones."""
    from autonomy.missionlog import logged_path, read_log

    if args.log and Path(args.log).resolve() != Path(args.resume).resolve():
        # a second log would start with the resumed tick and could never be resumed itself
        raise UserError(f"--log {args.log}: --resume {args.resume} appends to its own log; leave out --log")
    logged = read_log(args.resume)
    header = logged.header
    mission_path = logged_path(header.get("mission"), args.resume, "mission")
    if mission_path is None and args.mission is None:
        raise UserError(f"--resume {args.resume}: the log's start line names no mission file; name it: "
                        f"nestsearch run MISSION.toml --resume {args.resume}")
    if mission_path is None:
        mission_path = Path(args.mission)
    elif args.mission is not None:
        given = Path(args.mission)
        if given.resolve() != mission_path.resolve():
            raise UserError(f"--resume {args.resume}: that log flew mission {header.get('mission')}, not "
                            f"{args.mission}; resume without naming a mission, or start a new log")
    tree_path = logged_path(header.get("tree"), args.resume, "tree")
    if args.tree is not None and tree_path is not None and Path(args.tree).resolve() != tree_path.resolve():
        raise UserError(f"--resume {args.resume}: that log flew tree {header.get('tree')}, not {args.tree}; "
                        "resume without --tree, or start a new log")
    seed = header.get("seed")
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int) or seed < 0):
        raise UserError(f"{args.resume}:1: start line: seed must be a whole number >= 0, got {seed!r}")
    if args.seed is not None and seed is not None and args.seed != seed:
        raise UserError(f"--resume {args.resume}: that log flew seed {seed}, not --seed {args.seed}")
    return logged, mission_path, tree_path, seed


def _terminate(signum: int, frame: object) -> None:
    """SIGTERM ends a run the way Ctrl-C does (safe stop, log flushed, summary written)."""
    from autonomy.errors import Terminated

    raise Terminated("SIGTERM")


def _run(args: argparse.Namespace) -> int:
    import signal

    previous = signal.signal(signal.SIGTERM, _terminate)
    try:
        return _run_mission(args)
    finally:
        signal.signal(signal.SIGTERM, previous)


def _run_mission(args: argparse.Namespace) -> int:
    from autonomy.config import load_mission
    from autonomy.errors import Terminated
    from autonomy.mission import run_mission

    _check_run_outputs(args)
    faults: list = []  # Fault objects, next to the mission file's fault tables
    if args.fault:
        from sim.faults import parse_fault_arg

        faults = [parse_fault_arg(f) for f in args.fault]
    mission_path, tree_arg, logged = args.mission, args.tree, None
    seed = args.seed
    if args.resume:
        logged, mission_path, tree_path, logged_seed = _resume_inputs(args)
        tree_arg = str(tree_path) if tree_path is not None else args.tree
        seed = logged_seed if isinstance(logged_seed, int) and not isinstance(logged_seed, bool) else seed
    mission = load_mission(mission_path)
    if seed is not None and seed != mission.seed:
        mission = dataclasses.replace(mission, seed=seed, _plume=None)
    if faults:
        mission = dataclasses.replace(mission, faults=list(mission.faults) + faults)
    from autonomy.tree import check_tree

    check_tree(Path(tree_arg or mission.tree), mission_tree=True)  # before a vehicle link is opened
    _check_hard_stop(mission, tree_arg)
    from sim.worlds import attach_world, coverage_warning

    vehicle = None
    if args.vehicle != "sim":
        from autonomy.vehicles.links import open_vehicle

        vehicle = open_vehicle(args.vehicle, frame=mission.frame,
                               plume=attach_world(mission) if mission.sensor == "model" else None,
                               sensor=mission.sensor, stale_after_s=mission.safety.link_stale_s,
                               signing_key=Path(args.signing_key) if args.signing_key else None,
                               system_id=args.system_id, component_id=args.component_id)
    else:
        attach_world(mission)  # a bad plume file is the user's mistake: say so before flying
        if mission.plume() is None:
            print('nestsearch: warning: [plume] kind = "none" in simulation: the simulated vehicle flies '
                  "through no plume and its sensor reads nothing, so no plume can be detected; give the "
                  "mission a plume to fly it here, or --vehicle URL for a real vehicle's sensor", file=sys.stderr)
    if mission.sensor == "model":
        for note in getattr(mission.plume(), "notes", []):
            print(f"nestsearch: warning: {note}", file=sys.stderr)
        warning = coverage_warning(mission, mission.plume())
        if warning:
            print(f"nestsearch: warning: {warning}", file=sys.stderr)
    from autonomy.mission import Recorders, prepare, resume

    run = resume(mission, args.resume, vehicle, tree_arg) if args.resume else prepare(mission, vehicle, tree_arg)
    recorders: list = []
    log_path = args.log or args.resume
    if log_path:
        from autonomy.missionlog import MissionLog

        recorders.append(MissionLog(log_path, append=bool(args.resume) and log_path == args.resume,
                                    tree=tree_arg or mission.tree))
    if args.samples:
        from autonomy.samples_nc import SamplesWriter

        recorders.append(SamplesWriter(args.samples, rows=logged.samples if logged is not None else None))
    rerun_recorder = None
    if args.rrd or args.spawn or args.connect or args.serve:
        if args.connect and "RUST_LOG" not in os.environ:
            # the viewer's absence is said once, in our words: without this, rerun's gRPC client
            # adds four ANSI-coloured WARN/ERROR lines of its own at exit (RUST_LOG still rules)
            os.environ["RUST_LOG"] = "warn,re_grpc_client=off,re_sdk::recording_stream=off"
        from autonomy.recording import RerunRecorder

        if args.serve:
            import signal

            # SIGTERM as an exit, so the served viewer's server is stopped too (atexit), not orphaned
            signal.signal(signal.SIGTERM, lambda *_: sys.exit(128 + signal.SIGTERM))
        rerun_recorder = RerunRecorder(rrd=args.rrd, spawn=args.spawn, connect=args.connect, serve=args.serve)
        recorders.append(rerun_recorder)
    track = None
    if args.plot or args.geojson:
        from autonomy.plot import TrackRecorder

        track = TrackRecorder()
        recorders.append(track)
    progress = args.progress if args.progress is not None else (60.0 if vehicle and not args.quiet else 0.0)
    if progress > 0:
        from autonomy.progress import ProgressPrinter

        recorders.append(ProgressPrinter(progress))
    try:
        summary = run_mission(mission, run=run, recorder=Recorders(recorders) if recorders else None)
    except BaseException as e:  # the run ended early: its summary is still the user's
        partial = getattr(e, "summary", None)
        if partial is not None:
            _write_summary(args.summary, partial)
            if args.geojson:  # what was flown before it ended is still worth a chart
                from autonomy import geojson

                geojson.write(geojson.flown_features(partial, mission, track, run.search), args.geojson)
            print(format_summary(partial, quiet=args.quiet))
        if isinstance(e, Terminated):
            print("nestsearch: terminated (SIGTERM)", file=sys.stderr)
            return 143
        raise
    _write_summary(args.summary, summary)
    if args.plot:
        from autonomy.plot import plot_mission

        plot_mission(summary, mission, args.plot, track=track)
    if args.geojson:
        from autonomy import geojson

        geojson.write(geojson.flown_features(summary, mission, track, run.search), args.geojson)
    print(format_summary(summary, quiet=args.quiet))
    if rerun_recorder is not None:
        rerun_recorder.finish()  # --serve: keep the web viewer up until Ctrl-C
    if (summary.get("abort_reason") or "").startswith("the tree failed"):
        print(f"nestsearch: the mission ended because {summary['abort_reason']}", file=sys.stderr)
        return 3
    return 0


def _tree(args: argparse.Namespace) -> int:
    """``nestsearch tree show|check|nodes``."""
    import xml.etree.ElementTree as ET

    from autonomy.config import DEFAULT_TREE
    from autonomy.tree import describe_nodes, groot_model, lint_tree, load_tree, render, show_tree

    given = getattr(args, "tree_option", None)
    if given is not None:
        if args.tree is not None and args.tree != given:
            raise UserError(f"tree {args.tree_command}: two trees given ({args.tree} and --tree {given}); give one")
        args.tree = given
    if args.tree_command == "check" and args.tree is None:
        raise UserError("tree check: which tree? e.g. nestsearch tree check trees/nested_search.xml")
    if args.tree_command == "show":
        if args.at is None:
            print(show_tree(args.tree or DEFAULT_TREE))
            return 0
        from autonomy.config import load_mission
        from autonomy.mission import fly_until

        run = fly_until(load_mission(args.mission), args.at, args.tree)
        t = run.last_state.time_s if run.last_state else 0.0
        print(f"{run.mission.name}, tree at t = {t:.0f} s:")
        print(render(run.root, show_status=True, feedback=True))
    elif args.tree_command == "check":
        root = load_tree(args.tree)
        library = "main_tree_to_execute" not in ET.parse(args.tree).getroot().attrib  # subtrees to include
        for w in [] if library else lint_tree(root):
            print(f"{args.tree}: warning: {w}", file=sys.stderr)
        print(f"{args.tree}: ok")
    elif args.groot:
        path = Path(args.groot)
        try:
            palette = groot_model()
            path.write_text(palette, encoding="utf-8")
        except OSError as e:
            raise UserError(f"{path}: cannot write the node palette: {e.strerror}") from None
        print(f"{path}: {palette.count('<Action') + palette.count('<Condition')} nodes for Groot2")
    else:
        print(describe_nodes())
    return 0


def _write_summary(where: str | None, summary: dict) -> None:
    if not where:
        return
    path = Path(where)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(summary, indent=2) + "\n")
    except OSError as e:
        raise UserError(f"{path}: cannot write the summary: {e.strerror}") from None


#: a best candidate this close to the region's edge (m, plus its bin's side) gets a note: the
#: search keeps 15 m inside, so a maximum there may be the edge of a plume that runs on beyond it
EDGE_NOTE_M = 20.0


def format_summary(s: dict, quiet: bool = False) -> str:
    """A readable account of a mission summary."""
    localized = s["outcome"] == "localized"
    if localized:
        head = (f"{s['mission']}: localized"
                + (f", error {s['error_m']:.1f} m" if s.get("error_m") is not None else "")
                + (f", final survey {'contains' if s['final_survey_contains_vent'] else 'misses'} the source"
                   if s.get("final_survey_contains_vent") is not None else "")
                + (f"; then aborted: {s['abort_reason']}" if s.get("abort_reason") else ""))
    else:
        why = {"timeout": "the mission timeout sent it home", "exhausted": "every survey ended without a source",
               "aborted": s.get("abort_reason") or "aborted"}.get(s["outcome"], s["outcome"])
        head = (f"{s['mission']}: {s['outcome']}, no source localized ({why})"
                + (f"; best candidate {s['error_m']:.1f} m from the source" if s.get("error_m") is not None else ""))
    if quiet:
        return head
    search = s.get("search_time_s")
    search_text = f"search {search / 3600:.2f} h" if search is not None else "search unfinished"
    ticks_here = s.get("ticks_this_run", s["ticks"])
    resumed = f" (resumed: {ticks_here} flown here)" if ticks_here != s["ticks"] else ""
    lines = [head,
             (f"  sim time {s['sim_time_s'] / 3600:.2f} h ({search_text}), "
             f"distance {s['distance_m'] / 1000:.2f} km, {s['ticks']} ticks{resumed} in {s['wall_time_s']:.2f} s wall "
             f"({s.get('speedup') or 0:.0f}x real time)"),
             (f"  tree tick median {s['tick_ms']['median']:.3f} ms, p99 {s['tick_ms']['p99']:.3f} ms; "
             f"surfacings {s['surfacings']}; " + (f"energy {energy} Wh" if (energy := s.get('energy_used_wh')) is not None
                                                  else "energy not reported by the vehicle"))]
    if s.get("time_by_survey_s"):
        lines.append("  time: " + ", ".join(f"{k.replace('_', ' ')} " + (f"{v / 60:.0f} min" if v >= 59.5 else f"{v:.0f} s")
                                            for k, v in s["time_by_survey_s"].items()))
    if s.get("vent"):
        lines.append(f"  true source ({s['vent']['x']:.0f}, {s['vent']['y']:.0f})")
    for i, c in enumerate(s["candidates"][:3]):
        lines.append(f"  candidate {i + 1}: ({c['x']:.0f}, {c['y']:.0f}) = {c['lat']:.6f}, {c['lon']:.6f}, "
                     f"depth {c['depth']} m, value {c['value']:.2f} at {c['spacing']:.1f} m bins")
    edge = s.get("candidate_edge_m")
    if s["candidates"] and edge is not None and edge <= EDGE_NOTE_M + s["candidates"][0]["spacing"]:
        lines.append(f"  note: the best candidate is {edge:.0f} m inside the region's edge; the plume may be "
                     "strongest beyond it, where the search may not go")
    lines.append("  decisions:")
    for d in s["decisions"]:
        lines.append(f"    {d['t']:8.0f} s  {d['text']}")
    if s.get("abort_reason"):
        lines.append(f"  aborted: {s['abort_reason']}")
    if s.get("link"):
        lines.append("  link: " + ", ".join(f"{k} {v}" for k, v in s["link"].items()))
    safety = [e for e in s["events"] if e["kind"] not in ("gps_surfacing", "gps_fix")]
    if safety:
        lines.append("  safety events:")
        for e in safety:
            lines.append(f"    {e['t']:8.0f} s  {e['detail']}")
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
