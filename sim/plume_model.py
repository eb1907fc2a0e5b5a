"""A quick, physical-enough hydrothermal plume: puffs of dye in a non-buoyant layer, stirred by currents.

The model (all in model coordinates, metres and seconds; documented in docs/plume-worlds.md):

* The vent's buoyant stem is not resolved. Each source releases a puff every
  ``release_interval_s`` into the non-buoyant layer, whose centre lies ``rise_height_m`` above the
  seafloor at the primary source and tilts by ``tilt_m_per_km`` (depth change per km east, north).
  A puff's mass is the source strength times a log-normal AR(1) modulation (``pulsing``,
  ``pulse_time_s``): bursts of venting leave as detached patches. Its depth is offset by up to
  ~``rise_variation_m``: a bent-over plume rises less when the current at the vent is strong.
* Puff centres are advected by a depth-uniform current: mean + tidal ellipse (M2 by default) +
  meander, a divergence-free field of random travelling streamfunction modes (seeded). On top,
  a random flight: puffs released within the same 30 min (a parcel) share an eddy drift velocity,
  an AR(1) process of rms ``eddy_m_s`` and time scale ``eddy_time_s`` that starts from rest at
  release, so the young plume stays whole and older parcels wander apart as coherent patches. The meander folds the streak; where the tide nearly cancels the mean, puffs
  pile up. All of this makes local maxima away from the vent.
* Each puff is Gaussian: horizontal variance ``initial_radius_m**2 + 2 * diffusivity_m2_s * age``,
  vertical standard deviation ``thickness_m / 4``. A puff fades out linearly over the last quarter
  of the spin-up time and is then gone, so the field is statistically steady once ``spin_up_s``
  has passed; records are written after it.
* Concentration is normalised by the largest value at the primary source's node (any layer, any
  record), and that node is held at 100 in the layers within ``thickness_m / 8`` of the layer
  centre, as FVCOM holds a dye source at ``DYE_SOURCE_TERM``; the result is clipped to [0, 100].
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from datetime import datetime
from pathlib import Path

import numpy as np

from autonomy.errors import UserError, read_toml
from sim.mesh import graded_mesh

#: bump when the generator's output changes for the same parameters (part of the cache key)
GENERATOR_VERSION = "3"
#: principal lunar semidiurnal period, s
M2_PERIOD_S = 44714.16

#: puffs released within this many seconds share one random-flight eddy drift (a parcel)
PARCEL_S = 1800.0
#: puffs fade out linearly over this last fraction of their life (the spin-up), so none vanishes at once
FADE_FRACTION = 0.25

Progress = Callable[[str], None]


# ----------------------------------------------------------------------------------------------
# parameters


@dataclass(frozen=True)
class Source:
    """A vent: position in model coordinates (m) and relative strength (the strongest is the primary)."""

    x_m: float = 0.0
    y_m: float = 0.0
    strength: float = 1.0


@dataclass(frozen=True)
class WorldParams:
    """Every generator parameter of a WORLD.toml, defaults filled in (see docs/plume-worlds.md)."""

    name: str = "world"
    seed: int | None = None
    start_date: str = "2019-06-04T00:00:00"
    # [domain]
    width_m: float = 24000.0
    height_m: float = 24000.0
    depth_m: float = 400.0
    bottom_slope_m_per_km: tuple[float, float] = (0.0, 0.0)
    layers: int = 32
    # [mesh]
    near_m: float = 200.0
    far_m: float = 1000.0
    near_radius_m: float = 3000.0
    growth_m: float = 6000.0
    # [[sources]]
    sources: tuple[Source, ...] = (Source(),)
    # [plume_layer]
    rise_height_m: float = 175.0
    thickness_m: float = 150.0
    tilt_m_per_km: tuple[float, float] = (0.0, 0.0)
    rise_variation_m: float = 15.0
    initial_radius_m: float = 150.0
    diffusivity_m2_s: float = 10.0
    pulsing: float = 0.5
    pulse_time_s: float = 7200.0
    # [currents]
    mean_m_s: tuple[float, float] = (0.0, -0.05)
    tidal_amplitude_m_s: float = 0.08
    tidal_direction_deg: float = 0.0
    tidal_minor_ratio: float = 0.3
    tidal_period_s: float = M2_PERIOD_S
    tidal_phase_deg: float = 0.0
    tidal_elevation_m: float = 0.5
    meander_m_s: float = 0.03
    meander_wavelength_m: float = 5000.0
    meander_period_s: float = 8 * 3600.0
    meander_modes: int = 12
    eddy_m_s: float = 0.0
    eddy_time_s: float = 4 * 3600.0
    # [time]
    spin_up_s: float = 24 * 3600.0
    duration_s: float = 8 * 3600.0
    output_interval_s: float = 1800.0
    release_interval_s: float = 120.0

    def cache_key(self, seed: int) -> str:
        """Hex digest of the parameters, the effective seed and the generator version."""
        payload = json.dumps({"params": asdict(self), "seed": seed, "version": GENERATOR_VERSION},
                             sort_keys=True, default=str)
        return hashlib.sha256(payload.encode()).hexdigest()[:16]

    @property
    def primary(self) -> Source:
        """The strongest source (its position is the model's source)."""
        return max(self.sources, key=lambda s: s.strength)


#: WORLD.toml layout: table -> {key: WorldParams field}
WORLD_TABLES: dict[str | None, dict[str, str]] = {
    None: {"name": "name", "seed": "seed", "start_date": "start_date"},
    "domain": {"width_m": "width_m", "height_m": "height_m", "depth_m": "depth_m",
               "bottom_slope_m_per_km": "bottom_slope_m_per_km", "layers": "layers"},
    "mesh": {"near_m": "near_m", "far_m": "far_m", "near_radius_m": "near_radius_m", "growth_m": "growth_m"},
    "plume_layer": {k: k for k in ("rise_height_m", "thickness_m", "tilt_m_per_km", "rise_variation_m",
                                   "initial_radius_m", "diffusivity_m2_s", "pulsing", "pulse_time_s")},
    "currents": {k: k for k in ("mean_m_s", "tidal_amplitude_m_s", "tidal_direction_deg", "tidal_minor_ratio",
                                "tidal_period_s", "tidal_phase_deg", "tidal_elevation_m", "meander_m_s",
                                "meander_wavelength_m", "meander_period_s", "meander_modes", "eddy_m_s",
                                "eddy_time_s")},
    "time": {k: k for k in ("spin_up_s", "duration_s", "output_interval_s", "release_interval_s")},
}
POSITIVE = {"width_m", "height_m", "depth_m", "layers", "near_m", "far_m", "rise_height_m", "thickness_m",
            "initial_radius_m", "tidal_period_s", "meander_wavelength_m", "meander_period_s", "spin_up_s",
            "duration_s", "output_interval_s", "release_interval_s", "eddy_time_s"}
NON_NEGATIVE = {"near_radius_m", "growth_m", "rise_variation_m", "diffusivity_m2_s", "pulsing", "pulse_time_s",
                "tidal_amplitude_m_s", "tidal_minor_ratio", "tidal_elevation_m", "meander_m_s", "meander_modes",
                "eddy_m_s"}


# ----------------------------------------------------------------------------------------------
# limits: what a world may ask for. Beyond these the generator would exhaust memory or run for
# hours, so load_world refuses the world before any work, naming the key and the limit
# (docs/plume-worlds.md, "Limits"). The shipped worlds are far inside them.

MAX_DOMAIN_M = 1_000_000.0     # width_m, height_m: 1,000 km
MAX_LAYERS = 1000              # sigma layers (FVCOM models use tens)
MAX_MEANDER_MODES = 1000       # meander waves (a dozen already make a rich field)
MAX_SOURCES = 100              # [[sources]] vents
MAX_PULSING = 5.0              # log-sd of the venting rate: at 5 its mean is 270,000 times its median
MAX_MESH_NODES = 1_000_000     # nodes of the graded mesh (Delaunay: about 15 s and 0.7 GB)
MAX_RING_NODES = 20_000_000    # ring nodes placed before the domain cuts them (a narrow domain wastes most)
MAX_ADVECTION_WORK = 2e9       # puff-steps x (meander_modes + 2): about 2 min
MAX_PUFF_NODE_PAIRS = 4e9      # records x nodes x live puffs, the Gaussians summed: about 2 min
MAX_WORLD_BYTES = 4 * 2**30    # estimated peak memory of generating and writing a world


@dataclass(frozen=True)
class WorldSize:
    """Estimated sizes of generating a world (:func:`world_size`); floats, so nothing overflows."""

    ring_nodes: float    # nodes the mesh generator places, ring nodes outside the domain included
    nodes: float         # mesh nodes kept
    records: float       # output records
    steps: float         # time steps (spin-up and records)
    puffs: float         # puffs released over the run
    live_puffs: float    # puffs alive at a record
    puff_steps: float    # puffs advected, summed over the steps
    grid_bytes: float    # the (record, layer, node) arrays while the world is written
    pair_bytes: float    # the (node, live puff) arrays of one record
    mode_bytes: float    # the (puff, meander mode) arrays of one step
    peak_bytes: float    # all of it, at the worst moment
    advection_work: float  # puff-steps x (meander_modes + 2): the velocity terms summed (MAX_ADVECTION_WORK)
    pairs: float         # records x nodes x live puffs: the Gaussians evaluated (MAX_PUFF_NODE_PAIRS)


def _mesh_nodes(p: WorldParams) -> tuple[float, float]:
    """(nodes placed, nodes kept) by :func:`sim.mesh.graded_mesh` for ``p``, from its spacing law.

    Rings ``spacing * sqrt(3) / 2`` apart, ``2 pi r / spacing`` nodes each (at least 6), out to the
    domain's far corner: integrated over r, the kept ones weighted by the fraction of each ring
    inside the domain; plus the edge nodes. Within a few percent of the real counts.
    """
    hw, hh = p.width_m / 2.0, p.height_m / 2.0
    r_max = math.hypot(hw, hh)
    near, far, radius, growth = p.near_m, p.far_m, p.near_radius_m, p.growth_m

    def spacing(r: np.ndarray) -> np.ndarray:
        return np.where(r <= radius, near, near + (far - near) * np.minimum(1.0, (r - radius) / max(growth, 1e-9)))

    cuts = sorted({0.0, r_max} | {min(v, r_max) for v in (radius, radius + growth, min(hw, hh), max(hw, hh))})
    x, w = np.polynomial.legendre.leggauss(48)
    row = math.sqrt(3) / 2
    placed = kept = 0.0
    with np.errstate(over="ignore", invalid="ignore"):
        for a, b in zip(cuts, cuts[1:]):
            if b <= a:
                continue
            r = a + (b - a) * (x + 1) / 2
            wt = w * (b - a) / 2
            s = spacing(r)
            inside = np.clip(np.arcsin(np.minimum(1.0, hh / r)) - np.arccos(np.minimum(1.0, hw / r)), 0.0, None)
            rings = wt / (row * s)
            placed += float(np.sum(rings * np.maximum(6.0, 2 * math.pi * r / s)))
            kept += float(np.sum(rings * inside / (math.pi / 2) * 2 * math.pi * r / s))
    edge = 2 * (p.width_m + p.height_m) / float(spacing(np.array(min(hw, hh))))
    return placed + edge, kept + edge


def world_size(p: WorldParams) -> WorldSize:
    """Estimate the sizes that drive :func:`simulate`'s memory and time, without running it."""
    placed, nodes = _mesh_nodes(p)
    tris = 2.0 * nodes
    layers, modes, n_src = float(p.layers), float(p.meander_modes), float(len(p.sources))
    dt = p.release_interval_s
    steps = (p.spin_up_s + p.duration_s) / dt
    records = math.floor(p.duration_s / p.output_interval_s + 1e-9) + 1.0
    live = n_src * (p.spin_up_s / dt + 1)
    puffs = n_src * steps
    grid = records * layers * nodes
    # bytes per value, fitted to the peak RSS of generating worlds up to 2 GB (within about 20 %):
    # DYE and its copies while it is written, u and v repeated over the layers (float64, then
    # float32); a record's puff Gaussians (node x live puff, 4 temporaries) and its 9 depth classes
    grid_bytes = 24 * grid + 10 * records * layers * tris
    pair_bytes = 4 * 8 * nodes * live
    mode_bytes = 8 * (12 * puffs * modes + 6 * steps * modes)
    peak = max(16 * placed + 700 * nodes,                              # the mesh and its Delaunay
               8 * 14 * puffs + mode_bytes + 24 * records * live,      # puffs, their snapshots
               8 * grid + pair_bytes + 4 * 8 * 9 * layers * nodes,    # a record's concentration
               grid_bytes)
    puff_steps = n_src * steps * (steps + 1) / 2                        # puffs so far, each step
    return WorldSize(placed, nodes, records, steps, puffs, live, puff_steps, grid_bytes, pair_bytes, mode_bytes,
                     peak, puff_steps * (modes + 2), records * nodes * live)


#: the keys that drive a world's sizes, and their tables (None: the [[sources]] tables)
SIZE_KEYS: dict[str, str | None] = {
    "width_m": "domain", "height_m": "domain", "layers": "domain", "near_m": "mesh", "far_m": "mesh",
    "near_radius_m": "mesh", "growth_m": "mesh", "meander_modes": "currents", "spin_up_s": "time",
    "duration_s": "time", "output_interval_s": "time", "release_interval_s": "time", "sources": None}


def _key_text(p: WorldParams, key: str) -> str:
    """``[table] key = value`` of one of :data:`SIZE_KEYS` (``[[sources]]: N vents``)."""
    if key == "sources":
        return f"[[sources]]: {len(p.sources)} vent{'s' if len(p.sources) != 1 else ''}"
    value = getattr(p, key)
    return f"[{SIZE_KEYS[key]}] {key} = {value:g}" if isinstance(value, float) else f"[{SIZE_KEYS[key]}] {key} = {value}"


def _culprit(p: WorldParams, measure: Callable[[WorldSize], float]) -> str:
    """The size key whose default value would shrink ``measure`` the most: the one to blame."""
    defaults = WorldParams()
    shrunk = {key: measure(world_size(replace(p, **{key: getattr(defaults, key)})))
              for key in SIZE_KEYS if getattr(p, key) != getattr(defaults, key)}
    return min(shrunk, key=lambda k: shrunk[k]) if shrunk else "release_interval_s"


def size_problem(p: WorldParams) -> str | None:
    """The first limit (``MAX_*``) world ``p`` exceeds, as ``[table] key = value: why; at most N (limit
    MAX_...)`` naming the key most to blame, or None. Cheap: sizes are estimated, nothing is generated."""
    for key in ("width_m", "height_m"):
        if getattr(p, key) > MAX_DOMAIN_M:
            return f"{_key_text(p, key)}: at most {MAX_DOMAIN_M:,.0f} m (limit MAX_DOMAIN_M)"
    if p.layers > MAX_LAYERS:
        return f"{_key_text(p, 'layers')}: at most {MAX_LAYERS:,} sigma layers (limit MAX_LAYERS)"
    if p.meander_modes > MAX_MEANDER_MODES:
        return (f"{_key_text(p, 'meander_modes')}: at most {MAX_MEANDER_MODES:,} meander waves "
                "(limit MAX_MEANDER_MODES; every puff sums every wave at every step)")
    if len(p.sources) > MAX_SOURCES:
        return f"{_key_text(p, 'sources')}; at most {MAX_SOURCES} (limit MAX_SOURCES)"
    if p.pulsing > MAX_PULSING:
        return (f"[plume_layer] pulsing = {p.pulsing:g}: at most {MAX_PULSING:g} (limit MAX_PULSING), the log "
                f"standard deviation of the venting rate: at {MAX_PULSING:g} its mean is already "
                f"{math.exp(MAX_PULSING**2 / 2):,.0f} times its median (a few bursts carry most of the dye), and far "
                "beyond every puff's mass rounds to 0 (DYE would be NaN)")
    z = world_size(p)
    mesh = (f"a {p.width_m:g} x {p.height_m:g} m domain, spacing near_m = {p.near_m:g} m out to near_radius_m = "
            f"{p.near_radius_m:g} m, growing to far_m = {p.far_m:g} m over growth_m = {p.growth_m:g} m")
    # (measure, limit, its name and words, what the world asks, what to change)
    checks: list[tuple[Callable[[WorldSize], float], float, str, str, str]] = [
        (lambda z: z.nodes, MAX_MESH_NODES, f"{MAX_MESH_NODES:,} (limit MAX_MESH_NODES)",
         f"the mesh would have about {z.nodes:.3g} nodes ({mesh})", "use a coarser mesh or a smaller domain"),
        (lambda z: z.ring_nodes, MAX_RING_NODES, f"{MAX_RING_NODES:,} (limit MAX_RING_NODES)",
         f"the mesh generator would place about {z.ring_nodes:.3g} ring nodes ({mesh}), most of them outside "
         "a domain that narrow", "use a coarser mesh or a squarer domain"),
        (lambda z: z.advection_work, MAX_ADVECTION_WORK,
         f"{MAX_ADVECTION_WORK:.3g} (limit MAX_ADVECTION_WORK, about 2 min)",
         f"{z.steps:,.0f} time steps over spin_up_s + duration_s, each moving every puff released so far, make "
         f"about {z.puff_steps:.3g} puff-steps x (meander_modes + 2 = {p.meander_modes + 2}) = "
         f"{z.advection_work:.3g} to advect",
         "use a longer release_interval_s, a shorter spin_up_s or duration_s, or fewer meander_modes"),
        (lambda z: z.pairs, MAX_PUFF_NODE_PAIRS, f"{MAX_PUFF_NODE_PAIRS:.3g} (limit MAX_PUFF_NODE_PAIRS, about 2 min)",
         f"the records sum about {z.pairs:.3g} puff Gaussians ({z.records:,.0f} records x {z.nodes:,.0f} nodes x "
         f"{z.live_puffs:,.0f} live puffs)",
         "use a longer output_interval_s or release_interval_s, a shorter spin_up_s, or a coarser mesh"),
        (lambda z: z.peak_bytes, MAX_WORLD_BYTES, f"{MAX_WORLD_BYTES / 2**30:g} GiB (limit MAX_WORLD_BYTES)",
         f"generating the world would need about {z.peak_bytes / 2**30:,.3g} GiB of memory ({_biggest(p, z)})",
         "use fewer layers or records, a coarser mesh or a smaller domain, or a longer release_interval_s"),
    ]
    for measure, limit, limit_text, asks, change in checks:
        if not measure(z) <= limit:  # NaN or inf too
            return f"{_key_text(p, _culprit(p, measure))}: {asks}; at most {limit_text}: {change}"
    return None


def _biggest(p: WorldParams, z: WorldSize) -> str:
    """The largest arrays of world ``p``'s generation, in words."""
    parts = [(z.grid_bytes, f"{z.records:,.0f} records x {p.layers} layers x {z.nodes:,.0f} nodes"),
             (z.pair_bytes, f"{z.nodes:,.0f} nodes x {z.live_puffs:,.0f} live puffs at each record"),
             (z.mode_bytes, f"{z.puffs:,.0f} puffs x {p.meander_modes} meander modes")]
    return max(parts, key=lambda part: part[0])[1]


@dataclass
class World:
    """A parsed WORLD.toml: generator parameters and the default placement for missions."""

    path: Path
    params: WorldParams
    placement: dict = field(default_factory=dict)


def _check_value(path: Path, table: str | None, key: str, val: object, default: object) -> object:
    where = f"{path}: {'[' + table + '] ' if table else ''}{key}"
    if isinstance(default, tuple) and key != "sources":
        if (not isinstance(val, list) or len(val) != 2
                or not all(isinstance(a, (int, float)) and not isinstance(a, bool) for a in val)):
            raise UserError(f"{where} = {val!r}: expected two numbers [east, north]")
        return float(val[0]), float(val[1])
    if isinstance(default, str):
        if not isinstance(val, (str, datetime)):
            raise UserError(f"{where} = {val!r}: expected a string")
        return val.isoformat() if isinstance(val, datetime) else val
    if key in ("layers", "meander_modes", "seed"):
        if isinstance(val, bool) or not isinstance(val, int):
            raise UserError(f"{where} = {val!r}: expected a whole number")
        if key == "seed" and val < 0:
            raise UserError(f"{where} = {val!r}: expected a whole number >= 0")
    elif isinstance(val, bool) or not isinstance(val, (int, float)) or not math.isfinite(val):
        raise UserError(f"{where} = {val!r}: expected a number")
    if key in POSITIVE and val <= 0 or key in NON_NEGATIVE and val < 0:
        raise UserError(f"{where} = {val!r}: expected a {'positive' if key in POSITIVE else 'non-negative'} number")
    return val if key in ("layers", "meander_modes", "seed") else float(val)


def load_world(path: Path) -> World:
    """Parse a WORLD.toml; UserError naming the file and key on any mistake."""
    path = Path(path)
    doc = read_toml(path, "world")
    defaults = WorldParams()
    values: dict = {}
    known_top = set(WORLD_TABLES[None]) | {t for t in WORLD_TABLES if t} | {"sources", "placement"}
    unknown = sorted(set(doc) - known_top)
    if unknown:
        raise UserError(f"{path}: unknown key(s) {', '.join(unknown)}; expected some of: {', '.join(sorted(known_top))}")
    for table, keys in WORLD_TABLES.items():
        section = doc if table is None else doc.get(table, {})
        if not isinstance(section, dict):
            raise UserError(f"{path}: {table} must be a table [{table}]")
        if table is not None:
            extra = sorted(set(section) - set(keys))
            if extra:
                raise UserError(f"{path}: [{table}] unknown key(s) {', '.join(extra)}; "
                                f"expected some of: {', '.join(sorted(keys))}")
        for key, attr in keys.items():
            if key in section:
                values[attr] = _check_value(path, table, key, section[key], getattr(defaults, attr))
    if "sources" in doc:
        raw = doc["sources"]
        if not isinstance(raw, list) or not raw or not all(isinstance(s, dict) for s in raw):
            raise UserError(f"{path}: sources: expected one or more [[sources]] tables")
        sources = []
        for i, s in enumerate(raw):
            extra = sorted(set(s) - {"x_m", "y_m", "strength"})
            if extra:
                raise UserError(f"{path}: [[sources]] #{i + 1}: unknown key(s) {', '.join(extra)}; "
                                "expected x_m, y_m, strength")
            vals = {}
            for key in ("x_m", "y_m", "strength"):
                v = s.get(key, getattr(Source(), key))
                if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                    raise UserError(f"{path}: [[sources]] #{i + 1} {key} = {v!r}: expected a number")
                vals[key] = float(v)
            if vals["strength"] <= 0:
                raise UserError(f"{path}: [[sources]] #{i + 1} strength = {vals['strength']}: expected > 0")
            sources.append(Source(**vals))
        values["sources"] = tuple(sources)
    params = WorldParams(**values)
    try:
        datetime.fromisoformat(params.start_date)
    except ValueError:
        raise UserError(f"{path}: start_date = {params.start_date!r}: expected an ISO date like "
                        "2019-06-04T12:00:00") from None
    if params.near_m > params.far_m:
        raise UserError(f"{path}: [mesh] near_m = {params.near_m} is larger than far_m = {params.far_m}")
    if params.near_m * 4 > min(params.width_m, params.height_m):
        raise UserError(f"{path}: [mesh] near_m = {params.near_m} is too coarse for a "
                        f"{params.width_m} x {params.height_m} m domain")
    if params.rise_height_m >= params.depth_m:
        raise UserError(f"{path}: [plume_layer] rise_height_m = {params.rise_height_m} must be less than "
                        f"[domain] depth_m = {params.depth_m}")
    problem = size_problem(params)  # before the multiples: it also refuses an overflowing number of steps
    if problem:
        raise UserError(f"{path}: {problem}")
    step = params.release_interval_s
    for key in ("output_interval_s", "spin_up_s", "duration_s"):
        ratio = getattr(params, key) / step
        if not math.isfinite(ratio) or abs(ratio - round(ratio)) > 1e-9:
            raise UserError(f"{path}: [time] {key} = {getattr(params, key)}: expected a whole multiple of "
                            f"release_interval_s = {step}")
    if params.tidal_minor_ratio > 1.0:
        raise UserError(f"{path}: [currents] tidal_minor_ratio = {params.tidal_minor_ratio:g}: the minor axis of "
                        "the tidal ellipse over its major, at most 1")
    x0, y0 = params.primary.x_m, params.primary.y_m
    for i, src in enumerate(params.sources):
        if abs(src.x_m - x0) >= params.width_m / 2 or abs(src.y_m - y0) >= params.height_m / 2:
            raise UserError(f"{path}: [[sources]] #{i + 1} at ({src.x_m:g}, {src.y_m:g}) m lies outside the "
                            f"{params.width_m:g} x {params.height_m:g} m domain centred on the primary source "
                            f"({x0:g}, {y0:g})")
    placement = doc.get("placement", {})
    if not isinstance(placement, dict):
        raise UserError(f"{path}: placement must be a table [placement]")
    from sim.fvcom import PLACEMENT_KEYS, Placement, check_keys

    check_keys(placement, PLACEMENT_KEYS, f"{path}: [placement]")   # now, not when a mission places it
    Placement.from_section({"time_outside": "clamp", **placement}, f"{path}: [placement]")
    return World(path, params, placement)


# ----------------------------------------------------------------------------------------------
# the simulation


@dataclass
class WorldFields:
    """Generated arrays, FVCOM-shaped: time (n_time,), nodes, triangles, sigma and per-record fields."""

    node_xy: np.ndarray         # (n_node, 2) m
    triangles: np.ndarray       # (n_tri, 3) 0-based
    h: np.ndarray               # (n_node,) m
    siglay: np.ndarray          # (n_layer,) negative, surface first
    siglev: np.ndarray          # (n_layer + 1,)
    time_s: np.ndarray          # (n_time,) s since the start of spin-up
    zeta: np.ndarray            # (n_time, n_node) m
    dye: np.ndarray             # (n_time, n_layer, n_node) in [0, 100]
    u: np.ndarray               # (n_time, n_tri) m/s, depth uniform
    v: np.ndarray               # (n_time, n_tri) m/s
    source_node: int            # node held at 100 (the primary source)


class Currents:
    """Depth-uniform velocity: mean + tidal ellipse + meander of random streamfunction modes."""

    def __init__(self, p: WorldParams, rng: np.random.Generator) -> None:
        self.mean = np.array(p.mean_m_s)
        theta = math.radians(p.tidal_direction_deg)           # compass, the direction of flood
        self.major = np.array([math.sin(theta), math.cos(theta)])
        self.minor = np.array([-self.major[1], self.major[0]])
        self.tide_amp, self.tide_ratio = p.tidal_amplitude_m_s, p.tidal_minor_ratio
        self.omega = 2 * math.pi / p.tidal_period_s
        self.phase = math.radians(p.tidal_phase_deg)
        m = p.meander_modes
        direction = rng.uniform(0, 2 * math.pi, m)
        wavelength = p.meander_wavelength_m * np.exp(rng.uniform(-0.5, 0.5, m))
        k = 2 * math.pi / wavelength
        self.kx, self.ky = k * np.cos(direction), k * np.sin(direction)
        self.w = 2 * math.pi / p.meander_period_s * rng.uniform(0.5, 1.5, m) * rng.choice([-1.0, 1.0], m)
        self.phi = rng.uniform(0, 2 * math.pi, m)
        # each mode's speed amplitude A*k; their rms sum is meander_m_s
        self.amp = (p.meander_m_s * math.sqrt(2.0 / m) / k) if m else np.zeros(0)

    def tide(self, t: float | np.ndarray) -> np.ndarray:
        """Tidal velocity (..., 2) m/s at time t s."""
        arg = self.omega * np.asarray(t, dtype=float) + self.phase
        return (self.tide_amp * (np.cos(arg)[..., None] * self.major
                                 + self.tide_ratio * np.sin(arg)[..., None] * self.minor))

    def velocity(self, xy: np.ndarray, t: float) -> np.ndarray:
        """Velocity (n, 2) m/s at points (n, 2) m, time t s."""
        vel = np.broadcast_to(self.mean + self.tide(t), xy.shape).copy()
        if len(self.kx):
            arg = np.outer(xy[:, 0], self.kx) + np.outer(xy[:, 1], self.ky) - self.w * t + self.phi
            c = np.cos(arg) * self.amp
            vel[:, 0] -= c @ self.ky
            vel[:, 1] += c @ self.kx
        return vel

    def velocity_at(self, xy: np.ndarray, times: np.ndarray) -> np.ndarray:
        """Velocity (n, 2) m/s at one point ``xy`` (2,) m over times (n,) s."""
        vel = self.mean + self.tide(times)
        if len(self.kx):
            arg = xy[0] * self.kx + xy[1] * self.ky - np.outer(times, self.w) + self.phi
            c = np.cos(arg) * self.amp
            vel = vel + np.column_stack([-(c @ self.ky), c @ self.kx])
        return vel


def _ar1(rng: np.random.Generator, n: int, step_s: float, correlation_s: float) -> np.ndarray:
    """Unit-variance AR(1) series of ``n`` values ``step_s`` apart with e-folding time ``correlation_s``."""
    rho = math.exp(-step_s / correlation_s) if correlation_s > 0 else 0.0
    eps = rng.standard_normal(n)
    out = np.empty(n)
    g = eps[0]
    scale = math.sqrt(1 - rho * rho)
    for i in range(n):
        g = rho * g + scale * eps[i] if i else g
        out[i] = g
    return out


def simulate(p: WorldParams, seed: int, progress: Progress | None = None) -> WorldFields:
    """Run the puff model for world ``p`` with ``seed``; arrays ready to write as FVCOM output."""
    say = progress or (lambda msg: None)
    rng = np.random.default_rng(seed)
    src = p.primary
    nodes, tri = graded_mesh((src.x_m, src.y_m), p.width_m, p.height_m, p.near_m, p.far_m,
                             p.near_radius_m, p.growth_m, rng)
    say(f"mesh: {len(nodes)} nodes, {len(tri)} triangles")
    rel = nodes - np.array([src.x_m, src.y_m])
    slope = np.array(p.bottom_slope_m_per_km) / 1000.0
    h = np.maximum(p.depth_m + rel @ slope, 1.0)
    n_layer = p.layers
    siglev = -np.arange(n_layer + 1) / n_layer
    siglay = -(np.arange(n_layer) + 0.5) / n_layer
    currents = Currents(p, rng)

    dt = p.release_interval_s
    n_steps = int(round((p.spin_up_s + p.duration_s) / dt))
    out_steps = np.arange(int(round(p.spin_up_s / dt)), n_steps + 1, int(round(p.output_interval_s / dt)))
    time_s = out_steps * dt
    max_age_steps = int(round(p.spin_up_s / dt))

    # puffs: one per source per step; released at the start of their step
    n_src = len(p.sources)
    release_step = np.repeat(np.arange(n_steps), n_src)
    which = np.tile(np.arange(n_src), n_steps)
    src_xy = np.array([[s.x_m, s.y_m] for s in p.sources])
    strength = np.array([s.strength for s in p.sources])
    burst = np.exp(p.pulsing * _ar1(rng, n_steps, dt, p.pulse_time_s) - 0.5 * p.pulsing**2)
    mass = strength[which] * np.repeat(burst, n_src) * dt
    vent_speed = np.linalg.norm(currents.velocity_at(src_xy[0], np.arange(n_steps) * dt), axis=1)
    speed_anom = (vent_speed - vent_speed.mean()) / (vent_speed.std() + 1e-12)
    wobble = _ar1(rng, n_steps, dt, p.pulse_time_s)
    offset = p.rise_variation_m * np.clip(0.7 * speed_anom + 0.7 * wobble, -2.5, 2.5)  # + = deeper
    depth_offset = np.repeat(offset, n_src)

    # random flight: puffs released within the same PARCEL_S share an eddy drift velocity. A parcel
    # leaves the vent with none (the young plume stays whole) and picks it up as an AR(1) process.
    parcel = (release_step * dt // PARCEL_S).astype(np.int64)
    n_parcel = int(parcel.max()) + 1
    parcel_birth = np.searchsorted(parcel, np.arange(n_parcel))          # first puff of each parcel
    birth_step = release_step[parcel_birth]
    rho = math.exp(-dt / p.eddy_time_s)
    kick = p.eddy_m_s * math.sqrt(1 - rho * rho)
    drift = np.zeros((n_parcel, 2))
    positions = np.zeros((len(release_step), 2))
    snapshots: list[tuple[np.ndarray, np.ndarray]] = []
    out_set = {int(s): j for j, s in enumerate(out_steps)}
    for step in range(n_steps + 1):
        t = step * dt
        born = release_step == step
        positions[born] = src_xy[which[born]]
        drift[birth_step == step] = 0.0
        if step in out_set:
            idx = np.flatnonzero((release_step <= step) & (step - release_step <= max_age_steps))
            snapshots.append((idx, positions[idx].copy()))
        if step == n_steps:
            break
        active = np.flatnonzero(release_step <= step)
        xy = positions[active]
        k1 = currents.velocity(xy, t)
        k2 = currents.velocity(xy + 0.5 * dt * k1, t + 0.5 * dt)
        positions[active] = xy + dt * (k2 + drift[parcel[active]])
        drift = rho * drift + kick * rng.standard_normal(drift.shape)
        if step % max(1, n_steps // 10) == 0:
            say(f"advecting puffs: {100 * step // n_steps}%")

    # vertical geometry: the layer's centre depth at each node, tilted
    layer_depth = p.depth_m - p.rise_height_m + rel @ (np.array(p.tilt_m_per_km) / 1000.0)
    sigma_z = p.thickness_m / 4.0
    n_class = 9
    spread = max(float(np.ptp(depth_offset)), 1e-9)
    cls_edges = np.linspace(depth_offset.min(), depth_offset.min() + spread, n_class + 1)
    cls = np.clip(np.searchsorted(cls_edges, depth_offset, side="right") - 1, 0, n_class - 1)
    cls_centre = 0.5 * (cls_edges[:-1] + cls_edges[1:])

    amplitude = p.tidal_elevation_m
    zeta = amplitude * np.cos(currents.omega * time_s + currents.phase)[:, None] * np.ones(len(nodes))[None, :]
    source_node = 0  # graded_mesh puts the refinement centre (the primary source) first
    raw = np.empty((len(time_s), n_layer, len(nodes)))
    for j, (idx, xy) in enumerate(snapshots):
        age = (out_steps[j] - release_step[idx]) * dt
        var = p.initial_radius_m**2 + 2.0 * p.diffusivity_m2_s * age
        d2 = ((nodes[:, None, 0] - xy[None, :, 0]) ** 2 + (nodes[:, None, 1] - xy[None, :, 1]) ** 2)
        fade = np.clip((max_age_steps * dt - age) / (FADE_FRACTION * max_age_steps * dt), 0.0, 1.0)
        horiz = np.exp(-0.5 * d2 / var[None, :]) * (fade * mass[idx] / (2 * math.pi * var))[None, :]
        onehot = np.zeros((len(idx), n_class))
        onehot[np.arange(len(idx)), cls[idx]] = 1.0
        per_class = horiz @ onehot                                      # (node, class)
        depth_k = (-siglay)[:, None] * (h + zeta[j])[None, :]            # (layer, node) below surface
        centre = layer_depth[None, :] + zeta[j][None, :] + cls_centre[:, None]   # (class, node)
        vert = np.exp(-0.5 * ((depth_k[None, :, :] - centre[:, None, :]) / sigma_z) ** 2)  # (class, layer, node)
        raw[j] = np.einsum("nc,ckn->kn", per_class, vert)
        say(f"concentration: record {j + 1}/{len(time_s)}")

    # the source: its node, in the layers within sigma_z / 2 of the layer centre, held at 100
    offset_src = np.abs(-siglay * h[source_node] - layer_depth[source_node])
    k_src = int(np.argmin(offset_src))
    core = np.flatnonzero(offset_src <= max(0.5 * sigma_z, offset_src[k_src]))
    ref = float(raw[:, :, source_node].max())
    dye = np.clip(100.0 * raw / ref, 0.0, 100.0)
    dye[dye < 1e-3] = 0.0
    dye[:, core, source_node] = 100.0

    centroid = nodes[tri].mean(axis=1)
    u = np.empty((len(time_s), len(tri)))
    v = np.empty_like(u)
    for j, t in enumerate(time_s):
        vel = currents.velocity(centroid, float(t))
        u[j], v[j] = vel[:, 0], vel[:, 1]
    return WorldFields(nodes, tri, h, siglay, siglev, time_s.astype(float), zeta, dye, u, v, source_node)
