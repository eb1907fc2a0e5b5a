"""Build the plume field a mission's ``[plume]`` table names: analytic, FVCOM file, or synthetic."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from autonomy.errors import UserError, did_you_mean
from sim.plume import AnalyticPlume, Blob, DeclaredSources, PlumeField

KINDS = ("analytic", "fvcom", "synthetic", "none")
BLOB_KEYS = {"x", "y", "depth", "peak", "sigma_xy", "sigma_z", "period_s", "pulse"}
ANALYTIC_KEYS = {"kind", "blobs", "max_depth", "drift", "tide_amplitude_m", "tide_period_s", "variable", "tilt",
                 "sources"}


def attach_world(mission: Any) -> PlumeField | None:
    """Build the simulator's plume world for a loaded mission (its ``[plume]`` table, folder,
    origin and seed) and attach it, unless already attached; returns it. Errors name the
    mission file and the key."""
    if not mission.plume_attached:
        field = build_world(mission.plume_section, mission.base_dir, (mission.frame.lat0, mission.frame.lon0),
                            mission.seed, mission.path)
        if field is not None:
            if isinstance(mission.plume_section.get("sources"), list):
                check_sources_detectable(mission, field)
            else:
                field = detectable_world_sources(mission, field)
                if getattr(mission, "vent_xy", None) is None:
                    check_source_reachable(mission, field)
        mission.attach_plume(field)
    return mission.plume()


def detectable_world_sources(mission: Any, field: Any) -> Any:
    """A synthetic world's own [[sources]] as true sources: the primary, and the others that
    reach ``plume_t`` (one the search cannot detect is a vent of the world, not scored)."""
    from sim.plume import peak_reading

    if not isinstance(field, DeclaredSources) or len(field.sources_xy) < 2:
        return field
    p = mission.search
    kept = [field.sources_xy[0]] + [
        (x, y) for x, y in field.sources_xy[1:]
        if peak_reading(field, x, y, (p.profile_min_depth, p.profile_max_depth), mission.safety.timeout_s) >= p.plume_t]
    return field if len(kept) == len(field.sources_xy) else DeclaredSources(field.base, kept)


def check_source_reachable(mission: Any, field: Any) -> None:
    """UserError when the field's own true source (what the run is scored against, when no
    ``[mission] vent`` or ``[plume] sources`` names one) lies outside the operating region by more
    than a success's reach, as for a declared source; the message names the key it came from."""
    src = getattr(field, "source_xy", None)
    if src is None:
        return
    x, y = src
    outside = _beyond_reach(mission, x, y)
    if outside is None:
        return
    section = mission.plume_section
    kind = section.get("kind", "analytic")
    key = next((k for k in ("source_xy", "source_at") if k in section), None)
    if key is None:
        key = "blobs[0] (the first blob is the true source)" if kind == "analytic" else \
            "the world's source (the file's nestsearch_source_x/_y, or the world's placement)"
    raise UserError(f"{mission.path}: [plume] {key}: the true source ({x:.0f}, {y:.0f}) lies "
                    f"{outside:.0f} m outside the operating region ([mission] region), where the "
                    "vehicle may not go; a source the search cannot reach cannot be scored")


def _beyond_reach(mission: Any, x: float, y: float) -> float | None:
    """How far (m) (x, y) lies outside the mission's operating region, when farther than a
    success's reach (2 x ``final_spacing``); None inside, within reach, or with no region."""
    region = getattr(mission, "region", None)
    if region is None:
        return None
    inside = region.distance_inside(x, y)  # negative outside
    return -inside if inside < -2.0 * mission.search.final_spacing else None


def check_sources_detectable(mission: Any, field: Any) -> None:
    """UserError naming ``[plume] sources[i]`` when a declared source lies outside the operating
    region by more than a success's reach (2 x ``final_spacing``), or never reaches ``plume_t``.

    A source is read over the profile depths every 10 min of the mission's timeout: one that
    stays below ``plume_t`` cannot be detected, so no search could be scored on it.
    """
    from sim.plume import peak_reading

    p = mission.search
    for n, (x, y) in enumerate(getattr(field, "sources_xy", None) or []):
        outside = _beyond_reach(mission, x, y)
        if outside is not None:
            raise UserError(f"{mission.path}: [plume] sources[{n}] = [{x:g}, {y:g}]: lies {outside:.0f} m "
                            "outside the operating region ([mission] region), where the vehicle may not go; "
                            "a source the search cannot reach cannot be scored")
        peak = peak_reading(field, x, y, (p.profile_min_depth, p.profile_max_depth), mission.safety.timeout_s)
        if not peak >= p.plume_t:
            seen = "no data" if peak == -math.inf else f"at most {peak:.2f}"
            raise UserError(f"{mission.path}: [plume] sources[{n}] = [{x:g}, {y:g}]: the plume there reads {seen} "
                            f"at {p.profile_min_depth:g}-{p.profile_max_depth:g} m over the first "
                            f"{mission.safety.timeout_s / 3600:g} h, below [search] plume_t = {p.plume_t:g}; "
                            "a source the search cannot detect cannot be scored")


def build_world(section: dict, base_dir: Path, origin_latlon: tuple[float, float], seed: int,
                mission_path: Path | str) -> PlumeField | None:
    """The field of a mission's ``[plume]`` table; every error starts with the mission file."""
    where = f"{mission_path}: [plume]"
    try:
        return load_plume(section, base_dir, origin_latlon, seed, where=where)
    except UserError as e:
        msg = str(e)
        if msg.startswith(str(mission_path)):
            raise
        if msg.startswith("[plume]"):
            raise UserError(f"{mission_path}: {msg}") from None
        raise UserError(f"{where}: {msg}") from None


def load_plume(section: dict, base_dir: Path, origin_latlon: tuple[float, float], seed: int,
               where: str = "[plume]") -> PlumeField | None:
    """The field for ``section`` (``kind`` picks the source); errors name ``where`` and the key."""
    kind = section.get("kind", "analytic")
    if kind not in KINDS:
        raise UserError(f"{where} kind: expected one of {', '.join(KINDS)}, got {kind!r}")
    if kind == "none":
        extra = sorted(set(section) - {"kind"})
        if extra:
            raise UserError(f"{where} {extra[0]}: a plume of kind \"none\" takes no other key (it has no field to "
                            f"set up); remove {', '.join(extra)} or choose another kind")
        return None
    declared = None
    if isinstance(section.get("sources"), list) or kind != "analytic" and "sources" in section:
        declared = declared_sources(section["sources"], where)
        section = {k: v for k, v in section.items() if k != "sources"}
    field: PlumeField
    if kind == "analytic":
        field = analytic_plume(section, where)
    elif kind == "fvcom":
        from sim.fvcom import open_fvcom_plume

        field = open_fvcom_plume(section, base_dir, origin_latlon)
    else:
        from sim.synth import synthetic_plume

        field = synthetic_plume(section, base_dir, origin_latlon, seed)
    return field if declared is None else DeclaredSources(field, declared)


def declared_sources(raw: Any, where: str = "[plume]") -> list[tuple[float, float]]:
    """``sources = [[x, y], ...]`` (local m, the first the primary) checked; UserError naming the key."""
    if not isinstance(raw, list) or not raw:
        raise UserError(f"{where} sources = {raw!r}: expected a list of [x, y] positions in local metres, "
                        "the first the primary source")
    out = []
    for n, pt in enumerate(raw):
        if (not isinstance(pt, list) or len(pt) != 2
                or not all(isinstance(a, (int, float)) and not isinstance(a, bool) and math.isfinite(a) for a in pt)):
            raise UserError(f"{where} sources[{n}] = {pt!r}: expected [x, y] in local metres")
        out.append((float(pt[0]), float(pt[1])))
    return out


def _num(v: Any, where: str, key: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise UserError(f"{where} {key}: expected a number, got {v!r}")
    return float(v)


def analytic_plume(section: dict, where: str = "[plume]") -> AnalyticPlume:
    """Gaussian blobs from ``blobs = [{x, y, depth, peak, sigma_xy, sigma_z}, ...]``; the first is
    the true source."""
    unknown = sorted(set(section) - ANALYTIC_KEYS)
    if unknown:
        raise UserError(f"{where} {unknown[0]}: unknown key for an analytic plume{did_you_mean(unknown[0], ANALYTIC_KEYS)}; "
                        f"known: {', '.join(sorted(ANALYTIC_KEYS))}")
    raw = section.get("blobs")
    if not isinstance(raw, list) or not raw or not all(isinstance(b, dict) for b in raw):
        raise UserError(f"{where} blobs: expected a list of tables {{x, y, depth, peak, sigma_xy, sigma_z}}")
    blobs = []
    for n, b in enumerate(raw):
        bad = sorted(set(b) - BLOB_KEYS)
        if bad:
            raise UserError(f"{where} blobs[{n}].{bad[0]}: unknown key{did_you_mean(bad[0], BLOB_KEYS)}; "
                            f"known: {', '.join(sorted(BLOB_KEYS))}")
        missing = sorted({"x", "y", "depth", "peak", "sigma_xy", "sigma_z"} - set(b))
        if missing:
            raise UserError(f"{where} blobs[{n}]: missing {', '.join(missing)}")
        vals = {k: _num(v, where, f"blobs[{n}].{k}") for k, v in b.items()}
        for k in ("sigma_xy", "sigma_z"):
            if vals[k] <= 0:
                raise UserError(f"{where} blobs[{n}].{k}: must be positive, got {vals[k]:g}")
        blobs.append(Blob(**vals))
    drift = section.get("drift", [0.0, 0.0])
    if not isinstance(drift, list) or len(drift) != 2:
        raise UserError(f"{where} drift: expected [east, north] in m/s")
    tilt = section.get("tilt", [0.0, 0.0])
    if not isinstance(tilt, list) or len(tilt) != 2:
        raise UserError(f"{where} tilt: expected [dz/dx, dz/dy] (m of depth per m east, per m north)")
    n_sources = section.get("sources", 1)
    if isinstance(n_sources, bool) or not isinstance(n_sources, int) or not 1 <= n_sources <= len(blobs):
        raise UserError(f"{where} sources: expected how many of the first blobs are sources (1..{len(blobs)}), "
                        f"or a list of [x, y] positions, got {n_sources!r}")
    period = _num(section.get("tide_period_s", 44714.0), where, "tide_period_s")
    if period <= 0:
        raise UserError(f"{where} tide_period_s: must be a positive number of seconds, got {period:g}")
    return AnalyticPlume(
        blobs, tilt=(_num(tilt[0], where, "tilt"), _num(tilt[1], where, "tilt")), n_sources=n_sources, max_depth=_num(section.get("max_depth", math.inf), where, "max_depth") if "max_depth" in section else math.inf,
        drift=(_num(drift[0], where, "drift"), _num(drift[1], where, "drift")),
        tide_amplitude_m=_num(section.get("tide_amplitude_m", 0.0), where, "tide_amplitude_m"),
        tide_period_s=period,
        variable=str(section.get("variable", "DYE")))


def coverage_warning(mission: Any, plume: PlumeField | None, n: int = 25) -> str | None:
    """A warning when ``plume`` has no data anywhere over the mission's region (or, without a
    region, within 1 km of the start) at the survey depths at t = 0; it says where the data lies.
    None when some of the area has data."""
    if plume is None:
        return None
    import numpy as np

    if mission.region is not None:
        xs = [p[0] for p in mission.region.vertices]
        ys = [p[1] for p in mission.region.vertices]
        x0, x1, y0, y1 = min(xs), max(xs), min(ys), max(ys)
    else:
        (sx, sy), r = mission.start, 1000.0
        x0, x1, y0, y1 = sx - r, sx + r, sy - r, sy + r
    gx, gy, gz = np.meshgrid(np.linspace(x0, x1, n), np.linspace(y0, y1, n),
                             np.linspace(mission.search.profile_min_depth, mission.search.profile_max_depth, 5))
    vals = np.asarray(plume.sample(np.zeros(gx.size), gx.ravel(), gy.ravel(), gz.ravel()), dtype=float)
    if np.isfinite(vals).any():
        return None
    where = "nowhere near it"
    advice = "Check [mission] origin and the [plume] placement (source_at, scale_xy)"
    other = getattr(plume, "unused_lonlat_extent", None)
    if other is not None:  # x/y placed the mesh: would the file's own lon/lat have put it here?
        from autonomy.geo import wrap_longitude

        lat, lon = mission.frame.to_geodetic(np.array([x0, x1, x0, x1]), np.array([y0, y0, y1, y1]))
        lon = wrap_longitude(lon)
        if other[0] <= float(np.max(lon)) and float(np.min(lon)) <= other[1] \
                and other[2] <= float(np.max(lat)) and float(np.min(lat)) <= other[3]:
            advice = ("The file's x/y placed the mesh, but its lon/lat reach the operating region: its x/y are "
                      "not this mission's metres. Set [plume] coordinates = \"lonlat\"")
    nodes = getattr(plume, "node_xy", None)
    if nodes is not None and len(nodes):
        nx, ny = np.asarray(nodes)[:, 0], np.asarray(nodes)[:, 1]
        if nx.min() <= x1 and nx.max() >= x0 and ny.min() <= y1 and ny.max() >= y0:
            s = mission.search
            advice = (f"The mesh reaches the region, so the values are missing in depth or time (none at "
                      f"{s.profile_min_depth:g}-{s.profile_max_depth:g} m depth at the mission's start). Check the "
                      "file's h, siglay and zeta, [plume] flatten_depth_m and time_offset_s")
        extent = getattr(plume, "data_lonlat_extent", None)
        if extent is None:
            lat, lon = mission.frame.to_geodetic([nx.min(), nx.max()], [ny.min(), ny.max()])
            extent = (float(lon[0]), float(lon[1]), float(lat[0]), float(lat[1]))
        where = (f"in x {nx.min() / 1000:.1f}..{nx.max() / 1000:.1f} km, y {ny.min() / 1000:.1f}..{ny.max() / 1000:.1f} km "
                 f"of the mission frame (lat {extent[2]:.4f}..{extent[3]:.4f}, lon {extent[0]:.4f}..{extent[1]:.4f})")
    return (f"{mission.path}: [plume]: the plume has no data over the operating region (x {x0:.0f}..{x1:.0f} m, "
            f"y {y0:.0f}..{y1:.0f} m) at the survey depths; its data lies {where}. {advice}")
