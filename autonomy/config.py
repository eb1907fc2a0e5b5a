"""Mission files (TOML): load, check every key, and build the :class:`Mission` the loop flies.

Every key is documented in docs/mission-file.md. Unknown keys are errors (a typo must not be
silently ignored), and every error names the file, the key and what was expected.
"""

from __future__ import annotations

import datetime
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NoReturn, cast

from autonomy.errors import UserError, did_you_mean, read_toml
from autonomy.geo import LocalFrame
from autonomy.search.geometry import Point, Region, segments_touch
from autonomy.search.params import ParamError, SearchParams

PACKAGE_TREES = Path(__file__).resolve().parent.parent / "trees"
DEFAULT_MISSION = PACKAGE_TREES / "chesapeake_2019.toml"
DEFAULT_TREE = PACKAGE_TREES / "nested_search.xml"


@dataclass(frozen=True)
class SafetyConfig:
    """Safety limits: times in s, depths in m, energies in Wh."""

    timeout_s: float = 12600.0
    gps_period_s: float = 600.0
    gps_max_surface_s: float = 300.0
    max_depth: float = 0.0          # 0 disables
    min_altitude: float = 0.0       # 0 disables
    battery_reserve_wh: float = 0.0  # margin kept when deciding to go home
    link_stale_s: float = 10.0
    region_margin_m: float = 10.0
    region_trigger_exit_s: float = 0.5
    region_trigger_entry_s: float = 1.0
    return_speed: float = 1.3
    max_mission_s: float = 0.0      # hard stop (abort), 0: timeout + 1 h


@dataclass(frozen=True)
class SimConfig:
    """The simulated vehicle: currents m/s, navigation drift, sensor noise, Iver2 overrides."""

    current: tuple[float, float] = (0.0, 0.0)
    drift_fraction: float = 0.0
    random_walk_m_per_sqrt_s: float = 0.0
    fix_delay_s: tuple[float, float] = (5.0, 20.0)
    sensor_noise: float = 0.0
    start_heading_deg: float = 0.0
    iver2: dict = field(default_factory=dict)


@dataclass
class Mission:
    """A loaded, checked mission: geometry in the local frame (m), SI units throughout."""

    path: Path
    name: str
    frame: LocalFrame
    start: Point
    recovery: Point
    region: Region | None
    tick_s: float
    seed: int
    search: SearchParams
    safety: SafetyConfig
    sim: SimConfig
    plume_section: dict
    tree: Path
    sensor: str = "model"
    faults: list[dict] = field(default_factory=list)
    vent_xy: Point | None = None
    start_time: str = "2000-01-01T00:00:00Z"
    _plume: Any = None

    @property
    def base_dir(self) -> Path:
        return self.path.parent

    def plume(self) -> Any:
        """The mission's plume field, once the shell has attached it (``sim.worlds.attach_world``).

        The mission loader only checks the ``[plume]`` table's shape; building the simulator's
        world (reading FVCOM files, generating a synthetic one) is the simulation side's job.
        """
        if self._plume is None:
            raise RuntimeError(f"{self.path}: the plume world is not built yet; "
                               "call sim.worlds.attach_world(mission) first")
        return None if self._plume is NO_PLUME else self._plume

    @property
    def plume_attached(self) -> bool:
        """True once the plume world is built (``sim.worlds.attach_world``)."""
        return self._plume is not None

    def attach_plume(self, plume: Any) -> None:
        """Attach the built plume world (None: a mission with ``[plume] kind = "none"``)."""
        self._plume = NO_PLUME if plume is None else plume

    def true_source_3d(self) -> tuple[float, float, float] | None:
        """(x, y, depth) of the true source: depth where the plume is strongest above it at t=0."""
        xy = self.true_source()
        if xy is None:
            return None
        import numpy as np

        depths = np.linspace(self.search.profile_min_depth, self.search.profile_max_depth, 41)
        vals = np.asarray(self.plume().sample(0.0, xy[0], xy[1], depths), dtype=float)
        if not np.isfinite(vals).any():
            return (xy[0], xy[1], float("nan"))
        return (xy[0], xy[1], float(depths[int(np.nanargmax(vals))]))

    def true_sources(self) -> list[Point]:
        """Every true source when the world has several (two-source worlds); else the one."""
        if self.vent_xy is not None:  # known without the plume (a real vehicle's mission)
            return [self.vent_xy]
        many = getattr(self.plume(), "sources_xy", None)
        if many:
            return [(float(x), float(y)) for x, y in many]
        one = self.true_source()
        return [] if one is None else [one]

    def true_source(self) -> Point | None:
        """The true source (m) when known: the mission's ``vent`` or the plume's own."""
        if self.vent_xy is not None:
            return self.vent_xy
        src = getattr(self.plume(), "source_xy", None)
        return None if src is None else (float(src[0]), float(src[1]))


#: marks "built, and there is no plume" (``[plume] kind = "none"``), unlike None: not built yet
NO_PLUME: Any = type("NoPlume", (), {"__repr__": lambda self: "NO_PLUME"})()

# What a mission may ask for. Beyond these the simulator would run for hours or exhaust memory,
# so the loader refuses, naming the limit.
MAX_TICKS = 2_000_000          # ticks in one mission (hard stop / tick_s): about 10 min of wall time
MAX_TICK_S = 10.0              # s: longer ticks skip whole manoeuvres (a 1.3 m/s vehicle moves 13 m)
MAX_BINS_PER_LEVEL = 100_000   # bins of the first survey level over the region's bounding box
MAX_LEVELS = 8                 # nested levels from spacing0 down to final_spacing (3^7 = 2187x finer)
MAX_REGION_VERTICES = 256         # the self-intersection check is quadratic in it
MAX_SPIRAL_M = 1_000_000.0     # m of spiral track out to its radius: far beyond any AUV's endurance
MAX_DRIFT_FRACTION = 0.5       # dead-reckoning drift: half the distance travelled is already absurd
MAX_RANDOM_WALK = 10.0         # m/sqrt(s)
MAX_CURRENT = 5.0              # m/s: well beyond any tidal current an Iver2 could fly in
MAX_SPEED = 5.0                # m/s: survey or return speed, well beyond any AUV of this class

SECTIONS = {"mission", "search", "safety", "vehicle", "plume", "faults"}
MISSION_KEYS = {"name", "origin", "start", "recovery", "region", "region_latlon", "tick_s", "seed",
                "tree", "sensor", "vent", "timeout_s", "start_time"}
SAFETY_KEYS = set(SafetyConfig.__dataclass_fields__)
SIM_KEYS = set(SimConfig.__dataclass_fields__)


class _Reader:
    """Typed access to one table of a mission file, with errors naming file and key."""

    def __init__(self, path: Path, section: str, table: Any, known: set[str]) -> None:
        self.path, self.section = path, section
        if not isinstance(table, dict):
            self.fail(None, f"must be a table, got {type(table).__name__}")
        self.table = table
        unknown = sorted(set(table) - known)
        if unknown:
            self.fail(unknown[0], f"unknown key{did_you_mean(unknown[0], known)}; known keys of [{section}]: "
                      f"{', '.join(sorted(known))}")

    def fail(self, key: str | None, msg: str) -> NoReturn:
        where = f"[{self.section}]" + (f" {key}" if key else "")
        raise UserError(f"{self.path}: {where}: {msg}")

    def number(self, key: str, default: float | None = None, *, positive: bool = False,
               nonneg: bool = False) -> float:
        if key not in self.table:
            if default is None:
                self.fail(key, "is required (a number)")
            return float(default)
        v = self.table[key]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            self.fail(key, f"expected a number, got {v!r}")
        if positive and not v > 0:
            self.fail(key, f"must be positive, got {v!r}")
        if nonneg and v < 0:
            self.fail(key, f"must be >= 0, got {v!r}")
        return float(v)

    def integer(self, key: str, default: int) -> int:
        v = self.table.get(key, default)
        if isinstance(v, bool) or not isinstance(v, int):
            self.fail(key, f"expected a whole number, got {v!r}")
        return int(v)

    def string(self, key: str, default: str) -> str:
        v = self.table.get(key, default)
        if not isinstance(v, str):
            self.fail(key, f"expected a string, got {v!r}")
        return v

    def boolean(self, key: str, default: bool) -> bool:
        v = self.table.get(key, default)
        if not isinstance(v, bool):
            self.fail(key, f"expected true or false, got {v!r}")
        return v

    def point(self, key: str, default: Point | None = None) -> Point:
        if key not in self.table:
            if default is None:
                self.fail(key, "is required ([x, y] in metres)")
            return default  # type: ignore[return-value]
        return self._pair(key, self.table[key])

    def _pair(self, key: str, v: Any) -> Point:
        if (not isinstance(v, list) or len(v) != 2
                or not all(isinstance(c, (int, float)) and not isinstance(c, bool) and math.isfinite(c) for c in v)):
            self.fail(key, f"expected [x, y] (two numbers), got {v!r}")
        return float(v[0]), float(v[1])

    def polygon(self, key: str) -> list[Point]:
        v = self.table[key]
        if not isinstance(v, list) or len(v) < 3:
            self.fail(key, f"expected a list of at least 3 [x, y] vertices, got {v!r}")
        pts = [self._pair(key, p) for p in v]
        if len(pts) > 3 and pts[-1] == pts[0]:  # a closed ring, as GeoJSON, KML and shapefiles write one
            pts = pts[:-1]
        for k, p in enumerate(pts):
            if p == pts[k - 1]:
                self.fail(key, f"vertex {k} {list(p)} repeats vertex {(k - 1) % len(pts)}; list each corner once")
        return pts


def load_mission(path: str | Path | None = None) -> Mission:
    """Read and check a mission file (the default Chesapeake 2019 mission when None)."""
    path = Path(path) if path is not None else DEFAULT_MISSION
    data = read_toml(path, "mission")
    unknown = sorted(set(data) - SECTIONS)
    if unknown:
        raise UserError(f"{path}: unknown table [{unknown[0]}]{did_you_mean(unknown[0], SECTIONS)}; a mission has "
                        f"{', '.join(sorted(SECTIONS))}")
    m = _Reader(path, "mission", data.get("mission", {}), MISSION_KEYS)
    origin = m.table.get("origin")
    if origin is None:
        m.fail("origin", "is required: the local frame's (0, 0), origin = { lat = <deg>, lon = <deg> }")
    if (not isinstance(origin, dict) or set(origin) != {"lat", "lon"}
            or not all(isinstance(origin[k], (int, float)) and not isinstance(origin[k], bool) for k in ("lat", "lon"))):
        m.fail("origin", f"expected {{ lat = <deg>, lon = <deg> }}, got {origin!r}")
    if not -90 <= origin["lat"] <= 90:  # also refuses nan
        m.fail("origin", f"lat must be within -90..90 degrees, got {origin['lat']!r}")
    if not -180 <= origin["lon"] <= 360:
        m.fail("origin", f"lon must be within -180..360 degrees, got {origin['lon']!r}")
    frame = LocalFrame(float(origin["lat"]), float(origin["lon"]))
    region = None
    if "region" in m.table and "region_latlon" in m.table:
        m.fail("region", "give either region (local m) or region_latlon (degrees), not both")
    given: list[Point] = []  # the vertices as the file gives them, for messages
    if "region" in m.table:
        given = m.polygon("region")
        region = Region(tuple(given))
    elif "region_latlon" in m.table:
        ll = given = m.polygon("region_latlon")
        for vertex, (lat, lon) in enumerate(ll):
            if not (-90 <= lat <= 90 and -180 <= lon <= 360):
                m.fail("region_latlon", f"vertex {vertex} [{lat:g}, {lon:g}] is not [lat, lon] with lat in -90..90 and "
                       "lon in -180..360 degrees")
        xs, ys = frame.to_local([p[0] for p in ll], [p[1] for p in ll])
        region = Region(tuple((float(x), float(y)) for x, y in zip(xs, ys)))
    if region is not None:
        _check_region(m, "region" if "region" in m.table else "region_latlon", region, given)
    start = m.point("start")
    recovery = m.point("recovery", start)
    if region is not None and not region.contains(*start):
        # the paper's vehicle transited to the region; we start inside it for simplicity
        m.fail("start", f"{start} lies outside the operating region")
    if region is not None and not region.contains(*recovery):
        # the return home would press against the region's edge until the hard stop
        m.fail("recovery", f"{recovery} lies outside the operating region; the vehicle must be able to reach it")
    tree = m.string("tree", "")
    if "tree" in m.table and not tree.strip():
        m.fail("tree", "is empty; name a tree file (relative to this mission), or leave the key out for the "
               f"default tree ({DEFAULT_TREE.name})")
    tree_path = (path.parent / tree) if tree else DEFAULT_TREE
    if not tree_path.is_file():
        m.fail("tree", f"{tree!r}: no such tree file {tree_path}"
               + (" (a folder)" if tree_path.is_dir() else ""))
    sensor = m.string("sensor", "model")
    if sensor not in ("model", "vehicle"):
        m.fail("sensor", f"expected \"model\" or \"vehicle\", got {sensor!r}")
    vent = m.point("vent") if "vent" in m.table else None
    if isinstance(m.table.get("start_time"), (datetime.datetime, datetime.date)):  # a TOML date-time, unquoted
        m.table["start_time"] = m.table["start_time"].isoformat().replace("+00:00", "Z")
    start_time = m.string("start_time", "2000-01-01T00:00:00Z")
    try:
        datetime.datetime.fromisoformat(start_time)
    except ValueError:
        m.fail("start_time", f"expected an ISO 8601 time like 2019-06-07T13:00:00Z, got {start_time!r}")

    s = data.get("search", {})
    sr = _Reader(path, "search", s, set(SearchParams.keys()))
    kwargs: dict[str, Any] = {}
    for f in SearchParams.__dataclass_fields__.values():
        if f.name not in s:
            continue
        default = f.default
        if isinstance(default, bool):
            kwargs[f.name] = sr.boolean(f.name, default)
        elif isinstance(default, int):
            kwargs[f.name] = sr.integer(f.name, default)
        elif isinstance(default, float):
            kwargs[f.name] = sr.number(f.name, default)
        elif isinstance(default, tuple):
            kwargs[f.name] = sr.point(f.name)
        else:  # a string field (the key is present, so its default is never used)
            kwargs[f.name] = sr.string(f.name, cast(str, default))
    try:
        search = SearchParams(**kwargs)
    except ParamError as e:
        raise UserError(f"{path}: [search] {e.key}: {e}") from None

    sa = _Reader(path, "safety", data.get("safety", {}), SAFETY_KEYS)
    timeout = m.number("timeout_s", None, positive=True) if "timeout_s" in m.table else None
    must_be_positive = ("timeout_s", "gps_period_s", "gps_max_surface_s", "link_stale_s", "return_speed")
    skw = {k: sa.number(k, getattr(SafetyConfig, k), positive=k in must_be_positive, nonneg=True)
           for k in SAFETY_KEYS if k in sa.table}
    if timeout is not None:
        if "timeout_s" in skw and skw["timeout_s"] != timeout:
            sa.fail("timeout_s", f"{skw['timeout_s']:g} s, but [mission] timeout_s says {timeout:g} s; give the "
                    "timeout in one place")
        skw.setdefault("timeout_s", timeout)
    for k in must_be_positive:
        if k in skw and not skw[k] > 0:
            sa.fail(k, f"must be positive, got {skw[k]!r}")
    safety = SafetyConfig(**skw)
    if 0 < safety.max_mission_s <= safety.timeout_s:
        sa.fail("max_mission_s", f"{safety.max_mission_s:g} s is not after timeout_s ({safety.timeout_s:g} s): the hard "
                "stop would abort the mission before the timeout sends the vehicle home; make it later, or 0 "
                "(timeout_s + 1 h)")
    if safety.return_speed > MAX_SPEED:
        sa.fail("return_speed", f"{safety.return_speed:g} m/s; at most {MAX_SPEED:g} m/s (limit MAX_SPEED)")
    if search.speed > MAX_SPEED:
        sr.fail("speed", f"{search.speed:g} m/s; at most {MAX_SPEED:g} m/s (limit MAX_SPEED; an Iver2 cruises at "
                "1.3 m/s)")
    _check_depths(sr, safety, search)

    ve = _Reader(path, "vehicle", data.get("vehicle", {}), SIM_KEYS)
    sim = SimConfig(
        current=ve.point("current", (0.0, 0.0)),
        drift_fraction=ve.number("drift_fraction", 0.0, nonneg=True),
        random_walk_m_per_sqrt_s=ve.number("random_walk_m_per_sqrt_s", 0.0, nonneg=True),
        fix_delay_s=ve.point("fix_delay_s", (5.0, 20.0)),
        sensor_noise=ve.number("sensor_noise", 0.0, nonneg=True),
        start_heading_deg=ve.number("start_heading_deg", 0.0),
        iver2=ve.table.get("iver2", {}),
    )
    _check_vehicle(ve, sim)

    if "plume" not in data and sensor == "model":  # the sensor samples it: there must be one
        raise UserError(f"{path}: no [plume] table: say what the sensor reads, kind = \"analytic\" (with blobs), "
                        "\"fvcom\", \"synthetic\" or \"none\" (docs/mission-file.md)")
    plume = data.get("plume", {"kind": "analytic"})
    if not isinstance(plume, dict):
        raise UserError(f"{path}: [plume]: must be a table")
    if plume.get("kind") == "none" and sensor == "model":  # every reading would be NaN, the mission blind
        raise UserError(f"{path}: [plume] kind: \"none\" gives the model sensor nothing to read; it is for a vehicle's "
                        "own sensor, [mission] sensor = \"vehicle\" (or name a plume for the model to sample)")
    fa = data.get("faults", {})
    if not isinstance(fa, dict) or set(fa) - {"events"}:
        raise UserError(f"{path}: [faults]: expected only events = [ {{ kind = ..., t = ... }}, ... ]")
    faults = fa.get("events", [])
    if not isinstance(faults, list):
        raise UserError(f"{path}: [faults] events: expected a list of tables")
    for n, entry in enumerate(faults):  # their keys are the simulator's to check (sim.faults)
        if not isinstance(entry, dict):
            raise UserError(f"{path}: [faults] events[{n}]: expected a table {{ kind = ..., t = ... }}, got {entry!r}")

    tick_s = m.number("tick_s", 1.0, positive=True)
    seed = m.integer("seed", 0)
    if seed < 0:
        m.fail("seed", f"must be a whole number >= 0, got {seed}")
    reach = 2.0 * search.final_spacing  # a success lies this close to the source
    if vent is not None and region is not None and not region.contains(*vent) and region.distance_inside(*vent) < -reach:
        m.fail("vent", f"{vent} lies {-region.distance_inside(*vent):.0f} m outside the operating region, where the "
               "vehicle may not go; a source the search cannot reach cannot be scored")
    mission = Mission(path=path, name=m.string("name", path.stem), frame=frame, start=start, recovery=recovery,
                      region=region, tick_s=tick_s, seed=seed, search=search, safety=safety, sim=sim,
                      plume_section=plume, tree=tree_path, sensor=sensor, faults=faults, vent_xy=vent,
                      start_time=start_time)
    _check_bounds(m, sr, mission)
    if region is not None and "region_margin_m" in sa.table:
        deepest = _deepest_inside(region)
        if safety.region_margin_m >= deepest:
            sa.fail("region_margin_m", f"{safety.region_margin_m:g} m, but no point of the region lies more than about "
                    f"{deepest:.0f} m inside its edge: a vehicle that left it could never get back in by that margin")
    return mission


def _check_depths(sr: _Reader, safety: SafetyConfig, search: SearchParams) -> None:
    """The search's depths inside the depth envelope (``[safety] max_depth``, when set): a
    profile or survey below it would be cut short by the guard on every pass."""
    if not safety.max_depth > 0:
        return
    for key in ("profile_max_depth", "survey_depth"):
        v = getattr(search, key)
        if v > safety.max_depth:
            sr.fail(key, f"{v:g} m is below the depth envelope, [safety] max_depth = {safety.max_depth:g} m; the "
                    "guard would turn the vehicle back on every pass")


def _check_region(m: _Reader, key: str, region: Region, given: list[Point]) -> None:
    """A simple polygon of positive area, with a bounded number of vertices (``given``: its
    vertices as the file lists them, local metres or [lat, lon] degrees, named in messages)."""
    v = region.vertices
    if len(v) > MAX_REGION_VERTICES:
        m.fail(key, f"{len(v)} vertices; at most {MAX_REGION_VERTICES} (limit MAX_REGION_VERTICES)")
    crossing = first_self_intersection(v)
    if crossing is not None:
        a, b = crossing
        g = [list(p) for p in given]
        m.fail(key, f"the polygon crosses itself: edge {a} ({g[a]} -> {g[(a + 1) % len(g)]}) crosses edge {b} "
               f"({g[b]} -> {g[(b + 1) % len(g)]}); list the vertices in order around the region")
    area = 0.5 * sum(v[k][0] * v[(k + 1) % len(v)][1] - v[(k + 1) % len(v)][0] * v[k][1] for k in range(len(v)))
    if not abs(area) > 1.0:
        m.fail(key, f"the polygon encloses no area ({abs(area):.3g} m^2); list its vertices in order around it")


def first_self_intersection(v: tuple[Point, ...] | list[Point]) -> tuple[int, int] | None:
    """The first pair of non-adjacent edges (by index) of polygon ``v`` that touch or cross."""
    n = len(v)
    for a in range(n):
        for b in range(a + 1, n):
            if b == a + 1 or (a == 0 and b == n - 1):
                continue  # neighbours share a vertex
            if segments_touch(v[a], v[(a + 1) % n], v[b], v[(b + 1) % n]):
                return a, b
    return None


def _check_vehicle(ve: _Reader, sim: SimConfig) -> None:
    """[vehicle]: GPS fix delays in order, drift and current within what a vehicle can meet."""
    lo, hi = sim.fix_delay_s
    if not 0 <= lo <= hi:
        ve.fail("fix_delay_s", f"expected [min, max] seconds with 0 <= min <= max, got {[lo, hi]}")
    if sim.drift_fraction > MAX_DRIFT_FRACTION:
        ve.fail("drift_fraction", f"{sim.drift_fraction:g} of the distance travelled; at most {MAX_DRIFT_FRACTION} "
                "(typical dead reckoning: 0.001-0.02)")
    if sim.random_walk_m_per_sqrt_s > MAX_RANDOM_WALK:
        ve.fail("random_walk_m_per_sqrt_s", f"{sim.random_walk_m_per_sqrt_s:g} m/sqrt(s); at most {MAX_RANDOM_WALK}")
    if math.hypot(*sim.current) > MAX_CURRENT:
        ve.fail("current", f"{math.hypot(*sim.current):g} m/s; at most {MAX_CURRENT} m/s")
    if not isinstance(sim.iver2, dict):
        ve.fail("iver2", "expected a table of Iver2 parameters, e.g. { cruise_speed = 1.3 }")
    for k, v in sim.iver2.items():
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            ve.fail(f"iver2.{k}", f"expected a number, got {v!r}")


def _deepest_inside(region: Region, n: int = 24) -> float:
    """How far (m) inside its edge the region's deepest point lies, at most: the deepest of an
    n x n grid over its bounding box plus half a cell's diagonal (no point lies deeper)."""
    xs = [p[0] for p in region.vertices]
    ys = [p[1] for p in region.vertices]
    half_cell = 0.5 * math.hypot((max(xs) - min(xs)) / n, (max(ys) - min(ys)) / n)
    deepest = 0.0
    for i in range(n):
        for j in range(n):
            x = min(xs) + (max(xs) - min(xs)) * (i + 0.5) / n
            y = min(ys) + (max(ys) - min(ys)) * (j + 0.5) / n
            deepest = max(deepest, region.distance_inside(x, y))
    return deepest + half_cell


def _check_bounds(m: _Reader, sr: _Reader, mission: Mission) -> None:
    """Refuse what the simulator could not fly in bounded time and memory, naming the limit."""
    tick_s, safety, search = mission.tick_s, mission.safety, mission.search
    if tick_s > MAX_TICK_S:
        m.fail("tick_s", f"{tick_s:g} s; at most {MAX_TICK_S:g} s (limit MAX_TICK_S: longer ticks skip whole "
               "manoeuvres and drain the battery between two looks)")
    hard_stop = safety.max_mission_s or safety.timeout_s + 3600.0
    ticks = hard_stop / tick_s
    if ticks > MAX_TICKS:
        m.fail("tick_s", f"{tick_s:g} s over a {hard_stop:g} s mission is {ticks:.3g} ticks; at most {MAX_TICKS:,} "
               "(limit MAX_TICKS): use a longer tick_s or a shorter timeout_s / max_mission_s")
    levels = 1
    s = search.spacing0
    while not search.is_final_spacing(s) and levels <= MAX_LEVELS:
        s /= 3
        levels += 1
    if levels > MAX_LEVELS:
        sr.fail("spacing0", f"{search.spacing0:g} m down to final_spacing {search.final_spacing:g} m takes more than "
                f"{MAX_LEVELS} nested levels (limit MAX_LEVELS; each level is 3x finer)")
    reach_s = hard_stop * search.speed / 2  # out to the far corner and back before the hard stop
    if mission.region is not None:
        xs = [p[0] for p in mission.region.vertices]
        ys = [p[1] for p in mission.region.vertices]
        bins = math.ceil((max(xs) - min(xs)) / search.spacing0) * math.ceil((max(ys) - min(ys)) / search.spacing0)
        if bins > MAX_BINS_PER_LEVEL:
            sr.fail("spacing0", f"{search.spacing0:g} m bins over the region's {max(xs) - min(xs):.0f} x "
                    f"{max(ys) - min(ys):.0f} m make {bins:.3g} bins; at most {MAX_BINS_PER_LEVEL:,} per level "
                    "(limit MAX_BINS_PER_LEVEL)")
        far = max(math.hypot(x - mission.start[0], y - mission.start[1]) for x, y in mission.region.vertices)
        if far > reach_s:
            m.fail("region", f"its far corner is {far / 1000:.3g} km from the start, but before the hard stop at "
                   f"{hard_stop:g} s (timeout_s + 1 h, or max_mission_s) the vehicle at {search.speed:g} m/s can go "
                   f"{reach_s / 1000:.3g} km out and back; shrink the region or raise the timeout")
    if search.spiral_max_radius > reach_s:
        sr.fail("spiral_max_radius", f"{search.spiral_max_radius:g} m; before the hard stop at {hard_stop:g} s the "
                f"vehicle at {search.speed:g} m/s can go {reach_s:.0f} m out and back")
    for key in ("spiral_spacing", "spacing0"):
        v = getattr(search, key)
        if mission.region is not None and v > 2 * max(max(xs) - min(xs), max(ys) - min(ys)):
            sr.fail(key, f"{v:g} m is more than twice the region's size; one line would cover it all")
    radius = search.spiral_max_radius or (far if mission.region is not None else 1500.0)
    spiral_m = math.pi * radius**2 / search.spiral_spacing  # an Archimedean spiral's length out to radius
    if spiral_m > MAX_SPIRAL_M:
        sr.fail("spiral_spacing", f"{search.spiral_spacing:g} m: the spiral out to {radius:.0f} m from the start would "
                f"be {spiral_m / 1000:.3g} km of track; at most {MAX_SPIRAL_M / 1000:.0f} km (limit MAX_SPIRAL_M)")
