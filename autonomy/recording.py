"""A rerun recording of a mission: every decision, on the simulation clock, laid out for a first-time user.

:class:`RerunRecorder` implements the mission loop's ``Recorder`` protocol (``on_start``, ``on_tick``,
``on_end``). It writes to its own :class:`rerun.RecordingStream` (never the global one), so several
missions can be recorded in one process. Two timelines: ``sim_time`` (a duration: the vehicle's
clock) and ``tick`` (a sequence: the mission loop's tick count).

What is where (entity paths; docs/recording.md explains how to read them)::

    world/...          3D, metres, x east, y north, z up = -depth x exaggeration (see the view title)
      region, start, recovery, source (sim truth), legend, labels (placed so they do not overlap)
      vehicle (+ /heading)       navigated pose each tick
      trail, samples             path flown; every valid reading coloured by plume strength
      true_trail                 where the vehicle really was (simulation only)
      gps/fixes, gps/jumps       GPS fixes and the navigation correction each one caused
      plume_truth                the true plume field near survey depth, every 10 min (simulation only;
                                 hidden by default)
      bins/level0..N, bins/surveyed, bins/maxima, bins/chosen, candidates
                                 the search state, all on one "map plane" below the deepest profile
      plans/<kind>_<name>/path   each survey's path: active (bright), pending (faint), flown (muted,
                                 as flown); never-flown plans are cleared when the search ends
      plans/<DL>/sections        Fig. 4: each dynamic-lawnmower section with its average vs plume_t
      plans/<DL>/boundary        Fig. 4: the quadrant's shared edges;  plans/<nested>/block: Fig. 5 block
      detections
    map/...            the same on a lat/lon map (vehicle, trail, region, source, GPS fixes, plan)
    timeseries/...     depth (measured, desired; drawn negative: the surface at the top), plume (reading, plume_t, every
                       section mean), battery (with the reserve), distance to source (sim), nav (error,
                       GPS jumps)
    tree/graph         the behaviour tree: nodes coloured by status, each with its feedback message
    tree/status/NN_... one StateChange lane per tree node, NN in tree order
    tree/active_branch the branch of the tree that ran (StateChange);  search/active_plan likewise
    decisions/search   every search decision with its reason (TextLog, INFO; WARN when nothing found)
    decisions/safety   every guard event (WARN; ERROR for an abort)
    decisions/link     link lost / restored (ERROR / WARN);  decisions/gps: GPS surfacings (DEBUG)
    decisions/mission  the outcome
    story              the decisions so far as wrapped markdown (TextDocument)
    guide              a short markdown "how to read this"

Per-tick cost is kept low: tick data go to Python lists and leave in columns (``send_columns``)
every ``flush_every`` ticks; everything else is logged only when it changes.

The search state is read through :meth:`RerunRecorder._search` and a few plan attributes (listed in
docs/recording.md), so a different search state needs changes in one place.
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
import zlib
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import numpy as np
import numpy.typing as npt
import py_trees
import rerun as rr
import rerun.blueprint as rrb

from autonomy.errors import UserError
from autonomy.search.bins import bin_label, bin_slug
from autonomy.tree import short_name
from autonomy.vehicles.base import is_simulated

if TYPE_CHECKING:
    from rerun.blueprint.api import VisualizerLike
    from rerun.encodings import EntityPathLike

S = py_trees.common.Status


def _ui_points(radius: float) -> npt.NDArray[np.float32]:
    """``rr.Radius.ui_points``, typed as what it returns (a float32 array): its stub says ``ArrayLike``,
    which the archetypes' ``radii=`` do not accept as a list item."""
    return cast("npt.NDArray[np.float32]", rr.Radius.ui_points(radius))

TIMELINE = "sim_time"
TICK = "tick"

#: tree node colours by status
STATUS_COLOURS = {S.RUNNING: (255, 170, 0, 255), S.SUCCESS: (60, 200, 90, 255),
                  S.FAILURE: (220, 60, 60, 255), S.INVALID: (120, 120, 120, 255)}
STATUS_TEXT = {S.RUNNING: "RUNNING", S.SUCCESS: "SUCCESS", S.FAILURE: "FAILURE", S.INVALID: "idle"}
PLAN_COLOURS = {"spiral": (80, 150, 230, 255), "dynamic_lawnmower": (255, 150, 50, 255),
                "nested_lawnmower": (230, 50, 50, 255)}
#: safety events: (entity under decisions/, level)
#: (search decisions are INFO; anything else a guard did is WARN)
EVENT_ROUTE = {"gps_surfacing": ("gps", "DEBUG"), "gps_fix": ("gps", "DEBUG"), "gps_denied": ("gps", "WARN"),
               "link_lost": ("link", "ERROR"), "link_restored": ("link", "WARN"), "abort": ("safety", "ERROR")}
#: fixed lane colours for "what ran when", by a word in the lane's value (first match wins)
LANE_COLOURS = (("finished", (60, 200, 90)), ("Spiral", (80, 150, 230)), ("spiral", (80, 150, 230)),
                ("Dynamic", (255, 150, 50)), ("DL(", (255, 150, 50)), ("Nested", (230, 50, 50)),
                ("nested", (230, 50, 50)), ("Gps", (200, 80, 220)), ("Surface", (200, 80, 220)),
                ("Link", (120, 120, 255)), ("Depth", (0, 190, 190)), ("Battery", (240, 220, 60)),
                ("Region", (170, 120, 60)), ("Timeout", (150, 150, 150)), ("Complete", (60, 200, 90)),
                ("Return", (150, 150, 150)), ("none", (90, 90, 90)))
NESTED_SHADES = ((230, 50, 50), (175, 40, 130), (120, 50, 190), (80, 60, 150))
MAP_COLOURS = {"trail": (20, 70, 200, 255), "vehicle": (255, 110, 0, 255), "candidates": (0, 150, 60, 255),
               "region": (40, 40, 40, 255), "planned": (200, 0, 0, 255), "start": (0, 0, 0, 255),
               "recovery": (90, 90, 200, 255), "source": (255, 0, 200, 255), "gps": (170, 0, 170, 255)}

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


def nice_ceiling(v: float) -> float:
    """The next round number at or above ``v`` (1, 2, 2.5, 5 x 10^k): a colour scale's top."""
    if not v > 0 or not math.isfinite(v):
        return 1.0
    k = 10.0 ** math.floor(math.log10(v))
    for m in (1.0, 2.0, 2.5, 5.0, 10.0):
        if m * k >= v * (1 - 1e-9):
            return m * k
    return 10.0 * k


def lane_colour(value: str) -> tuple[int, int, int]:
    """A fixed colour for a "what ran when" lane value: by kind (nested surveys shaded by the
    level they refine), else from a stable hash."""
    level = re.search(r"nested .* over bin L?(\d+)\b", value)
    if level:
        return NESTED_SHADES[min(int(level.group(1)), len(NESTED_SHADES) - 1)]
    for word, col in LANE_COLOURS:
        if word in value:
            return col
    h = zlib.crc32(value.encode())
    return (80 + h % 150, 80 + (h >> 8) % 150, 80 + (h >> 16) % 150)


def node_label(name: str, feedback: str, limit: int = 32) -> str:
    """A tree node's label: its name and, when it has one, its feedback message cut to ``limit``
    characters (a long message would shrink the whole tree to fit)."""
    if not feedback:
        return name
    return f"{name}: {feedback if len(feedback) <= limit else feedback[:limit - 1] + '…'}"


def slug(text: str) -> str:
    """An entity-path-safe part: DL(-90,180) -> DL_-90_180."""
    return re.sub(r"[^A-Za-z0-9_\-]+", "_", text).strip("_") or "x"


def spread_labels(points: list[tuple[float, float]], min_gap: float) -> list[tuple[float, float]]:
    """Label anchors near ``points`` (m) that keep ``min_gap`` (m) apart: each label that would sit
    too close to one placed before it moves north in steps of ``min_gap`` (first come, first placed)."""
    placed: list[tuple[float, float]] = []
    for x, y in points:
        ly = y
        while any(abs(x - px) < 4 * min_gap and abs(ly - py) < min_gap for px, py in placed):
            ly += min_gap
        placed.append((x, ly))
    return placed


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def viewer_listening(url: str, timeout_s: float = 1.0) -> bool:
    """True when something accepts a TCP connection at a rerun gRPC ``url``'s host and port
    (rerun+http://host:port/proxy; port 9876 when none is given)."""
    from urllib.parse import urlsplit

    parts = urlsplit(url.replace("rerun+", "", 1).replace("rerun://", "http://", 1))
    try:
        with socket.create_connection((parts.hostname or "127.0.0.1", parts.port or 9876), timeout=timeout_s):
            return True
    except (OSError, ValueError):
        return False


def _port_free(port: int) -> bool:
    with socket.socket() as s:
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return False
    return True


# ----------------------------------------------------------------------------------------------
Eye = tuple[tuple[float, float, float], tuple[float, float, float]]

#: what the 3D views hide by default (the truth is in the time series and at the source's mark)
HIDDEN_BY_DEFAULT = ("world/plume_truth",)


def blueprint(vex: float = 1.0, eye: Eye | None = None, top: Eye | None = None,
              map_zoom: float | None = 14.5, *, depth_range: tuple[float, float] | None = None,
              lanes: list[str] | None = None, lanes_hidden: int = 0,
              playback_speed: float | None = None,
              battery_range: tuple[float, float] | None = None) -> rrb.Blueprint:
    """The viewer layout for a first-time user (fits 1280 x 800: short tab names).

    Left: the plan view (tabs: 3D, Map) over the time series (depth, plume, navigation error,
    true distance to the source, battery). Right: the behaviour tree with each node's feedback (tabs: node
    lanes; the guide), "what ran when" (tree branch and search plan) and the decisions (tabs:
    the wrapped story; the log of search, guard and link events; everything including GPS).
    ``vex`` is the depth exaggeration named in the 3D title; ``eye``/``top`` optional (position,
    look_target) cameras; ``depth_range`` (m, drawn negative) and ``battery_range`` (Wh) fix
    those axes; ``lanes`` limits the node-lane tab to those entities (``lanes_hidden`` counts
    the constant ones left out); ``playback_speed`` opens the time panel at that speed (x real
    time).
    """
    history = rrb.VisibleTimeRanges([rrb.VisibleTimeRange(
        TIMELINE, start=rrb.TimeRangeBoundary.infinite(), end=rrb.TimeRangeBoundary.cursor_relative())])
    accumulate = ["world/trail", "world/true_trail", "world/samples", "world/gps/fixes", "world/gps/jumps",
                  "world/detections"]
    overrides: dict[EntityPathLike, VisualizerLike] = {p: history for p in accumulate}
    overrides.update({p: rrb.EntityBehavior(visible=False) for p in HIDDEN_BY_DEFAULT})

    def camera(e: Eye | None, up: tuple[float, float, float]) -> rrb.EyeControls3D | None:
        return None if e is None else rrb.EyeControls3D(kind=rrb.Eye3DKind.Orbital, position=e[0],
                                                        look_target=e[1], eye_up=up)

    def spatial(name: str, e: Eye | None, up: tuple[float, float, float]) -> rrb.Spatial3DView:
        return rrb.Spatial3DView(origin="world", name=name, overrides=overrides,
                                 background=rrb.Background(color=(18, 28, 48)), eye_controls=camera(e, up),
                                 line_grid=rrb.LineGrid3D(visible=False))

    plan_view = spatial("Plan view (north up)", top, (0.0, 1.0, 0.0))
    view3d = spatial(f"3D (depth x{vex:g})", eye, (0.0, 0.0, 1.0))
    map_view = rrb.MapView(origin="map", name="Map", zoom=map_zoom)
    whole = rrb.TimeAxis(view_range=rrb.TimeRange(start=rrb.TimeRangeBoundary.infinite(),
                                                   end=rrb.TimeRangeBoundary.infinite()))
    no_legend = rrb.PlotLegend(visible=False)

    def chart(origin: str, name: str, y_range: tuple[float, float] | None = None) -> rrb.TimeSeriesView:
        axis = rrb.ScalarAxis(range=y_range) if y_range is not None else None
        return rrb.TimeSeriesView(origin=origin, name=name, axis_x=whole, axis_y=axis, plot_legend=no_legend)

    # one row, tall enough for the axes to keep their tick labels (about 200 px of plot), and no
    # tabs, whose titles would not fit at 1280 px
    series = rrb.Horizontal(
        chart("timeseries/depth", "Depth m", depth_range),
        chart("timeseries/plume", "Plume"),
        chart("timeseries/nav", "Nav err"),
        chart("timeseries/distance", "To src"),
        chart("timeseries/battery", "Battery", battery_range),
        column_shares=[1.1, 1.5, 1.0, 1.0, 1.0])
    tree_graph = rrb.GraphView(origin="tree/graph", name="Tree")
    lane_name = "Node lanes" + (f" ({lanes_hidden} idle hidden)" if lanes_hidden else "")
    lanes_view = rrb.StateTimelineView(origin="tree/status", contents=lanes if lanes else "$origin/**",
                                       name=lane_name, time_view=whole)
    guide = rrb.TextDocumentView(origin="guide", name="Guide")
    ran = rrb.StateTimelineView(origin="/", contents=["tree/active_branch", "search/active_plan"],
                                name="What ran when (branch, plan)", time_view=whole)
    enc = rrb.encodings

    def log_view(name: str, contents: list[str]) -> rrb.TextLogView:
        return rrb.TextLogView(origin="decisions", contents=contents, name=name, columns=rrb.TextLogColumns(
            timeline_columns=[enc.TimelineColumn(TIMELINE), enc.TimelineColumn(TICK, visible=False)],
            text_log_columns=[enc.TextLogColumn(enc.TextLogColumnKind.LogLevel),
                              enc.TextLogColumn(enc.TextLogColumnKind.Body),
                              enc.TextLogColumn(enc.TextLogColumnKind.EntityPath, visible=False)]))

    story = rrb.TextDocumentView(origin="story", name="Story")
    decisions = log_view("Decisions", ["$origin/**", "- $origin/gps"])
    everything = log_view("All + GPS", ["$origin/**"])
    layout = rrb.Horizontal(
        rrb.Vertical(rrb.Tabs(plan_view, view3d, map_view, active_tab=0), series, row_shares=[4, 3]),
        rrb.Vertical(rrb.Tabs(tree_graph, lanes_view, guide, active_tab=0), ran,
                     rrb.Tabs(story, decisions, everything, active_tab=0), row_shares=[6, 2, 4]),
        column_shares=[12, 8])
    return rrb.Blueprint(layout, rrb.BlueprintPanel(state="collapsed"), rrb.SelectionPanel(state="collapsed"),
                         rrb.TimePanel(state="collapsed", timeline=TIMELINE, playback_speed=playback_speed,
                                       play_state="paused"))


# ----------------------------------------------------------------------------------------------
class _Node:
    __slots__ = ("depth", "entity", "label", "node", "parent", "path")

    def __init__(self, node: py_trees.behaviour.Behaviour, index: int, path: str, depth: int,
                 parent: str | None) -> None:
        self.node = node
        self.path = path
        # flat and numbered in tree order, so the lanes sort parents before children, top to bottom
        self.entity = f"tree/status/{index:02d}_{slug(short_name(node))}"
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
                 truth_every_s: float = 600.0, feedback_every_s: float = 5.0,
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
        self.truth_every_s = truth_every_s
        self.feedback_every_s = feedback_every_s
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
            except Exception as e:  # noqa: BLE001  (no viewer binary or display: say so, keep flying)
                print(f"nestsearch: cannot spawn the rerun viewer: {e}", file=sys.stderr)
            sinks.append(rr.GrpcSink(f"rerun+http://127.0.0.1:{port}/proxy"))
        if self.connect:
            if not viewer_listening(self.connect):
                print(f"nestsearch: --connect {self.connect}: no rerun viewer is listening there now; the "
                      "recording waits in memory and goes to one that starts before the mission ends",
                      file=sys.stderr)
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
        """[lat, lon] of local points (m); longitudes continuous about the origin's, so a mission
        across the antimeridian is not drawn as lines round the whole globe."""
        xy = np.asarray(xy, float).reshape(-1, 2)
        lat, lon = self.frame.to_geodetic_continuous(xy[:, 0], xy[:, 1])
        return np.column_stack([np.asarray(lat, float), np.asarray(lon, float)])

    @staticmethod
    def _flying(search: Any) -> Any:
        """The plan being flown: the search state's ``last_flown`` while it is unfinished and on the
        stack (a search state whose top is only "flown next"), else the top of the stack."""
        stack = search.stack
        if hasattr(search, "last_flown"):
            p = search.last_flown
            return p if p is not None and not p.done and any(q is p for q in stack) else None
        return stack[-1] if stack else None

    @staticmethod
    def _search(run: Any) -> Any:
        """The search state the recorder reads (``run.search``).
        Everything it reads of it: ``decisions``, ``stack``, ``completed``, ``outcome``, ``bins``,
        ``samples_binned``, ``detections``, ``candidates(n)`` and, where it exists,
        ``last_flown``; see docs/recording.md for the plan attributes."""
        return run.search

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
        self.extent = extent
        max_depth = max(self.params.profile_max_depth, m.safety.max_depth or 0.0, 1.0)
        self.max_depth = max_depth
        self.vex = float(max(1, round(0.1 * extent / max_depth)))
        # one plane below everything flown carries the search state (bins, maxima, candidates,
        # source mark), so things at one place sit at one height whatever the survey depth
        self.z_map = self.z(max_depth) - 0.5 * self.vex
        # the truth is drawn where it is known: the model sensor, the simulator (its vehicle reads
        # the plume whatever sensor it reports: no link counters), or a vent the mission names
        simulated = is_simulated(run.vehicle)
        self.sim = m.sensor == "model" or simulated or m.vent_xy is not None
        self.source = m.true_source() if self.sim else None
        self.plume = None
        if m.sensor == "model" or simulated:
            try:
                self.plume = m.plume()
            except Exception:  # noqa: BLE001  (a recording never stops a flight: no field, no truth drawn)
                self.plume = None
        self.horizon_s = float(m.safety.timeout_s or 3 * 3600.0)
        self.vmax = self._plume_vmax()
        cx, cy = (self.bbox[0] + self.bbox[2]) / 2, (self.bbox[1] + self.bbox[3]) / 2
        # 3D: from the south, high enough to see the whole region, the legend and the callouts
        eye = ((cx + 0.08 * extent, self.bbox[1] - 0.3 * extent, 0.5 * extent), (cx + 0.08 * extent, cy, self.z_map))
        # plan view: straight down, at the height that frames the region (and the callout column)
        top = ((cx + 0.06 * extent, cy, self.z_map + 1.25 * extent), (cx + 0.06 * extent, cy, self.z_map))
        # playback: the whole mission in about a minute (while flying, its expected length is the
        # timeout; the layout sent at the end uses the length it had)
        self.playback_speed = self._speed_for(self.horizon_s)
        self._eyes = (eye, top)
        # axes fitted to the data: in the viewer, fixed ranges drew fewer tick labels
        self.depth_range: tuple[float, float] | None = None
        self.battery_range: tuple[float, float] | None = None
        self._open_sinks(self._blueprint())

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
        self._tree_logged_t = -math.inf
        self._branch: str | None = None
        self._plan_name: str | None = None
        self._plan_key: tuple | None = None
        self._plans: dict[int, tuple[str, Any]] = {}
        self._plan_sig: dict[int, tuple] = {}
        self._plan_flown: dict[int, list[tuple[float, float]]] = {}
        self._was_top: set[int] = set()
        self._sec_logged: dict[int, tuple[int, int]] = {}
        self._completed = 0
        self._bins_t = -math.inf
        self._bins_n = -1
        self._bins_sig: dict[int, tuple[int, int]] = {}
        self._surveyed_n = 0
        self._map_trail_t = 0.0
        self._map_pt_t = 0.0
        self._map_trail: list[tuple[float, float]] = [tuple(m.start)]
        self._gps_fixes: list[tuple[float, float]] = []
        self._truth_t = -math.inf
        self._truth_depth: float | None = None
        self._lane_values: dict[str, list[str]] = {"tree/active_branch": [], "search/active_plan": []}
        self._node_states: list[set[str]] = []
        self._callouts: dict[str, tuple[tuple[float, float], str, tuple[int, int, int, int]]] = {}
        self._story: list[str] = []
        self._max_reading = -math.inf
        self._callouts_live = False
        self._abandoned = False
        self._top_id: int | None = None
        self.counts = {}

        self._time(0.0, 0)
        self._log_static(run, verts)
        self._log_callouts()
        self._log_tree_structure(run.root)
        self._tree(run, 0.0, 0)  # the labelled tree from t = 0, before any status changes
        self._log_plans(run, 0.0, 0)
        self._story_log(0.0, 0)

    @staticmethod
    def _speed_for(duration_s: float) -> float:
        """Playback speed (x real time, a multiple of 10) that plays ``duration_s`` in about 60 s."""
        return float(max(1.0, round(duration_s / 60.0 / 10.0) * 10.0))

    def _blueprint(self, lanes: list[str] | None = None, hidden: int = 0) -> rrb.Blueprint:
        return blueprint(self.vex, self._eyes[0], self._eyes[1], depth_range=self.depth_range,
                         lanes=lanes, lanes_hidden=hidden, playback_speed=self.playback_speed,
                         battery_range=self.battery_range)

    def _plume_vmax(self) -> float:
        """Top of the colour scale: the field's maximum over the region, the profile depths and the
        mission's time span, rounded up; 10 x plume_t without a model."""
        fallback = nice_ceiling(10.0 * self.params.plume_t if self.params.plume_t > 0 else 1.0)
        if self.plume is None:
            return fallback
        try:
            xs = np.linspace(self.bbox[0], self.bbox[2], 41)
            ys = np.linspace(self.bbox[1], self.bbox[3], 41)
            X, Y = np.meshgrid(xs, ys)
            px, py = X.ravel(), Y.ravel()
            best = 0.0
            for t in np.linspace(0.0, self.horizon_s, 7):
                for d in np.linspace(self.params.profile_min_depth, self.params.profile_max_depth, 8):
                    v = np.asarray(self.plume.sample(float(t), px, py, np.full(px.size, d)), float)
                    if np.isfinite(v).any():
                        best = max(best, float(np.nanmax(v)))
            return nice_ceiling(best) if best > 0 else fallback
        except Exception:  # noqa: BLE001  (a field that cannot be sampled: the fallback scale)
            return fallback

    def _log_static(self, run: Any, verts: np.ndarray) -> None:
        m = run.mission
        self._log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        ring = np.vstack([verts, verts[:1]])
        self._log("world/region", rr.LineStrips3D([np.column_stack([ring, np.zeros(len(ring))])],
                                                  colors=[(200, 200, 200, 255)], radii=[_ui_points(1.0)]),
                  static=True)
        self._log("map/region", rr.GeoLineStrings(lat_lon=[self._geo(ring)], colors=[MAP_COLOURS["region"]],
                                                  radii=[_ui_points(2.0)]), static=True)
        same = math.hypot(m.start[0] - m.recovery[0], m.start[1] - m.recovery[1]) < 0.04 * self.extent
        pts = [(m.start, "start/recovery" if same else "start", (255, 255, 255, 255))]
        if not same:
            pts.append((m.recovery, "recovery", (180, 180, 255, 255)))
        for xy, name, col in pts:
            ent = name.split("/")[0]
            self._log(f"world/{ent}", rr.Points3D([[xy[0], xy[1], 0.0]], colors=[col], radii=[_ui_points(5.0)]),
                      static=True)
            self._callout(ent, xy, name, col)
            self._log(f"map/{ent}", rr.GeoPoints(lat_lon=self._geo([xy]), colors=[MAP_COLOURS[ent]],
                                                radii=[_ui_points(6.0)]), static=True)
        if self.source is not None:
            sx, sy = self.source
            self._log("world/source", rr.Points3D([[sx, sy, self.z_map + 0.3 * self.vex]], colors=[(255, 0, 200, 255)],
                                                  radii=[_ui_points(7.0)]), static=True)
            self._log("world/source/column", rr.LineStrips3D([[[sx, sy, 0.0], [sx, sy, self.z_map]]],
                                                             colors=[(255, 0, 200, 255)], radii=[_ui_points(1.0)]),
                      static=True)
            self._callout("source", (sx, sy), "true source (sim)", (255, 0, 200, 255))
            self._log("map/source", rr.GeoPoints(lat_lon=self._geo([self.source]), colors=[MAP_COLOURS["source"]],
                                                 radii=[_ui_points(8.0)]), static=True)
        self._log_legend()
        # vehicle styling (positions arrive in columns)
        self._log("world/vehicle", rr.Points3D.from_fields(radii=[_ui_points(7.0)], colors=[(255, 255, 255, 255)],
                                                           labels=["AUV"]), static=True)
        self._log("world/vehicle/heading", rr.Arrows3D.from_fields(colors=[(255, 255, 255, 255)],
                                                                   radii=[_ui_points(2.0)]), static=True)
        self._log("world/trail", rr.LineStrips3D.from_fields(colors=[(235, 235, 235, 200)], radii=[_ui_points(1.5)]), static=True)
        self._log("world/true_trail", rr.LineStrips3D.from_fields(colors=[(120, 120, 120, 160)], radii=[_ui_points(0.8)]),
                  static=True)
        self._log("world/samples", rr.Points3D.from_fields(radii=[_ui_points(2.5)]), static=True)
        self._log("map/vehicle", rr.GeoPoints.from_fields(colors=[MAP_COLOURS["vehicle"]],
                                                          radii=[_ui_points(7.0)]), static=True)
        minmax = rr.components.AggregationPolicy.MinMax
        styles = {
            "timeseries/depth/measured": ("depth (m, negative down)", (80, 170, 255), minmax),
            "timeseries/depth/desired": ("desired depth (m, negative down)", (120, 120, 120), minmax),
            "timeseries/plume/reading": ("plume reading", (250, 205, 40), minmax),
            "timeseries/plume/plume_t": (f"plume_t = {self.params.plume_t:g}", (230, 40, 30), None),
            "timeseries/battery/remaining_wh": ("battery left (Wh)", (90, 200, 90), None),
            "timeseries/battery/reserve_wh": ("battery reserve (Wh)", (230, 40, 30), None),
            "timeseries/distance/to_source_m": ("true distance to source (m)", (255, 0, 200), minmax),
            "timeseries/nav/error_m": ("navigation error (m)", (170, 170, 170), minmax),
        }
        for path, (name, rgb, agg) in styles.items():
            self._log(path, rr.SeriesLines(names=[name], colors=[rgb], widths=[1.5], aggregation_policy=agg),
                      static=True)
        self._log("timeseries/plume/section_mean", rr.SeriesPoints(names=["section average (dynamic lawnmower)"],
                                                                   colors=[(255, 150, 50)], marker_sizes=[3.0]),
                  static=True)
        self._log("timeseries/nav/gps_jump_m", rr.SeriesPoints(names=["GPS fix: nav jump (m)"],
                                                               colors=[(255, 80, 255)], marker_sizes=[4.0]),
                  static=True)
        self._log("guide", rr.TextDocument(self._guide(run), media_type=rr.MediaType.MARKDOWN), static=True)

    def _log_legend(self, seen: float | None = None) -> None:
        """The colour scale, a column of labelled dots west of the region (from the field's range;
        at the end also the highest reading)."""
        x0, y0 = self.bbox[0] - 0.05 * self.extent, self.bbox[1]
        vals = np.linspace(0, self.vmax, 6)
        ys = y0 + np.linspace(0, 0.45 * (self.bbox[3] - self.bbox[1]), 6)
        labels = [f"{v:.0f}" for v in vals[:-1]] + [f"{vals[-1]:.0f} plume"]
        if seen is not None and math.isfinite(seen):
            labels[-1] += f" (max read {seen:.0f})"
        self._log("world/legend", rr.Points3D(np.column_stack([np.full(6, x0), ys, np.full(6, self.z_map)]),
                                              colors=plume_colours(vals, self.vmax), radii=[_ui_points(6.0)],
                                              labels=labels))

    def _callout(self, key: str, xy: tuple[float, float], text: str, colour: tuple[int, int, int, int]) -> None:
        """Set one callout (a label in the column east of the region, with a leader line to ``xy``)."""
        self._callouts[key] = ((float(xy[0]), float(xy[1])), text, colour)
        if getattr(self, "_callouts_live", False):
            self._log_callouts()

    def _log_callouts(self) -> None:
        self._callouts_live = True
        items = sorted(self._callouts.values(), key=lambda c: c[0][1])
        if not items:
            return
        # rerun centres a label on its point: put each point half its label's width (about
        # 0.0093 x extent per character in the plan view) east of the column's left edge
        xl = self.bbox[2] + 0.03 * self.extent
        gap = 0.06 * self.extent
        ys = spread_labels([(xl, xy[1]) for xy, _, _ in items], gap)
        anchors = [(xl + 0.0093 * self.extent * len(t), y) for (_, y), (_, t, _) in zip(ys, items)]
        z = self.z_map + 0.5 * self.vex
        self._log("world/callouts", rr.Points3D([[a[0], a[1], z] for a in anchors],
                                                colors=[c for _, _, c in items], radii=[_ui_points(2.0)],
                                                labels=[t for _, t, _ in items], show_labels=True))
        self._log("world/callouts/leaders", rr.LineStrips3D(
            [[[xy[0], xy[1], z], [a[0], a[1], z]] for (xy, _, _), a in zip(items, anchors)],
            colors=[c[:3] + (110,) for _, _, c in items], radii=[_ui_points(0.7)]))

    def _guide(self, run: Any) -> str:
        p = self.params
        return f"""# {run.mission.name}: how to read this recording

**Play** (space) runs the mission in about a minute (the speed beside the time bar); drag the time bar to
scrub (timeline `sim_time`, the vehicle's clock). Every view follows the time cursor.

* **Plan view** (tabs: *3D*, *Map*): from above, north up, like the paper's Figs. 9-10. The
  vehicle (white, with heading arrow), the path flown (white line), every plume reading as a dot
  coloured by strength (blue 0 -> red {self.vmax:.0f}; scale west of the region), the operating
  region (grey). Survey bins lie on one plane below the deepest profile, coloured by their mean:
  `bins/level0` ({p.spacing0:g} m), `level1` ({p.spacing0 / 3:.3g} m), ... Green wire square: the
  maximum chosen for refinement; yellow dots: the local maxima found. Plans: **bright** while
  flown, **faint** while pending, **muted** once done (drawn as flown); plans never flown vanish
  when the search ends. Spiral light blue; dynamic lawnmowers orange, with their sections
  labelled by average (green when >= plume_t {p.plume_t:g}, the paper's Fig. 4) and the quadrant
  edges; nested lawnmowers red with their 9 x 9 block (Fig. 5). The labels east of the region
  point (thin lines) at the true source (magenta, simulation only), the best candidate, the bin
  chosen, the detection and the start. Magenta at the surface: GPS fixes and the navigation jump
  each caused. The true plume field (`plume_truth`, every 10 min) is hidden: expand the left
  panel and click its eye to see it at the cursor's time.
* **Tree**: every node, coloured by its status after this tick: orange RUNNING, green SUCCESS,
  red FAILURE, grey idle (not ticked), with the node's feedback message. Guards are checked top
  first; the first guard whose condition holds preempts the search. *Node lanes*: each node's
  status over time, in tree order (nodes that never changed are left out).
* **What ran when**: the branch of the tree that ran (e.g. `GpsFix / SurfaceForFix`) and the search
  plan being flown, one fixed colour per kind.
* **Story**: the decisions up to the cursor, with their reasons, wrapped. **Decisions**: the same
  as a log with the guards and the link (click a row to jump there); **All + GPS** adds every
  GPS surfacing and fix.
* **Time series**: depth (drawn negative, surface at the top), plume reading with plume_t and
  every section average, battery with the reserve, the true distance to the source, and the
  navigation error with the jump at each GPS fix (simulation only). Peaks are kept (min/max).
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
            me = _Node(n, len(nodes), path, depth, parent.path if parent else None)
            nodes.append(me)
            for c in n.children:
                walk(c, me, depth + 1)

        walk(root, None, 0)
        self._nodes = nodes
        self._node_states = [set() for _ in nodes]
        self._node_ids = [n.path for n in nodes]
        self._node_pos = self._tree_layout(nodes)
        values = ["RUNNING", "SUCCESS", "FAILURE", "idle"]
        colours = [STATUS_COLOURS[S.RUNNING], STATUS_COLOURS[S.SUCCESS], STATUS_COLOURS[S.FAILURE],
                   STATUS_COLOURS[S.INVALID]]
        for n in nodes:
            self._log(n.entity, rr.StateConfiguration(values=values, colors=colours), static=True)

    @staticmethod
    def _tree_layout(nodes: list[_Node], indent: float = 22.0, dy: float = 26.0,
                     col_w: float = 400.0) -> list[tuple[float, float]]:
        """Indented rows (like ``nestsearch tree show``; the indent shows the structure, so no
        edges cross the labels), in two columns when the tree is long; a column breaks only between
        subtrees near the top, so each guard stays in one piece."""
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

        search, status = self._search(run), run.status
        if len(search.decisions) > self._n_decisions:
            self._new_decisions(run, tick)
        if len(status.events) > self._n_events:
            self._new_events(run, tick)
        self._tree(run, t, tick)
        self._log_plans(run, t, tick, (x, y))
        if (t - self._bins_t >= self.bins_every_s and search.samples_binned != self._bins_n):
            self._log_bins(run, t, tick)
        if self.plume is not None and t - self._truth_t >= self.truth_every_s:
            self._plume_truth(t, tick)
        if len(c["t"]) >= self.flush_every:
            self._flush()

    def _gps_fix(self, t: float, tick: int, before: tuple[float, float], after: tuple[float, float]) -> None:
        self._time(t, tick)
        jump = math.hypot(after[0] - before[0], after[1] - before[1])
        self._log("world/gps/fixes", rr.Points3D([[after[0], after[1], 0.0]], colors=[(255, 80, 255, 255)],
                                                 radii=[_ui_points(4.0)]))
        self._log("world/gps/jumps", rr.LineStrips3D([[[before[0], before[1], 0.0], [after[0], after[1], 0.0]]],
                                                     colors=[(255, 80, 255, 255)], radii=[_ui_points(1.5)]))
        self._log("timeseries/nav/gps_jump_m", rr.Scalars(jump))
        self._gps_fixes.append(after)
        self._log("map/gps_fixes", rr.GeoPoints(lat_lon=self._geo(self._gps_fixes), colors=[MAP_COLOURS["gps"]],
                                                radii=[_ui_points(4.0)]))

    # decisions ------------------------------------------------------------------------------
    def _new_decisions(self, run: Any, tick: int) -> None:
        search = self._search(run)
        new = search.decisions[self._n_decisions:]
        self._n_decisions = len(search.decisions)
        for dec in new:
            self._time(dec.t, tick)
            level = "WARN" if dec.kind in ("exhausted", "detection_ignored") else "INFO"
            self._log("decisions/search", rr.TextLog(f"[{dec.kind}] {dec.text}", level=level))
            self._story.append(f"**{dec.t:.0f} s** · search · `{dec.kind}` {dec.text}")
            if dec.kind == "detection":
                self._detection(run, dec)
            elif dec.kind == "refine":
                self._maxima(run, dec)
            elif dec.kind in ("localized", "exhausted"):
                self._candidates(run)
            if dec.kind in ("refine", "survey_end", "localized", "line_end"):
                self._log_bins(run, dec.t, tick)
            self._story_log(dec.t, tick)

    def _new_events(self, run: Any, tick: int) -> None:
        events = run.status.events
        new = events[self._n_events:]
        self._n_events = len(events)
        for ev in new:
            self._time(ev.t, tick)
            where, level = EVENT_ROUTE.get(ev.kind, ("safety", "WARN"))
            self._log(f"decisions/{where}", rr.TextLog(f"[{ev.kind}] {ev.detail}", level=level))
            if where != "gps" or level != "DEBUG":
                self._story.append(f"**{ev.t:.0f} s** · {where} · `{ev.kind}` {ev.detail}")
                self._story_log(ev.t, tick)

    def _story_log(self, t: float, tick: int, outcome: str | None = None) -> None:
        """The decisions so far as markdown, newest first (what the *Story* tab shows at the cursor)."""
        self._time(t, tick)
        head = f"**Outcome: {outcome}**\n\n" if outcome else ""
        body = "\n".join(f"* {s}" for s in reversed(self._story)) or "_no decision yet_"
        gps = sum(1 for k in self.counts if k == "decisions/gps")
        tail = ("\n\n_GPS surfacings and fixes: tab All + GPS._" if gps or self._gps_fixes else "")
        self._log("story", rr.TextDocument(head + body + tail, media_type=rr.MediaType.MARKDOWN))

    def _detection(self, run: Any, dec: Any) -> None:
        search = self._search(run)
        det = search.detections[-1] if search.detections else None
        if det is None:
            return
        self._log("world/detections", rr.Points3D(
            [[det["x"], det["y"], self.z(det["depth"])]], colors=[(255, 255, 0, 255)], radii=[_ui_points(6.0)]))
        self._callout("detection", (det["x"], det["y"]), f"detected {dec.t:.0f} s", (255, 255, 0, 255))
        self._truth_depth = float(det.get("survey_depth", det["depth"]))
        if self.plume is not None:
            self._plume_truth(dec.t, None)

    def _plume_truth(self, t: float, tick: int | None) -> None:
        """The true field at survey depth (or mid-column before it is fixed) at time ``t``, on the
        map plane: truth at the cursor's time, to within ``truth_every_s``."""
        assert self.plume is not None  # both callers check
        self._truth_t = t
        depth = self._truth_depth if self._truth_depth is not None else \
            0.5 * (self.params.profile_min_depth + self.params.profile_max_depth)
        n = 61
        xs = np.linspace(self.bbox[0], self.bbox[2], n)
        ys = np.linspace(self.bbox[1], self.bbox[3], n)
        X, Y = np.meshgrid(xs, ys)
        try:
            v = np.asarray(self.plume.sample(t, X.ravel(), Y.ravel(), np.full(X.size, depth)), float)
        except Exception:  # noqa: BLE001  (a field that cannot be sampled here: no truth drawn)
            return
        keep = np.isfinite(v) & (v >= 0.03 * self.vmax)
        if tick is not None:
            self._time(t, tick)
        step = (self.bbox[2] - self.bbox[0]) / (n - 1)
        self._log("world/plume_truth", rr.Points3D(
            np.column_stack([X.ravel()[keep], Y.ravel()[keep], np.full(int(keep.sum()), self.z_map - 0.2 * self.vex)]),
            colors=plume_colours(v[keep], self.vmax), radii=[step * 0.42]))

    def _maxima(self, run: Any, dec: Any) -> None:
        bins = self._search(run).bins
        key = tuple(dec.data.get("key") or ())
        level = key[0] if key else 0
        found = bins.local_maxima(level, self.params.require_closed_contour)
        z = self.z_map + 0.2 * self.vex
        if found:
            cen = np.array([bins.centre(k) for k in found])
            self._log("world/bins/maxima", rr.Points3D(
                np.column_stack([cen, np.full(len(found), z)]), colors=[(255, 230, 0, 255)], radii=[_ui_points(5.0)],
                # the three strongest labelled (a crowd of labels would hide the bins)
                labels=[f"max {bins.stats[k].max:.1f}" if i < 3 else "" for i, k in enumerate(found)],
                show_labels=True))
        if key:
            s = bins.spacing(level)
            cx, cy = bins.centre(key)
            text = f"chosen: {bin_label(key, s)}, max {bins.stats[key].max:.2f}"
            short = f"chosen {bin_label(key, s)}, max {bins.stats[key].max:.1f}"
            self._log("world/bins/chosen", rr.Boxes3D(
                centers=[[cx, cy, z]], half_sizes=[[s / 2, s / 2, 0.1 * self.vex]], colors=[(0, 255, 90, 255)],
                radii=[_ui_points(2.5)], fill_mode=rr.components.FillMode.MajorWireframe,
                labels=[text], show_labels=False))
            self._callout("chosen", (cx, cy), short, (0, 255, 90, 255))

    def _candidates(self, run: Any) -> None:
        cands = self._search(run).candidates(5)
        if not cands:
            return
        z = self.z_map + 0.4 * self.vex
        xy = np.array([[c["x"], c["y"]] for c in cands])
        labels = [f"#{i + 1}: value {c['value']:.2f}" for i, c in enumerate(cands)]
        self._log("world/candidates", rr.Points3D(np.column_stack([xy, np.full(len(xy), z)]),
                                                  colors=[(255, 255, 255, 255)] + [(200, 200, 200, 255)] * (len(xy) - 1),
                                                  radii=[_ui_points(7.0)] + [_ui_points(4.0)] * (len(xy) - 1),
                                                  labels=labels, show_labels=False))
        best = cands[0]
        self._callout("candidate", (best["x"], best["y"]), f"best: value {best['value']:.2f}",
                      (255, 255, 255, 255))
        self._log("map/candidates", rr.GeoPoints(lat_lon=self._geo(xy), colors=[MAP_COLOURS["candidates"]],
                                                 radii=[_ui_points(6.0)] + [_ui_points(4.0)] * (len(xy) - 1)))

    # tree -----------------------------------------------------------------------------------
    def _tree(self, run: Any, t: float, tick: int, force: bool = False) -> None:
        statuses = tuple(n.node.status for n in self._nodes)
        prev = self._tree_sig
        # when only a feedback message changed: at most every feedback_every_s of simulation time
        if prev is not None and statuses == prev[0] and t - self._tree_logged_t < self.feedback_every_s \
                and not force:
            return
        feedback = tuple(str(getattr(n.node, "feedback_message", "") or "") for n in self._nodes)
        if prev is not None and statuses == prev[0] and feedback == prev[1]:
            return
        self._tree_sig = (statuses, feedback)
        self._tree_logged_t = t
        self._time(t, tick)
        labels = [node_label(n.label, f) for n, f in zip(self._nodes, feedback)]
        self._log("tree/graph", rr.GraphNodes(self._node_ids, positions=self._node_pos, labels=labels,
                                              colors=[STATUS_COLOURS[s] for s in statuses], show_labels=True,
                                              radii=[7.0]))
        for i, n in enumerate(self._nodes):
            if prev is None or prev[0][i] != statuses[i]:
                if t > 0:  # the lane's states once the mission runs (all start idle at t = 0)
                    self._node_states[i].add(STATUS_TEXT[statuses[i]])
                self._log(n.entity, rr.StateChange(state=STATUS_TEXT[statuses[i]]))
        branch = self._active_branch(run.root)
        if branch != self._branch:
            self._branch = branch
            self._lane("tree/active_branch", branch)

    def _lane(self, entity: str, value: str) -> None:
        """One "what ran when" change, its value's fixed colour declared first."""
        values = self._lane_values[entity]
        if value not in values:
            values.append(value)
            self._log(entity, rr.StateConfiguration(values=values, colors=[lane_colour(v) for v in values]),
                      static=True)
        self._log(entity, rr.StateChange(state=value))

    @staticmethod
    def _active_branch(root: py_trees.behaviour.Behaviour) -> str:
        """The leaf that ran, short enough for a lane: ``GpsFix: SurfaceForFix`` under a guard
        (a Sequence), just ``FlyNestedLawnmower`` under a choice (a Selector)."""
        path: list[py_trees.behaviour.Behaviour] = []
        n: py_trees.behaviour.Behaviour | None = root
        while n is not None:
            path.append(n)
            if not n.children:
                break
            running = [c for c in n.children if c.status == S.RUNNING]
            if running:
                n = running[0]
                continue
            done = [c for c in n.children if c.status == S.SUCCESS]
            n = done[-1] if done else None
        if not path:
            return "none"
        if len(path) >= 2 and not isinstance(path[-2], py_trees.composites.Selector):
            return f"{short_name(path[-2])}: {short_name(path[-1])}"
        return short_name(path[-1])

    # plans ----------------------------------------------------------------------------------
    @staticmethod
    def plan_title(plan: Any, bins: Any = None) -> str:
        """How a person reads a plan's name: ``spiral``, ``DL(90,180)``, ``nested 16.7 m over bin
        1/16/16 (50.0 m)`` (the bin in :func:`bin_label`'s notation)."""
        if plan.kind == "nested_lawnmower" and getattr(plan, "maximum", None) is not None:
            key = tuple(plan.maximum)
            parent = bins.spacing(key[0]) if bins is not None else plan.spacing * 3
            return f"nested {plan.spacing:.3g} m over {bin_label(key, parent)}"
        return str(plan.name)

    @staticmethod
    def _short(plan: Any) -> str:
        """The entity name of a plan: by kind and what it covers, not by push order."""
        if plan.kind == "nested_lawnmower" and getattr(plan, "maximum", None) is not None:
            return f"nested_{bin_slug(tuple(plan.maximum))}"
        return slug(str(plan.name))

    def _log_plans(self, run: Any, t: float, tick: int, at: tuple[float, float] | None = None) -> None:
        search = self._search(run)
        top = self._flying(search)
        key = (bool(search.outcome), id(top))
        if key != self._plan_key:
            self._plan_key = key
            name = "search finished" if search.outcome else (
                self.plan_title(top, search.bins) if top is not None else "none")
        else:
            assert self._plan_name is not None  # set on the first call, when the key first changed
            name = self._plan_name
        if name != self._plan_name:
            self._plan_name = name
            self._time(t, tick)
            self._lane("search/active_plan", name)
        for plan in search.stack:
            if id(plan) not in self._plans:
                self._plans[id(plan)] = (f"world/plans/{self._short(plan)}", plan)
                self._plan_flown[id(plan)] = []
                self._time(t, tick)
                self._plan_static(plan, active=plan is top)
        if top is not None and not search.outcome:
            if id(top) != self._top_id:
                self._time(t, tick)
                prev = self._plans.get(self._top_id) if self._top_id is not None else None
                if prev is not None and any(p is prev[1] for p in search.stack):
                    self._plan_done(prev[1])  # interrupted by a plan pushed on top: muted as flown so far
                self._top_id = id(top)
                self._was_top.add(id(top))
                self._plan_static(top, active=True)  # a pending or paused plan (re)starts: bright
            flown = self._plan_flown[id(top)]
            if at is not None and (not flown or math.hypot(at[0] - flown[-1][0], at[1] - flown[-1][1]) >= 10.0):
                flown.append(at)
            self._plan_progress(top, t, tick)
        if len(search.completed) > self._completed:
            for plan in search.completed[self._completed:]:
                if id(plan) in self._plans:
                    self._time(t, tick)
                    self._plan_progress(plan, t, tick, force=True)
                    self._plan_done(plan)
            self._completed = len(search.completed)
        if search.outcome and not self._abandoned:
            self._abandoned = True
            self._time(t, tick)
            for pid, (base, _plan) in self._plans.items():
                if pid not in self._was_top:  # pushed, never flown: leave no trace of it
                    self._log(base, rr.Clear(recursive=True))

    def _plan_static(self, plan: Any, active: bool) -> None:
        base = self._plans[id(plan)][0]
        col = PLAN_COLOURS.get(plan.kind, (200, 200, 200, 255))
        faint = col[:3] + (70,)
        self._plan_path(plan, col if active else faint, 1.5 if active and plan.kind != "spiral" else 0.8)
        z = self.z(getattr(plan, "depth", 0.0) or 0.0)
        if plan.kind == "dynamic_lawnmower":
            strips = []
            for u in (plan.u_al, plan.u_ac):
                cx, cy = plan.corner
                end = self._clip((cx, cy), (cx + u[0] * self.extent, cy + u[1] * self.extent))
                if end is not None:
                    strips.append([[cx, cy, z], [end[1][0], end[1][1], z]])
            if strips:
                self._log(f"{base}/boundary", rr.LineStrips3D(
                    strips, colors=[(255, 255, 255, 230) if active else (255, 255, 255, 50)],
                    radii=[_ui_points(1.5 if active else 0.6)]))
        elif plan.kind == "nested_lawnmower":
            x0, y0 = plan.block_sw
            s = plan.block_side
            sq = [[x0, y0, z], [x0 + s, y0, z], [x0 + s, y0 + s, z], [x0, y0 + s, z], [x0, y0, z]]
            self._log(f"{base}/block", rr.LineStrips3D([sq], colors=[col if active else faint],
                                                       radii=[_ui_points(1.5 if active else 0.6)]))

    def _clip(self, a: tuple[float, float], b: tuple[float, float]) -> tuple[tuple[float, float], tuple[float, float]] | None:
        """The part of segment a-b inside the region's bounding box (Liang-Barsky), or None."""
        (x0, y0), (x1, y1) = a, b
        dx, dy = x1 - x0, y1 - y0
        lo, hi = 0.0, 1.0
        for p, q in ((-dx, x0 - self.bbox[0]), (dx, self.bbox[2] - x0), (-dy, y0 - self.bbox[1]), (dy, self.bbox[3] - y0)):
            if p == 0:
                if q < 0:
                    return None
                continue
            r = q / p
            if p < 0:
                lo = max(lo, r)
            else:
                hi = min(hi, r)
        if lo > hi:
            return None
        return (x0 + lo * dx, y0 + lo * dy), (x0 + hi * dx, y0 + hi * dy)

    def _strips(self, pts: list[tuple[float, float]], z: float) -> list[np.ndarray]:
        """A planned path as strips inside the region: cut at the region's edge and where a step is
        much longer than the path's usual step (a clipped spiral's chords)."""
        xy = np.asarray(pts, float)
        if len(xy) < 2:
            return []
        steps = np.hypot(*np.diff(xy, axis=0).T)
        typical = float(np.median(steps)) if len(steps) else 0.0
        out: list[list[tuple[float, float]]] = [[]]
        for i in range(len(xy) - 1):
            seg = self._clip(tuple(xy[i]), tuple(xy[i + 1]))
            long_chord = len(steps) > 8 and steps[i] > 3.0 * typical
            if seg is None or long_chord:
                out.append([])
                continue
            a, b = seg
            if out[-1] and math.hypot(out[-1][-1][0] - a[0], out[-1][-1][1] - a[1]) > 1e-6:
                out.append([])
            if not out[-1]:
                out[-1].append(a)
            out[-1].append(b)
        return [np.column_stack([np.asarray(s), np.full(len(s), z)]) for s in out if len(s) >= 2]

    def _plan_path(self, plan: Any, col: tuple[int, ...], width: float, pts: list | None = None) -> None:
        base = self._plans[id(plan)][0]
        z = self.z(getattr(plan, "depth", 0.0) if plan.kind != "spiral" else 0.0)
        strips = self._strips(plan.planned_path() if pts is None else pts, z)
        if not strips:
            return
        self._log(f"{base}/path", rr.LineStrips3D(strips, colors=[col], radii=[_ui_points(width)]))
        if col[3] == 255 and pts is None:
            self._log("map/planned", rr.GeoLineStrings(lat_lon=[self._geo(s[:, :2]) for s in strips],
                                                       colors=[MAP_COLOURS["planned"]], radii=[_ui_points(2.0)]))

    def _plan_done(self, plan: Any) -> None:
        """A plan left the stack: draw what was flown of it, muted, and mute its boundary/block."""
        base = self._plans[id(plan)][0]
        col = PLAN_COLOURS.get(plan.kind, (200, 200, 200, 255))
        muted = tuple(int(0.45 * a + 0.55 * b) for a, b in zip(col[:3], (18, 28, 48))) + (255,)
        flown = self._plan_flown.get(id(plan)) or []
        if id(plan) not in self._was_top:
            self._log(base, rr.Clear(recursive=True))
            return
        if plan.kind == "spiral":
            self._plan_path(plan, muted, 0.8, pts=flown)
        else:
            self._plan_path(plan, muted, 0.8)
        if plan.kind == "dynamic_lawnmower":
            self._log(f"{base}/boundary", rr.LineStrips3D.from_fields(colors=[(255, 255, 255, 60)],
                                                                      radii=[_ui_points(0.6)]))
        elif plan.kind == "nested_lawnmower":
            self._log(f"{base}/block", rr.LineStrips3D.from_fields(colors=[muted], radii=[_ui_points(1.0)]))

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
        self._section_means(plan, t)
        if (old is None or old[0] != sig[0]) and not plan.done:
            self._plan_path(plan, PLAN_COLOURS["dynamic_lawnmower"], 1.5)
        centres, labels, colours = [], [], []
        sp = plan.spacing
        lines = list(zip(plan.lines_flown, plan.section_means_history))
        if plan.phase == "line" and not plan.done and len(plan.sections) > 1:
            u = (plan.u_al[0] * plan.direction, plan.u_al[1] * plan.direction)
            end = (plan.origin[0] + u[0], plan.origin[1] + u[1])
            lines.append(((plan.origin, end), [s.mean for s in plan.sections[:-1] if s.count]))
        z = self.z_map + 0.1 * self.vex
        for (a, b), means in lines:
            L = math.hypot(b[0] - a[0], b[1] - a[1])
            if L <= 0:
                continue
            u = ((b[0] - a[0]) / L, (b[1] - a[1]) / L)
            for k, mean in enumerate(means):
                centres.append([a[0] + u[0] * (k + 0.5) * sp, a[1] + u[1] * (k + 0.5) * sp, z])
                labels.append(f"{mean:.1f}")
                colours.append((30, 150, 60, 255) if mean >= plan.plume_t else (95, 95, 105, 255))
        if centres:
            self._log(f"{base}/sections", rr.Boxes3D(
                centers=centres, half_sizes=[[sp / 2 * 0.97, sp / 2 * 0.97, 0.2]] * len(centres), colors=colours,
                labels=labels, radii=[_ui_points(1.0)], fill_mode=rr.components.FillMode.MajorWireframe))

    def _section_means(self, plan: Any, t: float) -> None:
        """Every section average on the plume chart, at the time the section ended."""
        lines_done, in_line = self._sec_logged.get(id(plan), (0, 0))
        new: list[float] = []
        hist = plan.section_means_history
        while lines_done < len(hist):  # lines that ended since: their remaining sections
            new += hist[lines_done][in_line:]
            lines_done, in_line = lines_done + 1, 0
        if not plan.done:
            current = [s.mean for s in plan.sections[:-1] if s.count]
            new += current[in_line:]
            in_line = max(in_line, len(current))
        self._sec_logged[id(plan)] = (lines_done, in_line)
        for v in new:
            if not math.isnan(v):
                self._log("timeseries/plume/section_mean", rr.Scalars(float(v)))

    # bins -----------------------------------------------------------------------------------
    def _log_bins(self, run: Any, t: float, tick: int) -> None:
        search = self._search(run)
        bins = search.bins
        self._bins_t = t
        self._bins_n = search.samples_binned
        self._time(t, tick)
        by_level: dict[int, list] = {}
        for key, st in bins.stats.items():
            if st.count and bins.exists(key):
                by_level.setdefault(key[0], []).append((key, st))
        for level in sorted(by_level):
            items = by_level[level]
            sig = (len(items), sum(st.count for _, st in items))
            if self._bins_sig.get(level) == sig:  # no new sample at this level: nothing to redraw
                continue
            self._bins_sig[level] = sig
            s = bins.spacing(level)
            z = self.z_map + level * 0.02 * self.vex  # finer levels a hair above, so they show on top
            cen = np.array([(*bins.centre(k), z) for k, _ in items])
            means = np.array([st.mean for _, st in items])
            self._log(f"world/bins/level{level}", rr.Boxes3D(
                centers=cen, half_sizes=np.tile([s / 2 * 0.94, s / 2 * 0.94, 0.01 * self.vex], (len(items), 1)),
                colors=plume_colours(means, self.vmax), fill_mode=rr.components.FillMode.Solid,
                labels=[f"mean {m:.2f}" for m in means], show_labels=False))
        if bins.surveyed and len(bins.surveyed) != self._surveyed_n:
            self._surveyed_n = len(bins.surveyed)
            keys = sorted(bins.surveyed)
            cen = np.array([(*bins.centre(k), self.z_map + k[0] * 0.02 * self.vex + 0.05 * self.vex) for k in keys])
            hs = np.array([[bins.spacing(k[0]) / 2 * 0.94] * 2 + [0.01 * self.vex] for k in keys])
            self._log("world/bins/surveyed", rr.Boxes3D(centers=cen, half_sizes=hs, colors=[(255, 255, 255, 90)],
                                                        radii=[_ui_points(0.5)], fill_mode=rr.components.FillMode.MajorWireframe))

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
            self._max_reading = max(self._max_reading, float(reading[ok].max()))
            sidx = [rr.TimeColumn(TIMELINE, duration=t[ok]), rr.TimeColumn(TICK, sequence=tick[ok])]
            send("world/samples", sidx, rr.Points3D.columns(positions=pos[ok],
                                                            colors=plume_colours(reading[ok], self.vmax)))
            send("timeseries/plume/reading", sidx, rr.Scalars.columns(scalars=reading[ok]))
        ends = [0, n - 1] if n > 1 else [0]
        eidx = [rr.TimeColumn(TIMELINE, duration=t[ends]), rr.TimeColumn(TICK, sequence=tick[ends])]
        send("timeseries/plume/plume_t", eidx, rr.Scalars.columns(scalars=np.full(len(ends), self.params.plume_t)))
        send("timeseries/battery/reserve_wh", eidx,
             rr.Scalars.columns(scalars=np.full(len(ends), float(self.run.status.reserve_wh))))
        # depth drawn negative, so the surface is at the top of the chart
        send("timeseries/depth/measured", idx, rr.Scalars.columns(scalars=-np.asarray(c["depth"], float)))
        send("timeseries/depth/desired", idx, rr.Scalars.columns(scalars=-np.asarray(c["desired"], float)))
        for key, path in (("battery", "timeseries/battery/remaining_wh"), ("dist", "timeseries/distance/to_source_m"),
                          ("nav_err", "timeseries/nav/error_m")):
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
                                                         colors=[MAP_COLOURS["trail"]],
                                                         radii=[_ui_points(2.0)]))
        for vals in c.values():
            vals.clear()

    def _send(self, path: str, idx: list, columns: Any) -> None:
        self.rec.send_columns(path, indexes=idx, columns=columns)
        self.counts[path] = self.counts.get(path, 0) + 1

    def on_end(self, run: Any, summary: dict) -> None:
        t = run.last_state.time_s if run.last_state is not None else 0.0
        search = self._search(run)
        # anything that arrived after the last tick (the abort note, the final decisions)
        if len(search.decisions) > self._n_decisions:
            self._new_decisions(run, run.ticks)
        if len(run.status.events) > self._n_events:
            self._new_events(run, run.ticks)
        self._flush()
        self._log_plans(run, t, run.ticks)
        self._log_bins(run, t, run.ticks)
        self._candidates(run)
        self._tree(run, t, run.ticks, force=True)  # the tree as it ended, with its last messages
        self._time(t, run.ticks)
        self._log_legend(seen=self._max_reading)
        outcome = summary.get("outcome", "?")
        err = summary.get("error_m")
        text = (f"[mission_end] {outcome}" + (f", error {err:.1f} m" if err is not None else "")
                + f" after {t:.0f} s, {summary.get('distance_m', 0) / 1000:.2f} km")
        cands = summary.get("candidates") or []
        if cands:
            c0 = cands[0]
            text += f"; best candidate ({c0['x']:.0f}, {c0['y']:.0f}) value {c0['value']:.2f}"
        self.summary_text = text
        self._log("decisions/mission", rr.TextLog(text, level="INFO"))
        self._story.append(f"**{t:.0f} s** · mission · {text}")
        self._story_log(t, run.ticks, outcome=text.removeprefix("[mission_end] "))
        # the final layout: playback for the mission's real length; node lanes for the nodes whose
        # status changed, in tree order
        self.playback_speed = self._speed_for(t)
        changing = [n.entity for n, seen in zip(self._nodes, self._node_states) if len(seen) > 1]
        if not changing or len(changing) == len(self._nodes):
            changing = []
        self.rec.send_blueprint(self._blueprint(changing or None, len(self._nodes) - len(changing) if changing else 0),
                                make_active=True, make_default=True)
        # a viewer still not there: no use waiting half a minute for it
        wait_s = 2.0 if self.connect and not viewer_listening(self.connect) else 30.0
        try:
            self.rec.flush(timeout_sec=wait_s)
        except RuntimeError as e:  # a viewer that never came or went away: the flight is still the user's
            where = f" at {self.connect}" if self.connect else ""
            print(f"nestsearch: the recording did not reach the rerun viewer{where} ({e}); the summary "
                  "and the other outputs are complete" + ("" if self.rrd else "; add --rrd FILE to keep a recording"),
                  file=sys.stderr)
        if self._server is None:
            self.rec.disconnect()
