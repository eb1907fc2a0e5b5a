"""A rerun recording of a mission: every decision, on the simulation clock, laid out for a first-time user.

:class:`RerunRecorder` implements the mission loop's ``Recorder`` protocol (``on_start``, ``on_tick``,
``on_end``). It writes to its own :class:`rerun.RecordingStream` (never the global one), so several
missions can be recorded in one process. Two timelines: ``sim_time`` (a duration: the vehicle's
clock) and ``tick`` (a sequence: the mission loop's tick count).

What is where (entity paths; docs/recording.md explains how to read them)::

    world/...          3D, metres, x east, y north, z up = -depth x exaggeration (see the view title)
      region, start, recovery, source (sim truth), legend
      vehicle (+ /heading)       navigated pose each tick
      trail, samples             path flown; every valid reading coloured by plume strength
      true_trail                 where the vehicle really was (simulation only)
      gps/fixes, gps/jumps       GPS fixes and the navigation correction each one caused
      plume_slice                the plume field at survey depth when it was fixed (simulation only)
      bins/level0..N, bins/surveyed, bins/maxima, bins/chosen
      plans/<NN_name>/path       planned path of each survey (spiral, dynamic and nested lawnmowers)
      plans/<NN_name>/sections   Fig. 4: each dynamic-lawnmower section with its average vs plume_t
      plans/<NN_name>/boundary   Fig. 4: the quadrant's shared edges;  plans/<NN>/block: Fig. 5 block
      detections, candidates
    map/...            the same on a lat/lon map (vehicle, trail, region, source, GPS fixes, plan)
    timeseries/...     depth (actual, desired), plume (reading, plume_t, section means), battery,
                       distance (to source, sim), nav (error, GPS jumps)
    tree/graph         the behaviour tree, nodes coloured by status, re-logged when a status changes
    tree/status/...    one StateChange lane per tree node (RUNNING / SUCCESS / FAILURE / idle)
    tree/active_branch the branch of the tree that ran (StateChange);  search/active_plan likewise
    decisions/search   every planner decision with its reason (TextLog)
    decisions/safety   every safety event (TextLog)
    guide              a short markdown "how to read this"

Per-tick cost is kept low: tick data go to Python lists and leave in columns (``send_columns``)
every ``flush_every`` ticks; everything else is logged only when it changes.
"""

from __future__ import annotations

import atexit
import math
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import time
import urllib.parse
from pathlib import Path
from typing import Any

import numpy as np
import py_trees
import rerun as rr
import rerun.blueprint as rrb

from autonomy.errors import UserError
from autonomy.tree import short_name

S = py_trees.common.Status

TIMELINE = "sim_time"
TICK = "tick"

#: tree node colours by status
STATUS_COLOURS = {S.RUNNING: (255, 170, 0, 255), S.SUCCESS: (60, 200, 90, 255),
                  S.FAILURE: (220, 60, 60, 255), S.INVALID: (120, 120, 120, 255)}
STATUS_TEXT = {S.RUNNING: "RUNNING", S.SUCCESS: "SUCCESS", S.FAILURE: "FAILURE", S.INVALID: "idle"}
PLAN_COLOURS = {"spiral": (80, 120, 190, 255), "dynamic_lawnmower": (255, 150, 50, 255),
                "nested_lawnmower": (200, 30, 30, 255)}
SAFETY_LEVELS = {"gps_surfacing": "INFO", "gps_fix": "INFO", "region_entry": "INFO",
                 "abort": "ERROR", "link_lost": "ERROR"}

# plume-strength colour scale: value / vmax -> RGB (blue, cyan, green, yellow, red)
_CMAP_X = np.array([0.0, 0.25, 0.5, 0.75, 1.0])
_CMAP_RGB = np.array([[60, 80, 170], [40, 170, 210], [90, 200, 90], [250, 205, 40], [230, 40, 30]], float)


def plume_colours(values: Any, vmax: float, alpha: int = 255, fade: bool = False) -> np.ndarray:
    """RGBA uint8 colours for plume values on the recording's scale (0 -> blue, vmax -> red).

    ``fade``: weak values are more transparent (alpha from ``alpha/6`` at 0 to ``alpha`` at vmax/2).
    """
    v = np.clip(np.nan_to_num(np.asarray(values, float), nan=0.0) / max(vmax, 1e-9), 0.0, 1.0)
    out = np.empty((v.size, 4), np.uint8)
    for c in range(3):
        out[:, c] = np.interp(v.ravel(), _CMAP_X, _CMAP_RGB[:, c]).astype(np.uint8)
    out[:, 3] = alpha
    if fade:
        out[:, 3] = (alpha * (1 / 6 + 5 / 6 * np.clip(v.ravel() * 2.0, 0.0, 1.0))).astype(np.uint8)
    return out


def slug(text: str) -> str:
    """An entity-path-safe part: DL(-90,180) -> DL_-90_180."""
    return re.sub(r"[^A-Za-z0-9_\-]+", "_", text).strip("_") or "x"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _port_free(port: int) -> bool:
    with socket.socket() as s:
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return False
    return True


# ----------------------------------------------------------------------------------------------
Eye = tuple[tuple[float, float, float], tuple[float, float, float]]


def blueprint(vex: float = 1.0, eye: Eye | None = None, top: Eye | None = None,
              map_zoom: float | None = 14.5) -> rrb.Blueprint:
    """The viewer layout for a first-time user.

    Left: the search area in 3D (tab: the lat/lon map) over four time series (depth, plume,
    battery, distance to source). Right: the behaviour tree coloured by status (tabs: one lane
    per node; the guide), a "what ran when" timeline of the active branch and plan, and the
    decision log. ``vex`` is the depth exaggeration named in the 3D view's title; ``eye`` and
    ``top`` optional (position, look_target) cameras for the 3D view and the plan view.
    """
    history = rrb.VisibleTimeRanges([rrb.VisibleTimeRange(
        TIMELINE, start=rrb.TimeRangeBoundary.infinite(), end=rrb.TimeRangeBoundary.cursor_relative())])
    accumulate = ["world/trail", "world/true_trail", "world/samples", "world/gps/fixes", "world/gps/jumps",
                  "world/detections"]
    def camera(e: Eye | None, up: tuple[float, float, float]) -> rrb.EyeControls3D | None:
        return None if e is None else rrb.EyeControls3D(kind=rrb.Eye3DKind.Orbital, position=e[0],
                                                        look_target=e[1], eye_up=up)

    def spatial(name: str, e: Eye | None, up: tuple[float, float, float]) -> rrb.Spatial3DView:
        return rrb.Spatial3DView(origin="world", name=name, overrides={p: history for p in accumulate},
                                 background=rrb.Background(color=(18, 28, 48)), eye_controls=camera(e, up),
                                 line_grid=rrb.LineGrid3D(visible=False))

    view3d = spatial(f"Search area 3D (depth x{vex:g}; colour = plume strength)", eye, (0.0, 0.0, 1.0))
    plan_view = spatial("Plan view (from above, north up)", top, (0.0, 1.0, 0.0))
    map_view = rrb.MapView(origin="map", name="Map (lat/lon)", zoom=map_zoom)
    whole = rrb.TimeAxis(view_range=rrb.TimeRange(start=rrb.TimeRangeBoundary.infinite(),
                                                   end=rrb.TimeRangeBoundary.infinite()))
    series = rrb.Grid(
        rrb.TimeSeriesView(origin="timeseries/depth", name="Depth (m): actual vs desired", axis_x=whole),
        rrb.TimeSeriesView(origin="timeseries/plume", name="Plume reading, plume_t, section averages", axis_x=whole),
        rrb.TimeSeriesView(origin="timeseries/battery", name="Battery (Wh)", axis_x=whole),
        rrb.TimeSeriesView(origin="timeseries/distance", name="Distance to source (m, sim) / nav error",
                           axis_x=whole),
        grid_columns=2)
    tree_graph = rrb.GraphView(origin="tree/graph", name="Behaviour tree: orange running, green success, "
                               "red failure, grey idle")
    lanes = rrb.StateTimelineView(origin="tree/status", name="Tree nodes: status over time", time_view=whole)
    guide = rrb.TextDocumentView(origin="guide", name="How to read this")
    ran = rrb.StateTimelineView(origin="/", contents=["tree/active_branch", "search/active_plan"],
                                name="What ran when: tree branch and search plan", time_view=whole)
    enc = rrb.encodings
    log = rrb.TextLogView(origin="decisions", name="Decision log (click a row to jump there)",
                          columns=rrb.TextLogColumns(
                              timeline_columns=[enc.TimelineColumn(TIMELINE), enc.TimelineColumn(TICK, visible=False)],
                              text_log_columns=[enc.TextLogColumn(enc.TextLogColumnKind.LogLevel),
                                                enc.TextLogColumn(enc.TextLogColumnKind.Body),
                                                enc.TextLogColumn(enc.TextLogColumnKind.EntityPath, visible=False)]))
    layout = rrb.Horizontal(
        rrb.Vertical(rrb.Tabs(view3d, plan_view, map_view, active_tab=0), series, row_shares=[3, 2]),
        rrb.Vertical(rrb.Tabs(tree_graph, lanes, guide, active_tab=0), ran, log, row_shares=[5, 2, 4]),
        column_shares=[11, 9])
    return rrb.Blueprint(layout, rrb.BlueprintPanel(state="collapsed"), rrb.SelectionPanel(state="collapsed"),
                         rrb.TimePanel(state="collapsed", timeline=TIMELINE))


# ----------------------------------------------------------------------------------------------
class _Node:
    __slots__ = ("node", "path", "entity", "depth", "parent", "label")

    def __init__(self, node: py_trees.behaviour.Behaviour, path: str, depth: int, parent: str | None) -> None:
        self.node = node
        self.path = path
        self.entity = "tree/status/" + path
        self.depth = depth
        self.parent = parent
        kind = ("-> " if isinstance(node, py_trees.composites.Sequence) else
                "? " if isinstance(node, py_trees.composites.Selector) else
                "=> " if isinstance(node, py_trees.composites.Parallel) else "")
        self.label = kind + short_name(node)


class RerunRecorder:
    """Record a mission to rerun: a file (``rrd``), a native viewer (``spawn``), a running viewer
    (``connect``, a gRPC URL), and/or a web viewer served on loopback (``serve``).

    Call :meth:`finish` after the summary is printed: with ``serve`` it keeps the web viewer up
    until Ctrl-C; otherwise it does nothing.
    """

    def __init__(self, rrd: str | None = None, spawn: bool = False, connect: str | None = None,
                 serve: bool = False, app_id: str = "nestsearch", *, flush_every: int = 600,
                 bins_every_s: float = 30.0, map_trail_every_s: float = 60.0,
                 web_port: int | None = None, grpc_port: int | None = None) -> None:
        if not (rrd or spawn or connect or serve):
            raise ValueError("RerunRecorder needs a sink: rrd, spawn, connect or serve")
        self.rrd = Path(rrd) if rrd else None
        if self.rrd is not None:
            try:
                self.rrd.parent.mkdir(parents=True, exist_ok=True)
            except OSError as e:
                raise UserError(f"{self.rrd}: cannot write the recording: {e.strerror}") from None
            if self.rrd.is_dir():
                raise UserError(f"{self.rrd}: is a directory; give a file name like mission.rrd")
        if connect and not re.match(r"^rerun(\+https?)?://", connect):
            raise UserError(f"--connect {connect!r}: expected a rerun gRPC URL like rerun+http://127.0.0.1:9876/proxy")
        self.spawn, self.connect, self.serve = spawn, connect, serve
        self.app_id = app_id
        self.flush_every = flush_every
        self.bins_every_s = bins_every_s
        self.map_trail_every_s = map_trail_every_s
        self.web_port, self.grpc_port = web_port, grpc_port
        self.rec = rr.RecordingStream(app_id)
        self.rec.set_log_time_enabled(False)
        self._server: subprocess.Popen | None = None
        self.viewer_url: str | None = None
        self.counts: dict[str, int] = {}

    # -- sinks --------------------------------------------------------------------------------
    def _open_sinks(self, bp: rrb.Blueprint) -> None:
        sinks: list[Any] = []
        if self.rrd is not None:
            sinks.append(rr.FileSink(str(self.rrd)))
        if self.spawn:
            if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
                print("nestsearch: --spawn: no display here, the native viewer cannot open; "
                      "use --serve (web viewer) or --rrd", file=sys.stderr)
            port = 9876 if _port_free(9876) else _free_port()
            try:
                self.rec.spawn(port=port, connect=False, default_blueprint=bp)
            except Exception as e:  # no viewer binary / display: say so, keep flying
                print(f"nestsearch: cannot spawn the rerun viewer: {e}", file=sys.stderr)
            sinks.append(rr.GrpcSink(f"rerun+http://127.0.0.1:{port}/proxy"))
        if self.connect:
            sinks.append(rr.GrpcSink(self.connect))
        if self.serve:
            sinks.append(rr.GrpcSink(self._start_server()))
        self.rec.set_sinks(*sinks, default_blueprint=bp)

    def _start_server(self) -> str:
        """``rerun --serve-web`` on 127.0.0.1 (web viewer + gRPC proxy); returns its gRPC URL."""
        exe = shutil.which("rerun") or str(Path(sys.executable).with_name("rerun"))
        if not Path(exe).exists() and shutil.which(exe) is None:
            raise UserError("--serve: the `rerun` command (rerun-sdk) is not on PATH")
        grpc = self.grpc_port or (9876 if _port_free(9876) else _free_port())
        web = self.web_port or (9090 if _port_free(9090) else _free_port())
        self._server = subprocess.Popen(
            [exe, "--serve-web", "--bind", "127.0.0.1", "--port", str(grpc), "--web-viewer-port", str(web),
             "--server-memory-limit", "2GB"],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
        atexit.register(self.close_server)  # an interrupted flight must not leave the server behind
        url = f"rerun+http://127.0.0.1:{grpc}/proxy"
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline and _port_free(grpc):
            time.sleep(0.1)
        self.viewer_url = f"http://127.0.0.1:{web}/?url={urllib.parse.quote(url, safe='')}"
        print(f"nestsearch: web viewer on loopback: {self.viewer_url}", file=sys.stderr)
        return url

    def finish(self) -> None:
        """After the mission: keep a served web viewer up until Ctrl-C (no-op otherwise)."""
        if self._server is None:
            return
        try:
            print(f"nestsearch: serving the recording at {self.viewer_url} -- press Ctrl-C to stop", file=sys.stderr)
            while self._server.poll() is None:
                time.sleep(0.5)
        except KeyboardInterrupt:
            pass
        finally:
            self.close_server()

    def close_server(self) -> None:
        """Stop the web viewer's server (also at exit, after an interrupted flight)."""
        if self._server is not None and self._server.poll() is None:
            # let go of the server before stopping it: a stream still connected to a stopped
            # server logs two gRPC ERROR lines at exit
            self.rec.disconnect()
            try:
                os.killpg(self._server.pid, signal.SIGTERM)
                self._server.wait(timeout=10)
            except (ProcessLookupError, subprocess.TimeoutExpired):
                pass
        self._server = None

    # -- helpers ------------------------------------------------------------------------------
    def _time(self, t: float, tick: int) -> None:
        self.rec.set_time(TIMELINE, duration=float(t))
        self.rec.set_time(TICK, sequence=int(tick))

    def _log(self, path: str, *items: Any, static: bool = False) -> None:
        self.rec.log(path, *items, static=static)
        self.counts[path] = self.counts.get(path, 0) + 1

    def z(self, depth: float) -> float:
        """Scene z for a depth (m, down)."""
        return -float(depth) * self.vex

    def _geo(self, xy: Any) -> np.ndarray:
        xy = np.asarray(xy, float).reshape(-1, 2)
        lat, lon = self.frame.to_geodetic(xy[:, 0], xy[:, 1])
        return np.column_stack([np.asarray(lat, float), np.asarray(lon, float)])

    # -- Recorder protocol ----------------------------------------------------------------------
    def on_start(self, run: Any) -> None:
        m = run.mission
        self.run = run
        self.frame = m.frame
        self.params = m.search
        region = m.region
        verts = np.array(region.vertices if region is not None else
                         [(m.start[0] - 750, m.start[1] - 750), (m.start[0] + 750, m.start[1] - 750),
                          (m.start[0] + 750, m.start[1] + 750), (m.start[0] - 750, m.start[1] + 750)], float)
        self.bbox = (verts[:, 0].min(), verts[:, 1].min(), verts[:, 0].max(), verts[:, 1].max())
        extent = max(self.bbox[2] - self.bbox[0], self.bbox[3] - self.bbox[1], 1.0)
        max_depth = max(self.params.profile_max_depth, m.safety.max_depth or 0.0, 1.0)
        self.vex = float(max(1, round(0.1 * extent / max_depth)))
        self.sim = m.sensor == "model" or m.vent_xy is not None
        self.source = m.true_source() if self.sim else None
        self.plume = None
        if m.sensor == "model":
            try:
                self.plume = m.plume()
            except Exception:
                self.plume = None
        self.vmax = self._plume_vmax()
        cx, cy = (self.bbox[0] + self.bbox[2]) / 2, (self.bbox[1] + self.bbox[3]) / 2
        eye = ((cx, self.bbox[1] - 0.12 * extent, 0.8 * extent), (cx, cy + 0.08 * extent, -3.0 * self.vex))
        top = ((cx, cy, 1.9 * extent), (cx, cy, -3.0 * self.vex))
        self._open_sinks(blueprint(self.vex, eye, top))

        # state
        self._cols: dict[str, list] = {k: [] for k in (
            "t", "tick", "x", "y", "z", "hdg", "depth", "desired", "reading", "battery", "dist", "nav_err",
            "tx", "ty")}
        self._prev_xyz: tuple[float, float, float] | None = None
        self._prev_true: tuple[float, float, float] | None = None
        self._prev_fix = True
        self._n_decisions = 0
        self._n_events = 0
        self._tree_sig: tuple | None = None
        self._branch: str | None = None
        self._plan_name: str | None = None
        self._plans: dict[int, tuple[str, Any]] = {}
        self._plan_sig: dict[int, tuple] = {}
        self._completed = 0
        self._bins_t = -math.inf
        self._bins_n = -1
        self._bins_logged_levels: set[int] = set()
        self._map_trail_t = 0.0
        self._map_pt_t = 0.0
        self._map_trail: list[tuple[float, float]] = [tuple(m.start)]
        self._gps_fixes: list[tuple[float, float]] = []
        self._slice_logged = False
        self._detections_logged = 0
        self.counts = {}

        self._time(0.0, 0)
        self._log_static(run, verts)
        self._log_tree_structure(run.root)
        self._log_plans(run, 0.0, 0)

    def _plume_vmax(self) -> float:
        fallback = 10.0 * self.params.plume_t if self.params.plume_t > 0 else 1.0
        if self.plume is None:
            return fallback
        try:
            xs = np.linspace(self.bbox[0], self.bbox[2], 41)
            ys = np.linspace(self.bbox[1], self.bbox[3], 41)
            X, Y = np.meshgrid(xs, ys)
            best = 0.0
            for d in np.linspace(self.params.profile_min_depth, self.params.profile_max_depth, 8):
                v = np.asarray(self.plume.sample(0.0, X.ravel(), Y.ravel(), np.full(X.size, d)), float)
                if np.isfinite(v).any():
                    best = max(best, float(np.nanmax(v)))
            return best if best > 0 else fallback
        except Exception:
            return fallback

    def _log_static(self, run: Any, verts: np.ndarray) -> None:
        m = run.mission
        self._log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        ring = np.vstack([verts, verts[:1]])
        self._log("world/region", rr.LineStrips3D([np.column_stack([ring, np.zeros(len(ring))])],
                                                  colors=[(200, 200, 200, 255)], radii=[rr.Radius.ui_points(1.0)],
                                                  labels=["operating region"]), static=True)
        self._log("map/region", rr.GeoLineStrings(lat_lon=[self._geo(ring)], colors=[(200, 200, 200, 255)],
                                                  radii=[rr.Radius.ui_points(2.0)]), static=True)
        pts = [(m.start, "start", (255, 255, 255, 255)), (m.recovery, "recovery", (180, 180, 255, 255))]
        for xy, name, col in pts:
            self._log(f"world/{name}", rr.Points3D([[xy[0], xy[1], 0.0]], colors=[col], radii=[rr.Radius.ui_points(5.0)],
                                                 labels=[name]), static=True)
            self._log(f"map/{name}", rr.GeoPoints(lat_lon=self._geo([xy]), colors=[col],
                                                 radii=[rr.Radius.ui_points(6.0)]), static=True)
        if self.source is not None:
            sx, sy = self.source
            depth = self._source_depth()
            self._log("world/source", rr.Points3D([[sx, sy, self.z(depth)]], colors=[(255, 0, 200, 255)],
                                                  radii=[rr.Radius.ui_points(7.0)], labels=["true source (simulation)"]), static=True)
            self._log("world/source/column", rr.LineStrips3D([[[sx, sy, 0.0], [sx, sy, self.z(depth)]]],
                                                             colors=[(255, 0, 200, 255)], radii=[rr.Radius.ui_points(1.0)]), static=True)
            self._log("map/source", rr.GeoPoints(lat_lon=self._geo([self.source]), colors=[(255, 0, 200, 255)],
                                                 radii=[rr.Radius.ui_points(8.0)]), static=True)
        # the colour scale, drawn beside the region's south-west corner
        x0, y0 = self.bbox[0] - 120.0, self.bbox[1]
        vals = np.linspace(0, self.vmax, 6)
        ys = y0 + np.linspace(0, 0.5 * (self.bbox[3] - self.bbox[1]), 6)
        self._log("world/legend", rr.Points3D(np.column_stack([np.full(6, x0), ys, np.zeros(6)]),
                                              colors=plume_colours(vals, self.vmax), radii=[rr.Radius.ui_points(7.0)],
                                              labels=[f"{v:.0f}" for v in vals[:-1]] + [f"{vals[-1]:.0f} plume strength"]),
                  static=True)
        # vehicle styling (positions arrive in columns)
        self._log("world/vehicle", rr.Points3D.from_fields(radii=[rr.Radius.ui_points(7.0)], colors=[(255, 255, 255, 255)],
                                                           labels=["AUV"]), static=True)
        self._log("world/vehicle/heading", rr.Arrows3D.from_fields(colors=[(255, 255, 255, 255)],
                                                                   radii=[rr.Radius.ui_points(2.0)]), static=True)
        self._log("world/trail", rr.LineStrips3D.from_fields(colors=[(235, 235, 235, 200)], radii=[rr.Radius.ui_points(1.5)]), static=True)
        self._log("world/true_trail", rr.LineStrips3D.from_fields(colors=[(120, 120, 120, 160)], radii=[rr.Radius.ui_points(0.8)]),
                  static=True)
        self._log("world/samples", rr.Points3D.from_fields(radii=[rr.Radius.ui_points(2.5)]), static=True)
        self._log("map/vehicle", rr.GeoPoints.from_fields(colors=[(255, 255, 255, 255)],
                                                          radii=[rr.Radius.ui_points(7.0)]), static=True)
        styles = {
            "timeseries/depth/actual": ("depth (m)", (80, 170, 255)),
            "timeseries/depth/desired": ("desired depth (m)", (130, 130, 130)),
            "timeseries/plume/reading": ("plume reading", (250, 205, 40)),
            "timeseries/plume/plume_t": (f"plume_t = {self.params.plume_t:g}", (230, 40, 30)),
            "timeseries/battery/remaining_wh": ("battery left (Wh)", (90, 200, 90)),
            "timeseries/distance/to_source_m": ("true distance to source (m)", (255, 0, 200)),
            "timeseries/distance/nav_error_m": ("navigation error (m)", (160, 160, 160)),
        }
        for path, (name, col) in styles.items():
            self._log(path, rr.SeriesLines(names=[name], colors=[col], widths=[1.5]), static=True)
        self._log("timeseries/plume/section_mean", rr.SeriesPoints(names=["section average (dynamic lawnmower)"],
                                                                   colors=[(255, 150, 50)], marker_sizes=[4.0]),
                  static=True)
        self._log("timeseries/distance/gps_jump_m", rr.SeriesPoints(names=["GPS fix: nav jump (m)"],
                                                                    colors=[(255, 80, 255)], marker_sizes=[4.0]),
                  static=True)
        self._log("guide", rr.TextDocument(self._guide(run), media_type=rr.MediaType.MARKDOWN), static=True)

    def _source_depth(self) -> float:
        blobs = getattr(self.plume, "blobs", None)
        if blobs:
            try:
                return float(max(blobs, key=lambda b: b.peak).depth)
            except Exception:
                pass
        return 0.0

    def _guide(self, run: Any) -> str:
        p = self.params
        return f"""# {run.mission.name}: how to read this recording

**Scrub the time bar at the bottom** (timeline `sim_time`, the vehicle's clock). Every view follows it.

* **Search area 3D** (tab: *Map*): the vehicle (white, with heading arrow), the path flown (white line),
  every plume reading as a dot coloured by strength (blue 0 -> red {self.vmax:.0f}; scale at the
  south-west corner), the operating region (grey), the true source (magenta, simulation only).
  Depth is exaggerated x{self.vex:g}. Survey bins sit at survey depth, coloured by their mean reading:
  `bins/level0` ({p.spacing0:g} m), `level1` ({p.spacing0 / 3:g} m), ... Green box: the maximum
  chosen for refinement; yellow dots: the local maxima found. Planned paths: spiral (light blue),
  dynamic lawnmowers (orange, with their sections labelled by average -- green when >= plume_t
  {p.plume_t:g}, as in the paper's Fig. 4 -- and the quadrant edges in white), nested lawnmowers
  (dark red, with their 9 x 9 bin block, Fig. 5). Magenta lines at the surface: GPS fixes and the
  navigation jump each caused. Toggle any of these with the eye icons (expand the left panel).
* **Behaviour tree**: every node, coloured by its status after this tick: orange RUNNING, green
  SUCCESS, red FAILURE, grey idle (not ticked). Guards are checked top first; the first guard whose
  condition holds preempts the search. Tab *Tree nodes* shows each node's status as a lane over time.
* **What ran when**: the branch of the tree that ran (e.g. `GpsFix / SurfaceForFix`) and the search
  plan on top of the stack, as coloured lanes over the whole mission.
* **Decision log**: every decision with its reason (planner) and every safety event. Click a row
  to move the time cursor there.
* **Time series**: depth (actual and desired), plume reading with plume_t and the section averages,
  battery, and the true distance to the source with the navigation error (simulation only).
"""

    def _log_tree_structure(self, root: py_trees.behaviour.Behaviour) -> None:
        nodes: list[_Node] = []
        used: dict[str, int] = {}

        def walk(n: py_trees.behaviour.Behaviour, parent: _Node | None, depth: int) -> None:
            name = slug(short_name(n))
            path = name if parent is None else f"{parent.path}/{name}"
            if path in used:  # two children with the same name
                used[path] += 1
                path = f"{path}_{used[path]}"
            else:
                used[path] = 0
            me = _Node(n, path, depth, parent.path if parent else None)
            nodes.append(me)
            for c in n.children:
                walk(c, me, depth + 1)

        walk(root, None, 0)
        self._nodes = nodes
        self._node_ids = [n.path for n in nodes]
        self._node_labels = [n.label for n in nodes]
        self._node_pos = self._tree_layout(nodes)
        edges = [(n.parent, n.path) for n in nodes if n.parent is not None]
        self._log("tree/graph", rr.GraphEdges(edges, graph_type=rr.GraphType.Directed), static=True)
        values = ["RUNNING", "SUCCESS", "FAILURE", "idle"]
        colours = [STATUS_COLOURS[S.RUNNING], STATUS_COLOURS[S.SUCCESS], STATUS_COLOURS[S.FAILURE],
                   STATUS_COLOURS[S.INVALID]]
        for n in nodes:
            self._log(n.entity, rr.StateConfiguration(values=values, colors=colours), static=True)

    @staticmethod
    def _tree_layout(nodes: list[_Node], indent: float = 28.0, dy: float = 26.0,
                     col_w: float = 330.0) -> list[tuple[float, float]]:
        """Indented rows (like ``nestsearch tree show``), in two columns when the tree is long; a
        column breaks only between subtrees near the top, so each guard stays in one piece."""
        ncol = 2 if len(nodes) > 16 else 1
        target = math.ceil(len(nodes) / ncol)
        pos, col, row = [], 0, 0
        for n in nodes:
            if ncol > 1 and col < ncol - 1 and row >= target - 2 and n.depth <= 2:
                col, row = col + 1, 0
            pos.append((col * col_w + n.depth * indent, row * dy))
            row += 1
        return pos

    # -- per tick -----------------------------------------------------------------------------
    def on_tick(self, run: Any, state: Any, course: Any) -> None:
        t, tick = state.time_s, run.ticks
        c = self._cols
        x, y, d = state.x, state.y, state.depth
        c["t"].append(t)
        c["tick"].append(tick)
        c["x"].append(x)
        c["y"].append(y)
        c["z"].append(-d * self.vex)
        c["hdg"].append(state.heading)
        c["depth"].append(d)
        c["desired"].append(course.depth)
        c["reading"].append(state.reading)
        c["battery"].append(state.battery_wh)
        c["tx"].append(state.true_x)
        c["ty"].append(state.true_y)
        if state.true_x == state.true_x:
            c["nav_err"].append(math.hypot(x - state.true_x, y - state.true_y))
            c["dist"].append(math.hypot(state.true_x - self.source[0], state.true_y - self.source[1])
                             if self.source is not None else math.nan)
        else:
            c["nav_err"].append(math.nan)
            c["dist"].append(math.hypot(x - self.source[0], y - self.source[1]) if self.source is not None
                             else math.nan)
        if state.gps_fix and not self._prev_fix and len(c["x"]) >= 2:
            self._gps_fix(t, tick, (c["x"][-2], c["y"][-2]), (x, y))
        self._prev_fix = state.gps_fix

        planner, status = run.planner, run.status
        if len(planner.decisions) > self._n_decisions:
            self._new_decisions(run, tick)
        if len(status.events) > self._n_events:
            self._new_events(run, tick)
        self._tree(run, t, tick)
        self._log_plans(run, t, tick)
        if (t - self._bins_t >= self.bins_every_s and planner.samples_binned != self._bins_n):
            self._log_bins(run, t, tick)
        if len(c["t"]) >= self.flush_every:
            self._flush()

    def _gps_fix(self, t: float, tick: int, before: tuple[float, float], after: tuple[float, float]) -> None:
        self._time(t, tick)
        jump = math.hypot(after[0] - before[0], after[1] - before[1])
        self._log("world/gps/fixes", rr.Points3D([[after[0], after[1], 0.0]], colors=[(255, 80, 255, 255)],
                                                 radii=[rr.Radius.ui_points(4.0)]))
        self._log("world/gps/jumps", rr.LineStrips3D([[[before[0], before[1], 0.0], [after[0], after[1], 0.0]]],
                                                     colors=[(255, 80, 255, 255)], radii=[rr.Radius.ui_points(1.5)]))
        self._log("timeseries/distance/gps_jump_m", rr.Scalars(jump))
        self._gps_fixes.append(after)
        self._log("map/gps_fixes", rr.GeoPoints(lat_lon=self._geo(self._gps_fixes), colors=[(255, 80, 255, 255)],
                                                radii=[rr.Radius.ui_points(4.0)]))

    # decisions ------------------------------------------------------------------------------
    def _new_decisions(self, run: Any, tick: int) -> None:
        planner = run.planner
        new = planner.decisions[self._n_decisions:]
        self._n_decisions = len(planner.decisions)
        for dec in new:
            self._time(dec.t, tick)
            level = "WARN" if dec.kind in ("exhausted", "detection_ignored") else "INFO"
            self._log("decisions/search", rr.TextLog(f"[{dec.kind}] {dec.text}", level=level))
            if dec.kind == "detection":
                self._detection(run, dec)
            elif dec.kind == "refine":
                self._maxima(run, dec)
            elif dec.kind == "line_end":
                sec = dec.data.get("sections") or []
                if sec:
                    self._log("timeseries/plume/section_mean", rr.Scalars(float(sec[-1])))
            elif dec.kind in ("localized", "exhausted"):
                self._candidates(run)
            if dec.kind in ("refine", "survey_end", "localized", "line_end"):
                self._log_bins(run, dec.t, tick)

    def _new_events(self, run: Any, tick: int) -> None:
        events = run.status.events
        new = events[self._n_events:]
        self._n_events = len(events)
        for ev in new:
            self._time(ev.t, tick)
            self._log("decisions/safety", rr.TextLog(f"[{ev.kind}] {ev.detail}",
                                                     level=SAFETY_LEVELS.get(ev.kind, "WARN")))

    def _detection(self, run: Any, dec: Any) -> None:
        planner = run.planner
        det = planner.detections[-1] if planner.detections else None
        if det is None:
            return
        self._log("world/detections", rr.Points3D(
            [[det["x"], det["y"], self.z(det["depth"])]], colors=[(255, 255, 0, 255)], radii=[rr.Radius.ui_points(6.0)],
            labels=["plume detected"]))
        if self.plume is not None and not self._slice_logged:
            self._plume_slice(dec.t, det["survey_depth"])

    def _plume_slice(self, t: float, depth: float) -> None:
        n = 61
        xs = np.linspace(self.bbox[0], self.bbox[2], n)
        ys = np.linspace(self.bbox[1], self.bbox[3], n)
        X, Y = np.meshgrid(xs, ys)
        try:
            v = np.asarray(self.plume.sample(t, X.ravel(), Y.ravel(), np.full(X.size, depth)), float)
        except Exception:
            return
        self._slice_logged = True
        keep = np.isfinite(v) & (v >= 0.03 * self.vmax)
        if not keep.any():
            return
        z = self.z(depth) - 3.0 * self.vex
        step = (self.bbox[2] - self.bbox[0]) / (n - 1)
        self._log("world/plume_slice", rr.Points3D(
            np.column_stack([X.ravel()[keep], Y.ravel()[keep], np.full(int(keep.sum()), z)]),
            colors=plume_colours(v[keep], self.vmax), radii=[step * 0.42]))

    def _maxima(self, run: Any, dec: Any) -> None:
        bins = run.planner.bins
        key = tuple(dec.data.get("key") or ())
        level = key[0] if key else 0
        found = bins.local_maxima(level, self.params.require_closed_contour)
        z = self.z(run.planner.survey_depth or 0.0) - 1.0 * self.vex
        if found:
            cen = np.array([bins.centre(k) for k in found])
            self._log("world/bins/maxima", rr.Points3D(
                np.column_stack([cen, np.full(len(found), z)]), colors=[(255, 230, 0, 255)], radii=[rr.Radius.ui_points(5.0)],
                labels=[f"max {bins.stats[k].max:.1f}" for k in found], show_labels=False))
        if key:
            s = bins.spacing(level)
            cx, cy = bins.centre(key)
            self._log("world/bins/chosen", rr.Boxes3D(
                centers=[[cx, cy, z]], half_sizes=[[s / 2, s / 2, 0.5]], colors=[(0, 255, 90, 255)], radii=[rr.Radius.ui_points(2.5)],
                fill_mode=rr.components.FillMode.MajorWireframe,
                labels=[f"chosen: bin {key[1:]} level {level}, max {bins.stats[key].max:.1f}"]))

    def _candidates(self, run: Any) -> None:
        cands = run.planner.candidates(5)
        if not cands:
            return
        z = self.z(run.planner.survey_depth or 0.0) + 0.5 * self.vex
        xy = np.array([[c["x"], c["y"]] for c in cands])
        labels = [f"best candidate (mean {c['mean']:.1f})" if i == 0 else f"#{i + 1}" for i, c in enumerate(cands)]
        self._log("world/candidates", rr.Points3D(np.column_stack([xy, np.full(len(xy), z)]),
                                                  colors=[(255, 255, 255, 255)] + [(200, 200, 200, 255)] * (len(xy) - 1),
                                                  radii=[rr.Radius.ui_points(7.0)] + [rr.Radius.ui_points(4.0)] * (len(xy) - 1),
                                                  labels=labels[:1] + [''] * (len(xy) - 1)))
        self._log("map/candidates", rr.GeoPoints(lat_lon=self._geo(xy), colors=[(255, 255, 255, 255)],
                                                 radii=[rr.Radius.ui_points(5.0)]))

    # tree -----------------------------------------------------------------------------------
    def _tree(self, run: Any, t: float, tick: int) -> None:
        sig = tuple(n.node.status for n in self._nodes)
        if sig == self._tree_sig:
            return
        prev = self._tree_sig
        self._tree_sig = sig
        self._time(t, tick)
        self._log("tree/graph", rr.GraphNodes(self._node_ids, positions=self._node_pos, labels=self._node_labels,
                                              colors=[STATUS_COLOURS[s] for s in sig], show_labels=True,
                                              radii=[7.0]))
        for i, n in enumerate(self._nodes):
            if prev is None or prev[i] != sig[i]:
                self._log(n.entity, rr.StateChange(state=STATUS_TEXT[sig[i]]))
        branch = self._active_branch(run.root)
        if branch != self._branch:
            self._branch = branch
            self._log("tree/active_branch", rr.StateChange(state=branch))

    @staticmethod
    def _active_branch(root: py_trees.behaviour.Behaviour) -> str:
        path = []
        n = root
        while n is not None:
            path.append(short_name(n))
            if not n.children:
                break
            running = [c for c in n.children if c.status == S.RUNNING]
            if running:
                n = running[0]
                continue
            done = [c for c in n.children if c.status == S.SUCCESS]
            n = done[-1] if done else None
        return " / ".join(path[-2:]) if len(path) >= 2 else (path[0] if path else "none")

    # plans ----------------------------------------------------------------------------------
    def _log_plans(self, run: Any, t: float, tick: int) -> None:
        planner = run.planner
        top = planner.stack[-1] if planner.stack else None
        name = "search finished" if planner.outcome else (top.name if top is not None else "none")
        if name != self._plan_name:
            self._plan_name = name
            self._time(t, tick)
            self._log("search/active_plan", rr.StateChange(state=name))
        for plan in planner.stack:
            if id(plan) not in self._plans:
                idx = len(self._plans)
                self._plans[id(plan)] = (f"world/plans/{idx:02d}_{slug(self._short(plan))}", plan)
                self._time(t, tick)
                self._plan_static(plan)
        if top is not None:
            self._plan_progress(top, t, tick)
        if len(planner.completed) > self._completed:
            for plan in planner.completed[self._completed:]:
                if id(plan) in self._plans:
                    self._time(t, tick)
                    self._plan_progress(plan, t, tick, force=True)
                    self._plan_path(plan, done=True)
            self._completed = len(planner.completed)

    @staticmethod
    def _short(plan: Any) -> str:
        if plan.kind == "nested_lawnmower":
            return f"nested_{plan.spacing:.0f}m_bin_{'_'.join(str(v) for v in plan.maximum)}"
        return plan.name

    def _plan_static(self, plan: Any) -> None:
        base = self._plans[id(plan)][0]
        self._plan_path(plan)
        if plan.kind == "dynamic_lawnmower":
            L = max(self.bbox[2] - self.bbox[0], self.bbox[3] - self.bbox[1])
            cx, cy = plan.corner
            strips = []
            for u in (plan.u_al, plan.u_ac):
                ext = L
                if plan.region is not None:
                    try:
                        ext = max(0.0, min(L, plan.region.exit_distance((cx, cy), u)))
                    except Exception:
                        pass
                strips.append([[cx, cy, self.z(plan.depth)], [cx + u[0] * ext, cy + u[1] * ext, self.z(plan.depth)]])
            self._log(f"{base}/boundary", rr.LineStrips3D(strips, colors=[(255, 255, 255, 255)], radii=[rr.Radius.ui_points(1.5)]))
        elif plan.kind == "nested_lawnmower":
            x0, y0 = plan.block_sw
            s = plan.block_side
            z = self.z(plan.depth)
            sq = [[x0, y0, z], [x0 + s, y0, z], [x0 + s, y0 + s, z], [x0, y0 + s, z], [x0, y0, z]]
            self._log(f"{base}/block", rr.LineStrips3D([sq], colors=[(200, 30, 30, 255)], radii=[rr.Radius.ui_points(1.5)]))

    def _plan_path(self, plan: Any, done: bool = False) -> None:
        base = self._plans[id(plan)][0]
        pts = plan.planned_path()
        if len(pts) < 2:
            return
        z = self.z(getattr(plan, "depth", 0.0) if plan.kind != "spiral" else 0.0)
        col = PLAN_COLOURS.get(plan.kind, (200, 200, 200, 255))
        if done:  # muted toward the 3D view's background
            col = tuple(int(0.45 * a + 0.55 * b) for a, b in zip(col[:3], (18, 28, 48))) + (255,)
        xy = np.asarray(pts, float)
        self._log(f"{base}/path", rr.LineStrips3D([np.column_stack([xy, np.full(len(xy), z)])], colors=[col],
                                                  radii=[rr.Radius.ui_points(0.8 if done or plan.kind == "spiral" else 1.5)]))
        if not done:
            self._log("map/planned", rr.GeoLineStrings(lat_lon=[self._geo(xy)], colors=[col],
                                                       radii=[rr.Radius.ui_points(2.0)]))

    def _plan_progress(self, plan: Any, t: float, tick: int, force: bool = False) -> None:
        if plan.kind != "dynamic_lawnmower":
            return
        sig = (len(plan.lines_flown), len(plan.sections), plan.phase, plan.done)
        if not force and self._plan_sig.get(id(plan)) == sig:
            return
        old = self._plan_sig.get(id(plan))
        self._plan_sig[id(plan)] = sig
        self._time(t, tick)
        base = self._plans[id(plan)][0]
        if old is None or old[0] != sig[0]:
            self._plan_path(plan, done=plan.done)
        centres, labels, colours = [], [], []
        sp = plan.spacing
        lines = list(zip(plan.lines_flown, plan.section_means_history))
        if plan.phase == "line" and not plan.done and len(plan.sections) > 1:
            u = (plan.u_al[0] * plan.direction, plan.u_al[1] * plan.direction)
            end = (plan.origin[0] + u[0], plan.origin[1] + u[1])
            lines.append(((plan.origin, end), [s.mean for s in plan.sections[:-1] if s.count]))
        for (a, b), means in lines:
            L = math.hypot(b[0] - a[0], b[1] - a[1])
            if L <= 0:
                continue
            u = ((b[0] - a[0]) / L, (b[1] - a[1]) / L)
            for k, mean in enumerate(means):
                centres.append([a[0] + u[0] * (k + 0.5) * sp, a[1] + u[1] * (k + 0.5) * sp,
                                self.z(plan.depth) + 1.0 * self.vex])
                labels.append(f"{mean:.1f}")
                colours.append((60, 220, 90, 255) if mean >= plan.plume_t else (150, 150, 150, 255))
        if centres:
            self._log(f"{base}/sections", rr.Boxes3D(
                centers=centres, half_sizes=[[sp / 2 * 0.97, sp / 2 * 0.97, 0.2]] * len(centres), colors=colours,
                labels=labels, radii=[rr.Radius.ui_points(1.0)], fill_mode=rr.components.FillMode.MajorWireframe))

    # bins -----------------------------------------------------------------------------------
    def _log_bins(self, run: Any, t: float, tick: int) -> None:
        planner = run.planner
        bins = planner.bins
        self._bins_t = t
        self._bins_n = planner.samples_binned
        self._time(t, tick)
        z0 = self.z(planner.survey_depth if planner.survey_depth is not None else self.params.profile_min_depth)
        by_level: dict[int, list] = {}
        for key, st in bins.stats.items():
            if st.count and bins.exists(key):
                by_level.setdefault(key[0], []).append((key, st))
        for level in sorted(set(by_level) | self._bins_logged_levels):
            items = by_level.get(level, [])
            if not items:
                continue
            self._bins_logged_levels.add(level)
            s = bins.spacing(level)
            z = z0 - 1.5 * self.vex + level * 0.4 * self.vex
            cen = np.array([(*bins.centre(k), z) for k, _ in items])
            means = np.array([st.mean for _, st in items])
            self._log(f"world/bins/level{level}", rr.Boxes3D(
                centers=cen, half_sizes=np.tile([s / 2 * 0.94, s / 2 * 0.94, 0.05 * self.vex], (len(items), 1)),
                colors=plume_colours(means, self.vmax), fill_mode=rr.components.FillMode.Solid,
                labels=[f"{m:.1f}" for m in means], show_labels=False))
        if bins.surveyed:
            keys = sorted(bins.surveyed)
            cen = np.array([(*bins.centre(k), z0 - 1.5 * self.vex + k[0] * 0.4 * self.vex + 0.3) for k in keys])
            hs = np.array([[bins.spacing(k[0]) / 2 * 0.94] * 2 + [0.05 * self.vex] for k in keys])
            self._log("world/bins/surveyed", rr.Boxes3D(centers=cen, half_sizes=hs, colors=[(255, 255, 255, 90)],
                                                        radii=[rr.Radius.ui_points(0.5)], fill_mode=rr.components.FillMode.MajorWireframe))

    # columns --------------------------------------------------------------------------------
    def _flush(self) -> None:
        c = self._cols
        n = len(c["t"])
        if n == 0:
            return
        t = np.asarray(c["t"], float)
        tick = np.asarray(c["tick"], np.int64)
        idx = [rr.TimeColumn(TIMELINE, duration=t), rr.TimeColumn(TICK, sequence=tick)]
        x, y, z = (np.asarray(c[k], float) for k in ("x", "y", "z"))
        pos = np.column_stack([x, y, z])
        send = self._send
        send("world/vehicle", idx, rr.Points3D.columns(positions=pos))
        hdg = np.asarray(c["hdg"], float)
        arrow = 40.0
        send("world/vehicle/heading", idx, rr.Arrows3D.columns(
            origins=pos, vectors=np.column_stack([arrow * np.sin(hdg), arrow * np.cos(hdg), np.zeros(n)])))
        prev = np.vstack([[self._prev_xyz] if self._prev_xyz is not None else pos[:1], pos[:-1]])
        send("world/trail", idx, rr.LineStrips3D.columns(strips=np.stack([prev, pos], axis=1)))
        self._prev_xyz = tuple(pos[-1])
        tx, ty = np.asarray(c["tx"], float), np.asarray(c["ty"], float)
        ok = np.isfinite(tx)
        if ok.any():
            tpos = np.column_stack([tx, ty, z])[ok]
            tprev = np.vstack([[self._prev_true] if self._prev_true is not None else tpos[:1], tpos[:-1]])
            send("world/true_trail", [rr.TimeColumn(TIMELINE, duration=t[ok]), rr.TimeColumn(TICK, sequence=tick[ok])],
                 rr.LineStrips3D.columns(strips=np.stack([tprev, tpos], axis=1)))
            self._prev_true = tuple(tpos[-1])
        reading = np.asarray(c["reading"], float)
        ok = np.isfinite(reading)
        if ok.any():
            sidx = [rr.TimeColumn(TIMELINE, duration=t[ok]), rr.TimeColumn(TICK, sequence=tick[ok])]
            send("world/samples", sidx, rr.Points3D.columns(positions=pos[ok],
                                                            colors=plume_colours(reading[ok], self.vmax)))
            send("timeseries/plume/reading", sidx, rr.Scalars.columns(scalars=reading[ok]))
        ends = [0, n - 1] if n > 1 else [0]
        send("timeseries/plume/plume_t", [rr.TimeColumn(TIMELINE, duration=t[ends]), rr.TimeColumn(TICK, sequence=tick[ends])],
             rr.Scalars.columns(scalars=np.full(len(ends), self.params.plume_t)))
        send("timeseries/depth/actual", idx, rr.Scalars.columns(scalars=np.asarray(c["depth"], float)))
        send("timeseries/depth/desired", idx, rr.Scalars.columns(scalars=np.asarray(c["desired"], float)))
        for key, path in (("battery", "timeseries/battery/remaining_wh"), ("dist", "timeseries/distance/to_source_m"),
                          ("nav_err", "timeseries/distance/nav_error_m")):
            v = np.asarray(c[key], float)
            ok = np.isfinite(v)
            if ok.any():
                send(path, [rr.TimeColumn(TIMELINE, duration=t[ok]), rr.TimeColumn(TICK, sequence=tick[ok])],
                     rr.Scalars.columns(scalars=v[ok]))
        send("map/vehicle", idx, rr.GeoPoints.columns(positions=self._geo(np.column_stack([x, y]))))
        # the map trail: the whole path so far (every 10 s), re-logged every map_trail_every_s
        for i in range(n):
            if t[i] - self._map_pt_t >= 10.0 or i == n - 1:
                self._map_pt_t = t[i]
                self._map_trail.append((x[i], y[i]))
            if t[i] - self._map_trail_t >= self.map_trail_every_s:
                self._map_trail_t = t[i]
                self._time(t[i], int(tick[i]))
                self._log("map/trail", rr.GeoLineStrings(lat_lon=[self._geo(self._map_trail)],
                                                         colors=[(255, 255, 255, 255)],
                                                         radii=[rr.Radius.ui_points(1.5)]))
        for v in c.values():
            v.clear()

    def _send(self, path: str, idx: list, columns: Any) -> None:
        self.rec.send_columns(path, indexes=idx, columns=columns)
        self.counts[path] = self.counts.get(path, 0) + 1

    def on_end(self, run: Any, summary: dict) -> None:
        t = run.last_state.time_s if run.last_state is not None else 0.0
        # anything that arrived after the last tick (the abort note, the final decisions)
        if len(run.planner.decisions) > self._n_decisions:
            self._new_decisions(run, run.ticks)
        if len(run.status.events) > self._n_events:
            self._new_events(run, run.ticks)
        self._flush()
        self._log_bins(run, t, run.ticks)
        self._candidates(run)
        self._time(t, run.ticks)
        outcome = summary.get("outcome", "?")
        err = summary.get("error_m")
        text = (f"[mission_end] {outcome}" + (f", error {err:.1f} m" if err is not None else "")
                + f" after {t:.0f} s, {summary.get('distance_m', 0) / 1000:.2f} km")
        self.summary_text = text
        self.rec.log("mission/outcome", rr.TextLog(text, level="INFO"))
        self.rec.flush(timeout_sec=30.0)
        if self._server is None:
            self.rec.disconnect()
