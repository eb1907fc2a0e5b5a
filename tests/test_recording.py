"""The rerun recording, read back with rerun's own reader: entity paths, timelines and counts a
mission must produce; the static picture; and nothing recorded without a flag."""

from __future__ import annotations

import collections
import dataclasses
import itertools
import json
import math
import os
import re
import subprocess
import sys
from datetime import timedelta
from typing import Any

import numpy as np
import py_trees
import pytest

rr = pytest.importorskip("rerun")

from autonomy.config import load_mission
from autonomy.mission import Recorders, prepare, run_mission
from autonomy.plot import TrackRecorder, plot_mission
from autonomy.recording import RerunRecorder
from autonomy.tree import short_name


class Readback:
    """Per entity: temporal rows, timelines, static flag and the values of some components."""

    def __init__(self, path) -> None:
        self.rows: collections.Counter = collections.Counter()
        self.static: set[str] = set()
        self.timelines: dict[str, set[str]] = collections.defaultdict(set)
        self.values: dict[tuple[str, str], list] = collections.defaultdict(list)
        self.times: dict[str, list[float]] = collections.defaultdict(list)
        self.static_values: dict[tuple[str, str], list] = collections.defaultdict(list)
        self.at: dict[tuple[str, str], list[tuple[float, Any]]] = collections.defaultdict(list)
        for chunk in rr.chunk.RrdReader(str(path)).store().stream():
            e = str(chunk.entity_path)
            if chunk.is_static:
                self.static.add(e)
                for name, col in chunk.to_record_batch().to_pydict().items():
                    if ":" in name:
                        self.static_values[(e, name)] += col
                continue
            self.rows[e] += chunk.num_rows
            self.timelines[e].update(chunk.timeline_names)
            data = chunk.to_record_batch().to_pydict()
            if "sim_time" in data:
                self.times[e] += [v.total_seconds() if isinstance(v, timedelta) else v / 1e9
                                  for v in data["sim_time"]]
            for comp in ("TextLog:text", "TextLog:level", "StateChange:state", "GraphNodes:node_ids",
                         "GraphNodes:colors", "GraphNodes:labels", "Points3D:labels", "TextDocument:text",
                         "Clear:is_recursive", "Scalars:scalars", "LineStrips3D:strips"):
                if comp in data:
                    self.values[(e, comp)] += data[comp]
                    if "sim_time" in data:
                        secs = [v.total_seconds() if isinstance(v, timedelta) else v / 1e9 for v in data["sim_time"]]
                        self.at[(e, comp)] += list(zip(secs, data[comp]))

    @property
    def entities(self) -> set[str]:
        return set(self.rows) | self.static


def flat(values: list) -> list:
    """One value per row (rerun gives a list per row)."""
    return [v[0] if isinstance(v, list) else v for v in values]


@pytest.fixture(scope="module")
def flight(tmp_path_factory):
    """The default mission, recorded (and tracked for the picture)."""
    out = tmp_path_factory.mktemp("rec")
    rrd = out / "default.rrd"
    mission = load_mission(None)
    run = prepare(mission)
    rec = RerunRecorder(rrd=str(rrd))
    track = TrackRecorder()
    summary = run_mission(mission, run=run, recorder=Recorders([rec, track]))
    return {"mission": mission, "run": run, "summary": summary, "rrd": rrd, "track": track,
            "read": Readback(rrd), "out": out}


def test_entity_paths_a_mission_must_produce(flight):
    r = flight["read"]
    must = ["/world/vehicle", "/world/vehicle/heading", "/world/trail", "/world/true_trail", "/world/samples",
            "/world/region", "/world/source", "/world/start", "/world/recovery", "/world/gps/fixes",
            "/world/gps/jumps", "/world/detections", "/world/plume_truth", "/world/bins/maxima",
            "/world/bins/chosen", "/world/bins/surveyed", "/world/candidates", "/world/callouts",
            "/map/vehicle", "/map/trail", "/map/region", "/map/source", "/map/gps_fixes",
            "/timeseries/depth/measured", "/timeseries/depth/desired", "/timeseries/plume/reading",
            "/timeseries/plume/plume_t", "/timeseries/plume/section_mean", "/timeseries/battery/remaining_wh",
            "/timeseries/battery/reserve_wh", "/timeseries/distance/to_source_m", "/timeseries/nav/error_m",
            "/timeseries/nav/gps_jump_m", "/tree/graph", "/tree/active_branch", "/search/active_plan",
            "/decisions/search", "/decisions/gps", "/decisions/mission", "/story", "/guide"]
    missing = [e for e in must if e not in r.entities]
    assert not missing, missing
    plans = {e for e in r.entities if e.startswith("/world/plans/")}
    assert "/world/plans/spiral/path" in plans
    assert any("DL_" in e and e.endswith("/sections") for e in plans), "Fig. 4 section averages"
    assert any("DL_" in e and e.endswith("/boundary") for e in plans)
    # named by the bin each nested survey refines (bin_slug), not numbered in push order
    blocks = sorted(e for e in plans if "nested" in e and e.endswith("/block"))
    keys = [tuple(d.data["key"]) for d in flight["run"].search.decisions if d.kind == "refine"]
    assert blocks == sorted(f"/world/plans/nested_L{k[0]}_{k[1]}_{k[2]}/block" for k in keys)
    assert not any(re.search(r"/plans/\d\d_", e) for e in plans)


def test_duration_timeline_and_tick_on_every_temporal_entity(flight):
    r, s = flight["read"], flight["summary"]
    for e in r.rows:
        assert {"sim_time", "tick"} <= r.timelines[e], e
    assert "log_time" not in set().union(*(r.timelines[e] for e in r.rows if not e.startswith(("/view", "/container"))))
    # one vehicle pose per tick, on the simulation clock, ending when the mission ended
    assert r.rows["/world/vehicle"] == s["ticks"]
    assert r.rows["/map/vehicle"] == s["ticks"]
    assert r.rows["/timeseries/depth/measured"] == s["ticks"]
    t = r.times["/world/vehicle"]
    assert t == sorted(t)
    assert t[-1] == pytest.approx(s["sim_time_s"], abs=1.0)
    track = flight["track"]
    assert r.rows["/world/samples"] == sum(1 for v in track.reading if not math.isnan(v))


def test_decision_log_has_every_decision_and_safety_event(flight):
    r, run = flight["read"], flight["run"]
    n_search = r.rows["/decisions/search"]
    n_events = sum(r.rows[f"/decisions/{k}"] for k in ("safety", "link", "gps"))
    assert n_search == len(run.search.decisions)
    assert n_events == len(run.status.events)
    # GPS surfacings have their own entity and level, so the log view can leave them out
    gps = [e for e in run.status.events if e.kind in ("gps_surfacing", "gps_fix")]
    assert gps and r.rows["/decisions/gps"] == len(gps)
    assert set(flat(r.values[("/decisions/gps", "TextLog:level")])) == {"DEBUG"}
    assert set(flat(r.values[("/decisions/search", "TextLog:level")])) <= {"INFO", "WARN"}
    texts = [t[0] if isinstance(t, list) else t for t in r.values[("/decisions/search", "TextLog:text")]]
    for d in run.search.decisions:
        assert any(d.text in t for t in texts), d.text
    assert any("[refine]" in t and "refining maximum" in t for t in texts)
    assert any("[line_end]" in t and "track" in t for t in texts)
    safety = [t[0] for t in r.values[("/decisions/gps", "TextLog:text")]]
    assert any("surfacing for GPS" in t for t in safety)
    # the outcome is in the log and heads the story at the end
    outcome = r.values[("/decisions/mission", "TextLog:text")]
    assert len(outcome) == 1 and flight["summary"]["outcome"] in outcome[0][0]
    last_story = max(r.at[("/story", "TextDocument:text")], key=lambda p: p[0])[1][0]
    assert last_story.startswith(f"**Outcome: {flight['summary']['outcome']}")
    assert all(d.text in last_story for d in run.search.decisions)


def test_tree_nodes_and_statuses(flight):
    r, run = flight["read"], flight["run"]
    nodes: list = []

    def walk(n) -> None:  # pre-order, as the tree reads top to bottom
        nodes.append(n)
        for c in n.children:
            walk(c)

    walk(run.root)
    lanes = sorted(e for e in r.entities if e.startswith("/tree/status/"))
    assert len(lanes) == len(nodes)
    # numbered in tree order: sorted by name, the lanes read top to bottom as the tree does
    assert [e.rsplit("/", 1)[-1].split("_", 1)[1] for e in lanes] == [re.sub(r"[^A-Za-z0-9_\-]+", "_", short_name(n))
                                                                     for n in nodes]
    # labelled from t = 0, before any status changed
    first = min(r.at[("/tree/graph", "GraphNodes:labels")], key=lambda p: p[0])
    assert first[0] == 0.0 and len(first[1]) == len(nodes) and all(first[1])
    states = set()
    for e in lanes:
        for v in r.values[(e, "StateChange:state")]:
            states.update(v)
    assert {"RUNNING", "SUCCESS", "FAILURE"} <= states
    graph_ids = r.values[("/tree/graph", "GraphNodes:node_ids")]
    assert graph_ids and all(len(ids) == len(nodes) for ids in graph_ids)
    assert len(r.values[("/tree/graph", "GraphNodes:colors")]) == r.rows["/tree/graph"]
    branches = {v[0] for v in r.values[("/tree/active_branch", "StateChange:state")]}
    assert any("SurfaceForFix" in b for b in branches), branches
    assert any("FlyNextDynamicLawnmower" in b for b in branches)
    assert any("FlyNestedLawnmower" in b for b in branches)
    assert any("FlySpiralWithProfiles" in b for b in branches)


def test_bins_of_every_level_flown(flight):
    r, run = flight["read"], flight["run"]
    levels = {k[0] for k, st in run.search.bins.stats.items() if st.count}
    assert levels == {0, 1, 2}
    for lvl in levels:
        assert r.rows[f"/world/bins/level{lvl}"] >= 1, lvl
    assert r.rows["/world/bins/chosen"] == sum(1 for d in run.search.decisions if d.kind == "refine")


def test_size_and_blueprint(flight):
    assert flight["rrd"].stat().st_size < 50 * 2**20
    reader = rr.chunk.RrdReader(str(flight["rrd"]))
    stores = reader.blueprints()
    assert stores, "the .rrd carries its blueprint"
    names = []
    for chunk in reader.store(store=stores[0]).stream():
        rb = chunk.to_record_batch()
        if "ViewBlueprint:display_name" in rb.schema.names:
            names += [n[0] if isinstance(n, list) else n
                      for n in rb.column("ViewBlueprint:display_name").to_pylist()]
    text = " | ".join(names)
    for want in ("Plan view", "3D", "Map", "Tree", "Node lanes", "Guide", "What ran when", "Story", "Decisions",
                 "All + GPS", "Depth", "Plume", "Battery", "To src", "Nav err"):
        assert want in text, (want, text)


def test_static_picture(flight):
    png = flight["out"] / "mission.png"
    plot_mission(flight["summary"], flight["mission"], png, track=flight["track"])
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000
    bare = flight["out"] / "bare.png"  # the summary alone still draws region, candidates and source
    plot_mission(flight["summary"], flight["mission"], bare)
    assert bare.stat().st_size > 5_000


def test_two_recordings_in_one_process_stay_apart(tmp_path):
    mission = load_mission(None)
    short = dataclasses.replace(mission, safety=dataclasses.replace(mission.safety, max_mission_s=300.0))
    paths = []
    for i in range(2):
        p = tmp_path / f"short{i}.rrd"
        run_mission(short, recorder=RerunRecorder(rrd=str(p)))
        paths.append(p)
    a, b = Readback(paths[0]), Readback(paths[1])
    assert a.rows["/world/vehicle"] == b.rows["/world/vehicle"] == 300
    assert "/decisions/safety" in a.entities  # the hard-stop abort is logged


def test_recorder_needs_a_sink():
    with pytest.raises(ValueError):
        RerunRecorder()


def test_without_flags_nothing_is_recorded(tmp_path):
    code = ("import sys; from autonomy.cli import main; rc = main(['run', '--quiet']); "
            "print('RERUN', 'rerun' in sys.modules); sys.exit(rc)")
    env = dict(os.environ)
    p = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=120, check=False,
                       env=env)
    assert p.returncode == 0, p.stderr
    assert "RERUN False" in p.stdout
    assert not list(tmp_path.rglob("*.rrd"))


def test_serve_stops_quietly_on_ctrl_c(tmp_path):
    """--serve keeps the web viewer up after the flight; Ctrl-C stops it without gRPC ERROR lines."""
    import os
    import signal
    import subprocess
    import sys
    import time

    from test_bad_inputs import mission_text

    m = tmp_path / "short.toml"
    m.write_text(mission_text(("timeout_s = 12600", "timeout_s = 300")))
    p = subprocess.Popen([sys.executable, "-m", "autonomy.cli", "run", str(m), "--serve", "--quiet"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=tmp_path,
                         env=dict(os.environ, PYTHONUNBUFFERED="1"))
    err = []
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            line = p.stderr.readline()
            if not line:
                break
            err.append(line)
            if "press Ctrl-C to stop" in line:
                break
        assert any("press Ctrl-C" in line for line in err), "".join(err)
        p.send_signal(signal.SIGINT)
        out, rest = p.communicate(timeout=30)
    finally:
        if p.poll() is None:  # a viewer that did not stop must not outlive the test
            p.kill()
            p.communicate()
    text = "".join(err) + rest
    assert p.returncode == 0, text
    assert "ERROR" not in text and "Traceback" not in text, text


def test_a_viewer_that_never_listens_costs_no_output(tmp_path):
    """--connect to a port nobody listens on: warned at the start, the flight, its summary, its
    .rrd and its mission log all complete, exit 0 (not a traceback after the flight)."""
    import socket
    import subprocess
    import sys

    from test_bad_inputs import mission_text

    with socket.socket() as s:  # a port that was free a moment ago: nothing listens there
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    m = tmp_path / "short.toml"
    m.write_text(mission_text(("timeout_s = 12600", "timeout_s = 300")))
    p = subprocess.run([sys.executable, "-m", "autonomy.cli", "run", str(m), "--connect",
                        f"rerun+http://127.0.0.1:{port}/proxy", "--rrd", "r.rrd", "--summary", "s.json",
                        "--log", "m.jsonl"], cwd=tmp_path, capture_output=True, text=True, timeout=120, check=False)
    assert p.returncode == 0, p.stderr[-2000:]
    assert "Traceback" not in p.stderr and "no rerun viewer is listening" in p.stderr, p.stderr[-2000:]
    assert "did not reach the rerun viewer" in p.stderr, p.stderr[-2000:]
    assert "re_grpc_client" not in p.stderr and "\x1b[" not in p.stderr   # our words only, no rerun log lines
    assert "sim time" in p.stdout  # the summary is printed
    assert json.loads((tmp_path / "s.json").read_text())["sim_time_s"] > 0
    assert Readback(tmp_path / "r.rrd").rows["/world/vehicle"] > 100
    assert (tmp_path / "m.jsonl").read_text().rstrip().splitlines()[-1].startswith("{")


def test_recorders_all_end_when_one_fails():
    from autonomy.mission import Recorders

    class Broken:
        def on_start(self, run):
            pass

        def on_tick(self, run, state, course):
            pass

        def on_end(self, run, summary):
            raise RuntimeError("viewer gone")

    class Log:
        ended = False

        def on_end(self, run, summary):
            self.ended = True

    log = Log()
    with pytest.raises(RuntimeError, match="viewer gone"):
        Recorders([Broken(), log]).on_end(None, {})
    assert log.ended
    # and a mission whose recorder fails at the end still hands its summary to the caller
    mission = load_mission(None)
    short = dataclasses.replace(mission, safety=dataclasses.replace(mission.safety, max_mission_s=120.0))
    with pytest.raises(RuntimeError) as failed:
        run_mission(short, recorder=Recorders([Broken()]))
    assert failed.value.summary["sim_time_s"] > 60  # type: ignore[attr-defined]


def test_every_section_mean_is_logged_when_its_section_ends(flight):
    r, run = flight["read"], flight["run"]
    dls = [p for p in run.search.completed + run.search.stack if p.kind == "dynamic_lawnmower"]
    means = [m for p in dls for line in p.section_means_history for m in line if not math.isnan(m)]
    assert len(means) > len(dls)  # more than one section per line somewhere
    logged = r.at[("/timeseries/plume/section_mean", "Scalars:scalars")]
    assert sorted(round(v[0], 2) for _, v in logged) == sorted(round(m, 2) for m in means)
    assert len({t for t, _ in logged}) > len(means) // 2, "spread over the mission, not one time per line"


def test_colour_scale_covers_the_readings_and_peaks_are_kept(flight):
    r, track = flight["read"], flight["track"]
    top = max(v for v in track.reading if not math.isnan(v))
    vals = [lab for row in r.values[("/world/legend", "Points3D:labels")] for lab in row]
    scale = max(float(re.match(r"\d+", lab).group()) for lab in vals)
    assert top <= scale < 2 * top, (top, scale)
    for path in ("/timeseries/plume/reading", "/timeseries/depth/measured", "/timeseries/depth/desired"):
        policy = flat(r.static_values[(path, "SeriesLines:aggregation_policy")])
        assert policy == [rr.components.AggregationPolicy.MinMax.value], (path, policy)
    # depth is drawn negative (surface at the top) and surfacings reach it
    depth = r.values[("/timeseries/depth/measured", "Scalars:scalars")]
    assert max(v[0] for v in depth) > -0.3 and min(v[0] for v in depth) < -2.0


def test_one_value_for_the_best_candidate_and_one_bin_notation(flight):
    r, s = flight["read"], flight["summary"]
    value = f"{s['candidates'][0]['value']:.2f}"
    callouts = [lab for v in r.values[("/world/callouts", "Points3D:labels")] for lab in v]
    assert any(lab == f"best: value {value}" for lab in callouts), callouts
    assert value in flat(r.values[("/decisions/mission", "TextLog:text")])[0]
    from autonomy.search.bins import bin_label
    bins = flight["run"].search.bins
    chosen = [tuple(d.data["key"]) for d in flight["run"].search.decisions if d.kind == "refine"]
    plans = flat(r.values[("/search/active_plan", "StateChange:state")])
    for k in chosen:
        assert any(bin_label(k, bins.spacing(k[0])) in p for p in plans), (k, plans)


def test_plans_never_flown_are_cleared_and_flown_ones_stay(flight):
    r, run = flight["read"], flight["run"]
    dl = sorted(e for e in r.entities if re.fullmatch(r"/world/plans/DL_[^/]+", e) or
                re.fullmatch(r"/world/plans/DL_[^/]+/boundary", e))
    cleared = {e for e in r.entities if r.values[(e, "Clear:is_recursive")]}
    flown = {e.rsplit("/", 1)[0] for e in r.entities if e.endswith("/sections")}
    quadrants = {e.removesuffix("/boundary") for e in dl}
    assert len(quadrants) == 4 and len(flown) == 1
    assert cleared == quadrants - flown  # the three quadrants the search never flew
    # the spiral, flown for seconds before the plume was found, is redrawn as flown: far shorter
    spiral = next(p for p in run.search.completed + run.search.stack if p.kind == "spiral")
    planned = np.asarray(spiral.planned_path(), float)
    planned_m = float(np.hypot(*np.diff(planned, axis=0).T).sum())
    last = max(r.at[("/world/plans/spiral/path", "LineStrips3D:strips")], key=lambda p: p[0])[1]
    drawn_m = sum(float(np.hypot(*np.diff(np.asarray(st, float)[:, :2], axis=0).T).sum()) for st in last)
    assert 0 < drawn_m < 0.1 * planned_m, (drawn_m, planned_m)


def test_plume_truth_follows_the_clock_and_is_hidden_by_default(flight):
    r = flight["read"]
    times = sorted(set(r.times["/world/plume_truth"]))
    assert len(times) >= flight["summary"]["sim_time_s"] // 600 - 1
    assert max(b - a for a, b in itertools.pairwise(times)) <= 601.0
    from autonomy.recording import HIDDEN_BY_DEFAULT
    assert "world/plume_truth" in HIDDEN_BY_DEFAULT


def test_blueprint_opens_to_play_in_about_a_minute(flight):
    reader = rr.chunk.RrdReader(str(flight["rrd"]))
    speeds: list[float] = []
    for store in reader.blueprints():
        for chunk in reader.store(store=store).stream():
            rb = chunk.to_record_batch()
            speeds += [v for k in rb.schema.names if k.endswith("playback_speed")
                       for v in flat(rb.column(k).to_pylist()) if v is not None]
    assert speeds, "the time panel's playback speed is set"
    # while flying: the timeout in a minute; the layout sent at the end: the mission as flown
    timeout = flight["mission"].safety.timeout_s
    assert any(50 <= timeout / v <= 70 for v in speeds), speeds
    assert any(50 <= flight["summary"]["sim_time_s"] / v <= 70 for v in speeds), speeds


def test_feedback_message_is_shown_beside_the_node(tmp_path):
    from autonomy.recording import node_label
    mission = load_mission(None)
    short = dataclasses.replace(mission, safety=dataclasses.replace(mission.safety, max_mission_s=120.0))
    run = prepare(short)
    nodes: list = []

    def walk(n) -> None:
        nodes.append(n)
        for c in n.children:
            walk(c)

    walk(run.root)
    for n in nodes:  # a message for every node that sets none itself
        n.feedback_message = n.feedback_message or f"{short_name(n)} says why, at some length, beyond the cut"
    p = tmp_path / "fb.rrd"
    run_mission(short, run=run, recorder=RerunRecorder(rrd=str(p)))
    rows = Readback(p).at[("/tree/graph", "GraphNodes:labels")]
    last = max(rows, key=lambda r: r[0])[1]
    want = [node_label(lab, n.feedback_message) for lab, n in zip(
        [("-> " if isinstance(n, py_trees.composites.Sequence) else "? " if isinstance(n, py_trees.composites.Selector)
          else "=> " if isinstance(n, py_trees.composites.Parallel) else "") + short_name(n) for n in nodes], nodes)]
    assert last == want
    assert all(len(lab) <= len(n.name) + 40 for lab, n in zip(last, nodes))
    assert node_label("GpsFixDue", "x" * 40).endswith("…") and node_label("A", "") == "A"


def test_picture_draws_undulations_as_their_range_and_finds_the_denial_window():
    from autonomy.plot import _envelope, _fault_windows
    from sim.faults import Fault
    t = np.arange(0.0, 7200.0, 1.0)
    depth = 3.0 + 1.5 * np.sin(t / 20.0)  # a yo-yo far denser than the picture's pixels
    depth[4000] = 6.2                     # one deep excursion must survive
    tc, lo, hi = _envelope(t, depth, n=300)
    assert len(tc) == 300 and np.nanmax(hi) == pytest.approx(6.2) and np.nanmin(lo) == pytest.approx(1.5, abs=0.01)
    mission = dataclasses.replace(load_mission(None), faults=[Fault("gps_denied", 1800.0, 1500.0),
                                                             {"kind": "gps_denied", "t": 5000, "duration_s": 60},
                                                             Fault("battery_drop", 100.0, 0.0, 50.0)])
    assert _fault_windows(mission, "gps_denied") == [(1800.0, 3300.0), (5000.0, 5060.0)]
def test_lane_colours_are_fixed_by_kind_and_level(flight):
    r = flight["read"]
    values = max(r.static_values[("/search/active_plan", "StateConfiguration:values")], key=len)
    colours = max(r.static_values[("/search/active_plan", "StateConfiguration:colors")], key=len)
    by_value = dict(zip(values, colours))
    plans = flat(r.values[("/search/active_plan", "StateChange:state")])
    assert set(plans) <= set(by_value)
    dl = [v for v in values if v.startswith("DL(")]
    nested = [v for v in values if v.startswith("nested")]
    assert dl and len(nested) == 2
    # the lawnmower and each nested level apart, and the same colour as in any other run
    assert len({by_value[v] for v in dl + nested}) == 1 + len(nested)
    from autonomy.recording import lane_colour
    code = "from autonomy.recording import lane_colour; print(lane_colour('FlyNestedLawnmower'), lane_colour('x y'))"
    out = {subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                          env={**os.environ, "PYTHONHASHSEED": seed}).stdout for seed in ("1", "2")}
    assert out == {f"{lane_colour('FlyNestedLawnmower')} {lane_colour('x y')}\n"}


def test_the_static_pictures_legend_goes_where_least_is_drawn():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import PatchCollection
    from matplotlib.patches import Rectangle

    from autonomy.plot import emptiest_corner

    fig, ax = plt.subplots()
    try:
        ax.set_xlim(0, 1500)
        ax.set_ylim(0, 1500)
        ax.add_patch(Rectangle((0, 0), 1500, 1500, fill=False))  # the operating region: not counted
        assert emptiest_corner(ax) == "upper left"  # nothing drawn: the usual place
        ax.add_collection(PatchCollection([Rectangle((100, 1100), 300, 300)]))  # survey bins, upper left
        ax.plot([1200, 1300, 1400], [1300, 1350, 1400])  # the path, upper right
        assert emptiest_corner(ax) == "lower left"
        ax.add_patch(Rectangle((50, 50), 400, 300))  # a block, lower left
        assert emptiest_corner(ax) == "lower right"
    finally:
        plt.close(fig)


def test_the_map_keeps_longitudes_continuous_across_the_antimeridian(tmp_path):
    from autonomy.geo import LocalFrame

    rec = RerunRecorder(rrd=str(tmp_path / "r.rrd"))
    rec.frame = LocalFrame(-17.0, 179.995)
    lat_lon = rec._geo([(-2000.0, 0.0), (0.0, 0.0), (2000.0, 0.0)])   # 2 km either side of 179.995
    lons = lat_lon[:, 1]
    assert lons[0] < 180.0 < lons[2] and np.all(np.diff(lons) > 0) and lons[2] - lons[0] < 0.05
