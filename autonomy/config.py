"""Mission files (TOML): load, check every key, and build the :class:`Mission` the loop flies.

Every key is documented in docs/mission-file.md. Unknown keys are errors (a typo must not be
silently ignored), and every error names the file, the key and what was expected.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from autonomy.errors import UserError
from autonomy.geo import LocalFrame
from autonomy.search.geometry import Point, Region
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
        """The mission's plume field (loaded once, on first use)."""
        if self._plume is None:
            from sim.worlds import load_plume

            self._plume = load_plume(self.plume_section, self.base_dir, (self.frame.lat0, self.frame.lon0),
                                     self.seed, where=f"{self.path}: [plume]")
            if isinstance(self.plume_section.get("sources"), list):
                self.check_sources_detectable()
            else:
                self._plume = self.detectable_world_sources(self._plume)
        return self._plume

    def detectable_world_sources(self, field: Any) -> Any:
        """A synthetic world's own [[sources]] as true sources: the primary, and the others that
        reach ``plume_t`` (one the search cannot detect is a vent of the world, not scored)."""
        from sim.plume import DeclaredSources, peak_reading

        if not isinstance(field, DeclaredSources) or len(field.sources_xy) < 2:
            return field
        p = self.search
        kept = [field.sources_xy[0]] + [
            (x, y) for x, y in field.sources_xy[1:]
            if peak_reading(field, x, y, (p.profile_min_depth, p.profile_max_depth), self.safety.timeout_s) >= p.plume_t]
        return field if len(kept) == len(field.sources_xy) else DeclaredSources(field.base, kept)

    def check_sources_detectable(self) -> None:
        """UserError naming ``[plume] sources[i]`` when a declared source never reaches ``plume_t``.

        A source is read over the profile depths every 10 min of the mission's timeout: one that
        stays below ``plume_t`` cannot be detected, so no search could be scored on it.
        """
        from sim.plume import peak_reading

        field = self._plume
        p = self.search
        for n, (x, y) in enumerate(getattr(field, "sources_xy", None) or []):
            peak = peak_reading(field, x, y, (p.profile_min_depth, p.profile_max_depth), self.safety.timeout_s)
            if not peak >= p.plume_t:
                seen = "no data" if peak == -math.inf else f"at most {peak:.2f}"
                raise UserError(f"{self.path}: [plume] sources[{n}] = [{x:g}, {y:g}]: the plume there reads {seen} "
                                f"at {p.profile_min_depth:g}-{p.profile_max_depth:g} m over the first "
                                f"{self.safety.timeout_s / 3600:g} h, below [search] plume_t = {p.plume_t:g}; "
                                "a source the search cannot detect cannot be scored")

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
        many = getattr(self.plume(), "sources_xy", None)
        if many and self.vent_xy is None:
            return [(float(x), float(y)) for x, y in many]
        one = self.true_source()
        return [] if one is None else [one]

    def true_source(self) -> Point | None:
        """The true source (m) when known: the mission's ``vent`` or the plume's own."""
        if self.vent_xy is not None:
            return self.vent_xy
        src = getattr(self.plume(), "source_xy", None)
        return None if src is None else (float(src[0]), float(src[1]))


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
            self.fail(unknown[0], f"unknown key; known keys of [{section}]: {', '.join(sorted(known))}")

    def fail(self, key: str | None, msg: str) -> None:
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
        return [self._pair(key, p) for p in v]


def load_mission(path: str | Path | None = None) -> Mission:
    """Read and check a mission file (the default Chesapeake 2019 mission when None)."""
    path = Path(path) if path is not None else DEFAULT_MISSION
    if not path.exists():
        raise UserError(f"{path}: mission file not found")
    if path.is_dir():
        raise UserError(f"{path}: is a folder, expected a mission .toml file")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as e:
        raise UserError(f"{path}: not valid TOML: {e}") from None
    except UnicodeDecodeError:
        raise UserError(f"{path}: not a text (UTF-8) TOML file") from None
    unknown = sorted(set(data) - SECTIONS)
    if unknown:
        raise UserError(f"{path}: unknown table [{unknown[0]}]; a mission has {', '.join(sorted(SECTIONS))}")
    m = _Reader(path, "mission", data.get("mission", {}), MISSION_KEYS)
    origin = m.table.get("origin")
    if (not isinstance(origin, dict) or set(origin) != {"lat", "lon"}
            or not all(isinstance(origin[k], (int, float)) and not isinstance(origin[k], bool) for k in ("lat", "lon"))):
        m.fail("origin", f"expected {{ lat = <deg>, lon = <deg> }}, got {origin!r}")
    if not -90 <= origin["lat"] <= 90:
        m.fail("origin", f"lat must be within -90..90 degrees, got {origin['lat']!r}")
    frame = LocalFrame(float(origin["lat"]), float(origin["lon"]))
    region = None
    if "region" in m.table and "region_latlon" in m.table:
        m.fail("region", "give either region (local m) or region_latlon (degrees), not both")
    if "region" in m.table:
        region = Region(tuple(m.polygon("region")))
    elif "region_latlon" in m.table:
        ll = m.polygon("region_latlon")
        xs, ys = frame.to_local([p[0] for p in ll], [p[1] for p in ll])
        region = Region(tuple((float(x), float(y)) for x, y in zip(xs, ys)))
    start = m.point("start")
    recovery = m.point("recovery", start)
    if region is not None and not region.contains(*start):
        # the paper's vehicle transited to the region; we start inside it for simplicity
        m.fail("start", f"{start} lies outside the operating region")
    tree = m.string("tree", "")
    tree_path = (path.parent / tree) if tree else DEFAULT_TREE
    sensor = m.string("sensor", "model")
    if sensor not in ("model", "vehicle"):
        m.fail("sensor", f"expected \"model\" or \"vehicle\", got {sensor!r}")
    vent = m.point("vent") if "vent" in m.table else None
    start_time = m.string("start_time", "2000-01-01T00:00:00Z")
    try:
        from datetime import datetime

        datetime.fromisoformat(start_time.replace("Z", "+00:00"))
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
        else:
            kwargs[f.name] = sr.string(f.name, default)
    try:
        search = SearchParams(**kwargs)
    except ParamError as e:
        raise UserError(f"{path}: [search] {e.key}: {e}") from None

    sa = _Reader(path, "safety", data.get("safety", {}), SAFETY_KEYS)
    timeout = m.number("timeout_s", None, positive=True) if "timeout_s" in m.table else None
    skw = {k: sa.number(k, getattr(SafetyConfig, k), nonneg=True) for k in SAFETY_KEYS if k in sa.table}
    if timeout is not None:
        skw.setdefault("timeout_s", timeout)
    for k in ("timeout_s", "gps_period_s", "link_stale_s", "return_speed"):
        if k in skw and not skw[k] > 0:
            sa.fail(k, f"must be positive, got {skw[k]!r}")
    safety = SafetyConfig(**skw)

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
    if not isinstance(sim.iver2, dict):
        ve.fail("iver2", "expected a table of Iver2 parameters")

    plume = data.get("plume", {"kind": "analytic"})
    if not isinstance(plume, dict):
        raise UserError(f"{path}: [plume]: must be a table")
    faults = data.get("faults", {}).get("events", []) if isinstance(data.get("faults", {}), dict) else None
    if not isinstance(faults, list):
        raise UserError(f"{path}: [faults] events: expected a list of tables")

    return Mission(path=path, name=m.string("name", path.stem), frame=frame, start=start, recovery=recovery,
                   region=region, tick_s=m.number("tick_s", 1.0, positive=True), seed=m.integer("seed", 0),
                   search=search, safety=safety, sim=sim, plume_section=plume, tree=tree_path, sensor=sensor,
                   faults=faults, vent_xy=vent, start_time=start_time)
