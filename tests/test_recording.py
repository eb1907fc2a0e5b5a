"""The rerun recording, read back with rerun's own reader: entity paths, timelines and counts a
mission must produce; the static picture; and nothing recorded without a flag."""

from __future__ import annotations

import collections
import dataclasses
import math
import os
import subprocess
import sys
from datetime import timedelta

import pytest

rr = pytest.importorskip("rerun")

from autonomy.config import load_mission  # noqa: E402
from autonomy.mission import Recorders, prepare, run_mission  # noqa: E402
from autonomy.plot import TrackRecorder, plot_mission  # noqa: E402
from autonomy.recording import RerunRecorder  # noqa: E402
from autonomy.tree import short_name  # noqa: E402


class Readback:
    """Per entity: temporal rows, timelines, static flag and the values of some components."""

    def __init__(self, path) -> None:
        self.rows: collections.Counter = collections.Counter()
        self.static: set[str] = set()
        self.timelines: dict[str, set[str]] = collections.defaultdict(set)
        self.values: dict[tuple[str, str], list] = collections.defaultdict(list)
        self.times: dict[str, list[float]] = collections.defaultdict(list)
        for chunk in rr.chunk.RrdReader(str(path)).store().stream():
            e = str(chunk.entity_path)
            if chunk.is_static:
                self.static.add(e)
                continue
            self.rows[e] += chunk.num_rows
            self.timelines[e].update(chunk.timeline_names)
            data = chunk.to_record_batch().to_pydict()
            if "sim_time" in data:
                self.times[e] += [v.total_seconds() if isinstance(v, timedelta) else v / 1e9
                                  for v in data["sim_time"]]
            for comp in ("TextLog:text", "StateChange:state", "GraphNodes:node_ids", "GraphNodes:colors"):
                if comp in data:
                    self.values[(e, comp)] += data[comp]

    @property
    def entities(self) -> set[str]:
        return set(self.rows) | self.static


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
            "/world/gps/jumps", "/world/detections", "/world/plume_slice", "/world/bins/maxima",
            "/world/bins/chosen", "/world/bins/surveyed", "/world/candidates",
            "/map/vehicle", "/map/trail", "/map/region", "/map/source", "/map/gps_fixes",
            "/timeseries/depth/actual", "/timeseries/depth/desired", "/timeseries/plume/reading",
            "/timeseries/plume/plume_t", "/timeseries/plume/section_mean", "/timeseries/battery/remaining_wh",
            "/timeseries/distance/to_source_m", "/timeseries/distance/nav_error_m",
            "/tree/graph", "/tree/active_branch", "/search/active_plan",
            "/decisions/search", "/decisions/safety", "/guide"]
    missing = [e for e in must if e not in r.entities]
    assert not missing, missing
    plans = {e for e in r.entities if e.startswith("/world/plans/")}
    assert any("spiral" in e and e.endswith("/path") for e in plans)
    assert any("DL_" in e and e.endswith("/sections") for e in plans), "Fig. 4 section averages"
    assert any("DL_" in e and e.endswith("/boundary") for e in plans)
    assert sum(1 for e in plans if "nested" in e and e.endswith("/block")) == 2, "one block per nested survey"


def test_duration_timeline_and_tick_on_every_temporal_entity(flight):
    r, s = flight["read"], flight["summary"]
    for e in r.rows:
        assert {"sim_time", "tick"} <= r.timelines[e], e
    assert "log_time" not in set().union(*(r.timelines[e] for e in r.rows if not e.startswith(("/view", "/container"))))
    # one vehicle pose per tick, on the simulation clock, ending when the mission ended
    assert r.rows["/world/vehicle"] == s["ticks"]
    assert r.rows["/map/vehicle"] == s["ticks"]
    assert r.rows["/timeseries/depth/actual"] == s["ticks"]
    t = r.times["/world/vehicle"]
    assert t == sorted(t)
    assert t[-1] == pytest.approx(s["sim_time_s"], abs=1.0)
    track = flight["track"]
    assert r.rows["/world/samples"] == sum(1 for v in track.reading if not math.isnan(v))


def test_decision_log_has_every_decision_and_safety_event(flight):
    r, run = flight["read"], flight["run"]
    n_search = r.rows["/decisions/search"]
    n_safety = r.rows["/decisions/safety"]
    assert n_search == len(run.planner.decisions)
    assert n_safety == len(run.status.events)
    assert n_search + n_safety == len(run.planner.decisions) + len(run.status.events)
    texts = [t[0] if isinstance(t, list) else t for t in r.values[("/decisions/search", "TextLog:text")]]
    for d in run.planner.decisions:
        assert any(d.text in t for t in texts), d.text
    assert any("[refine]" in t and "refining maximum" in t for t in texts)
    assert any("[line_end]" in t and "track" in t for t in texts)
    safety = [t[0] for t in r.values[("/decisions/safety", "TextLog:text")]]
    assert any("surfacing for GPS" in t for t in safety)


def test_tree_nodes_and_statuses(flight):
    r, run = flight["read"], flight["run"]
    nodes = list(run.root.iterate()) if hasattr(run.root, "iterate") else []
    lanes = {e for e in r.entities if e.startswith("/tree/status/")}
    assert len(lanes) == len(nodes)
    for n in nodes:
        assert any(e.rsplit("/", 1)[-1].startswith(short_name(n)) for e in lanes), short_name(n)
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
    levels = {k[0] for k, st in run.planner.bins.stats.items() if st.count}
    assert levels == {0, 1, 2}
    for lvl in levels:
        assert r.rows[f"/world/bins/level{lvl}"] >= 1, lvl
    assert r.rows["/world/bins/chosen"] == sum(1 for d in run.planner.decisions if d.kind == "refine")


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
    for want in ("Search area 3D", "Plan view", "Map", "Behaviour tree", "Tree nodes", "What ran when",
                 "Decision log", "Depth", "Plume reading", "Battery", "Distance to source"):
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
    p = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=120,
                       env=env)
    assert p.returncode == 0, p.stderr
    assert "RERUN False" in p.stdout
    assert not list(tmp_path.rglob("*.rrd"))
