"""Build the plume field a mission's ``[plume]`` table names: analytic, FVCOM file, or synthetic."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from autonomy.errors import UserError
from sim.plume import AnalyticPlume, Blob, DeclaredSources, PlumeField

KINDS = ("analytic", "fvcom", "synthetic", "none")
BLOB_KEYS = {"x", "y", "depth", "peak", "sigma_xy", "sigma_z", "period_s", "pulse"}
ANALYTIC_KEYS = {"kind", "blobs", "max_depth", "drift", "tide_amplitude_m", "tide_period_s", "variable", "tilt",
                 "sources"}


def load_plume(section: dict, base_dir: Path, origin_latlon: tuple[float, float], seed: int,
               where: str = "[plume]") -> PlumeField | None:
    """The field for ``section`` (``kind`` picks the source); errors name ``where`` and the key."""
    kind = section.get("kind", "analytic")
    if kind not in KINDS:
        raise UserError(f"{where} kind: expected one of {', '.join(KINDS)}, got {kind!r}")
    if kind == "none":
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
        raise UserError(f"{where} {unknown[0]}: unknown key for an analytic plume; "
                        f"known: {', '.join(sorted(ANALYTIC_KEYS))}")
    raw = section.get("blobs")
    if not isinstance(raw, list) or not raw or not all(isinstance(b, dict) for b in raw):
        raise UserError(f"{where} blobs: expected a list of tables {{x, y, depth, peak, sigma_xy, sigma_z}}")
    blobs = []
    for n, b in enumerate(raw):
        bad = sorted(set(b) - BLOB_KEYS)
        if bad:
            raise UserError(f"{where} blobs[{n}].{bad[0]}: unknown key; known: {', '.join(sorted(BLOB_KEYS))}")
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
    return AnalyticPlume(
        blobs, tilt=(_num(tilt[0], where, "tilt"), _num(tilt[1], where, "tilt")), n_sources=n_sources, max_depth=_num(section.get("max_depth", math.inf), where, "max_depth") if "max_depth" in section else math.inf,
        drift=(_num(drift[0], where, "drift"), _num(drift[1], where, "drift")),
        tide_amplitude_m=_num(section.get("tide_amplitude_m", 0.0), where, "tide_amplitude_m"),
        tide_period_s=_num(section.get("tide_period_s", 44714.0), where, "tide_period_s"),
        variable=str(section.get("variable", "DYE")))
