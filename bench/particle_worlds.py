"""A second, independent family of plume worlds: Lagrangian particles, written as FVCOM output.

    python bench/particle_worlds.py [--worlds 40] [--seed 1] [--strategies robust,nested]
                                    [--out DIR] [--json PATH.json] [--workers 2] [--mission M.toml]

The world family of ``nestsearch bench --family`` is drawn from ``synth``'s puff model, the model
the robust tree was built on. This script checks how the trees generalise to worlds built another
way: each world releases particles from its vent (and 0-2 weaker decoys) and carries them with a
mean current, an M2 tidal ellipse and a slowly wandering current (an Ornstein-Uhlenbeck velocity,
not travelling modes), spread by a random walk at a fixed horizontal diffusivity; each particle
keeps its own offset from a neutral layer that may tilt. The dye is a kernel density of the
particles on a 20 m triangular mesh, 7 m deep with 9 sigma layers (the depth the issue's twelve
outside worlds had), every 10 min, and is written with FVCOM's own layout (``nv``, ``siglay``,
``h``, ``zeta``, ``Itime``/``Itime2``, the current as ``u``/``v`` and ``ua``/``va``, ``DYE``). A
mission per world (trees/chesapeake_2019.toml's settings, the world's start, the vent as ``[plume]
sources``) is flown by each strategy through the ordinary ``kind = "fvcom"`` reader, and scored as
the bench scores a row. Progress on stderr; the table on stdout.

What is drawn (uniform unless said): the vent in the region's middle half; the start 300-1000 m
from it on any bearing; mean current 0-0.05 m/s, tide 0-0.1 m/s (minor/major 0-0.5, any phase),
wandering current 0-0.05 m/s rms with a 0.5-2 h memory; the layer 1.5-5.2 m deep, 0.4-1.0 m
thick (sd), tilted 0-3 m/km; the vent's radius 10-60 m (log-uniform); horizontal diffusivity
0.05-1 m^2/s (log-uniform); release bursts 0-1 (log-normal sd); 0-2 decoys at 0.3-0.9 of the
vent's release rate, half of them between the start and the vent.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import multiprocessing as mp
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
BASE_MISSION = ROOT / "trees" / "chesapeake_2019.toml"

REGION_M = 1500.0        #: the mission's square region side (m)
MESH_STEP_M = 20.0       #: node spacing of the mesh (m)
MESH_PAD_M = 100.0       #: the mesh reaches this far beyond the region (m)
DEPTH_M = 7.0            #: water depth (m)
LAYERS = 9               #: sigma layers
RECORD_S = 600.0         #: output interval (s)
SPIN_UP_S = 4 * 3600.0   #: particles released this long before the first record (s)
DURATION_S = 6 * 3600.0  #: records span (s): a 3.5 h mission and the way home
STEP_S = 30.0            #: particle time step (s)
RELEASE_S = 4.0          #: one vent particle per this many seconds (s)
KERNEL_M = 14.0          #: horizontal kernel of the density (sd, m)
KERNEL_Z_M = 0.35        #: vertical kernel of the density (sd, m)
VENT_READING = 100.0     #: the vent's time-mean reading at its layer, after scaling
M2_S = 44714.16          #: M2 tidal period (s)
#: node coordinates (m) along each axis of the square mesh
AXIS_M = np.arange(-MESH_PAD_M, REGION_M + MESH_PAD_M + 0.1, MESH_STEP_M)
#: depth (m) of each sigma layer's centre (the seabed is flat and the surface still)
LAYER_DEPTH_M = DEPTH_M * (np.arange(LAYERS) + 0.5) / LAYERS
MODEL_VERSION = "2"      #: part of a world's cache name: a changed model regenerates its worlds


@dataclass(frozen=True)
class ParticleWorld:
    """One world's draw: positions in local metres, speeds in m/s, depths in m."""

    index: int
    vent: tuple[float, float]
    start: tuple[float, float]
    mean_current: tuple[float, float]
    tide_major: tuple[float, float]
    tide_minor_ratio: float
    tide_phase_rad: float
    wander_m_s: float
    wander_time_s: float
    layer_depth_m: float
    layer_sd_m: float
    tilt: tuple[float, float]
    radius_m: float
    diffusivity_m2_s: float
    pulsing: float
    decoys: tuple[tuple[float, float, float], ...]
    seed: int


def _bearing(rng: np.random.Generator, speed: float) -> tuple[float, float]:
    a = rng.uniform(0, 2 * math.pi)
    return speed * math.cos(a), speed * math.sin(a)


def draw_world(index: int, seed: int) -> ParticleWorld:
    """World ``index`` of family ``seed`` (``numpy.random.SeedSequence(seed)``'s index-th child)."""
    child = np.random.SeedSequence(seed).spawn(index + 1)[index]
    rng = np.random.default_rng(child)
    vent = (rng.uniform(0.25, 0.75) * REGION_M, rng.uniform(0.25, 0.75) * REGION_M)
    while True:
        d, a = rng.uniform(300, 1000), rng.uniform(0, 2 * math.pi)
        start = (vent[0] + d * math.cos(a), vent[1] + d * math.sin(a))
        if all(50 <= c <= REGION_M - 50 for c in start):
            break
    decoys: list[tuple[float, float, float]] = []
    for _ in range(int(rng.integers(0, 3))):
        strength = rng.uniform(0.3, 0.9)
        for _try in range(100):
            if rng.uniform() < 0.5:
                f = rng.uniform(0.25, 0.75)
                across = rng.uniform(-60, 60)
                ux, uy = (start[0] - vent[0]) / d, (start[1] - vent[1]) / d
                p = (vent[0] + f * d * ux - across * uy, vent[1] + f * d * uy + across * ux)
            else:
                p = (rng.uniform(0, REGION_M), rng.uniform(0, REGION_M))
            others = [vent] + [(x, y) for x, y, _ in decoys]
            if all(math.dist(p, o) >= 150 for o in others):
                decoys.append((p[0], p[1], strength))
                break
    return ParticleWorld(
        index=index, vent=vent, start=start,
        mean_current=_bearing(rng, rng.uniform(0, 0.05)),
        tide_major=_bearing(rng, rng.uniform(0, 0.1)), tide_minor_ratio=rng.uniform(0, 0.5),
        tide_phase_rad=rng.uniform(0, 2 * math.pi),
        wander_m_s=rng.uniform(0, 0.05), wander_time_s=rng.uniform(1800, 7200),
        layer_depth_m=rng.uniform(1.5, 5.2), layer_sd_m=rng.uniform(0.4, 1.0),
        tilt=_bearing(rng, rng.uniform(0, 3) / 1000.0),
        radius_m=float(np.exp(rng.uniform(math.log(10), math.log(60)))),
        diffusivity_m2_s=float(np.exp(rng.uniform(math.log(0.05), math.log(1.0)))),
        pulsing=rng.uniform(0, 1), decoys=tuple(decoys), seed=int(rng.integers(2**31)))


def _current(w: ParticleWorld, t: float, wander: np.ndarray) -> np.ndarray:
    """The (uniform) current at time t (s after the first record): mean + tide + wander (m/s)."""
    ph = 2 * math.pi * t / M2_S + w.tide_phase_rad
    major = np.array(w.tide_major)
    minor = w.tide_minor_ratio * np.array([-major[1], major[0]])
    return np.array(w.mean_current) + major * math.cos(ph) + minor * math.sin(ph) + wander


def _neutral_depth(w: ParticleWorld, xy: np.ndarray) -> np.ndarray:
    """The layer's depth (m) at points xy: the vent's, deepening along the tilt."""
    return w.layer_depth_m + (xy - np.array(w.vent)) @ np.array(w.tilt)


def mesh() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Node x, y (m) of the square mesh and its triangles (0-based node indices, (n, 3))."""
    n = len(AXIS_M)
    gx, gy = np.meshgrid(AXIS_M, AXIS_M)
    idx = np.arange(n * n).reshape(n, n)
    a, b, c, d = idx[:-1, :-1], idx[:-1, 1:], idx[1:, :-1], idx[1:, 1:]
    tris = np.concatenate([np.stack([a, b, d], -1).reshape(-1, 3), np.stack([a, d, c], -1).reshape(-1, 3)])
    return gx.ravel(), gy.ravel(), tris


def simulate(w: ParticleWorld) -> tuple[np.ndarray, np.ndarray]:
    """The dye on the mesh, (time, siglay, node), scaled so the vent reads ``VENT_READING`` on
    average over the records at its layer, and the current at each record, (time, 2) m/s."""
    from scipy.ndimage import gaussian_filter

    rng = np.random.default_rng(w.seed)
    sources = [(w.vent[0], w.vent[1], 1.0)] + list(w.decoys)
    edges = np.concatenate([AXIS_M - MESH_STEP_M / 2, [AXIS_M[-1] + MESH_STEP_M / 2]])
    n_rec = int(DURATION_S / RECORD_S) + 1
    dye = np.zeros((n_rec, LAYERS, len(AXIS_M), len(AXIS_M)))
    currents = np.zeros((n_rec, 2))
    pos = np.zeros((0, 2))
    dz = np.zeros(0)          # each particle's offset from the neutral depth (m)
    weight = np.zeros(0)
    wander = np.zeros(2)
    burst = 0.0
    steps = int((SPIN_UP_S + DURATION_S) / STEP_S)
    per_step = STEP_S / RELEASE_S
    for k in range(steps + 1):
        t = k * STEP_S - SPIN_UP_S
        # bursts: a log-normal release rate with a 1 h memory
        burst += -burst * STEP_S / 3600.0 + math.sqrt(2 * STEP_S / 3600.0) * rng.normal()
        rate = math.exp(w.pulsing * burst - w.pulsing ** 2 / 2)
        new = []
        for sx, sy, strength in sources:
            n = rng.poisson(per_step * rate)
            if n:
                p = np.array([sx, sy]) + rng.normal(0, w.radius_m, (n, 2))
                new.append((p, np.full(n, strength)))
        if new:
            pos = np.concatenate([pos] + [p for p, _ in new])
            weight = np.concatenate([weight] + [s for _, s in new])
            dz = np.concatenate([dz, rng.normal(0, w.layer_sd_m, sum(len(s) for _, s in new))])
        if w.wander_m_s > 0:
            a = STEP_S / w.wander_time_s
            wander = wander * (1 - a) + w.wander_m_s * math.sqrt(2 * a) * rng.normal(size=2)
        flow = _current(w, t, wander)
        pos += flow * STEP_S
        pos += rng.normal(0, math.sqrt(2 * w.diffusivity_m2_s * STEP_S), pos.shape)
        keep = (np.abs(pos - REGION_M / 2) < REGION_M).all(axis=1)   # far out of the mesh: dropped
        pos, dz, weight = pos[keep], dz[keep], weight[keep]
        if t >= 0 and abs(t / RECORD_S - round(t / RECORD_S)) < 1e-9:
            r = int(round(t / RECORD_S))
            currents[r] = flow
            z = _neutral_depth(w, pos) + dz
            for j, zc in enumerate(LAYER_DEPTH_M):
                wz = weight * np.exp(-0.5 * ((z - zc) / KERNEL_Z_M) ** 2)
                h, _, _ = np.histogram2d(pos[:, 1], pos[:, 0], bins=(edges, edges), weights=wz)
                dye[r, j] = gaussian_filter(h, KERNEL_M / MESH_STEP_M, mode="constant")
    i = int(np.argmin(np.abs(AXIS_M - w.vent[1]))) * len(AXIS_M) + int(np.argmin(np.abs(AXIS_M - w.vent[0])))
    j = int(np.argmin(np.abs(LAYER_DEPTH_M - w.layer_depth_m)))
    flat = dye.reshape(n_rec, LAYERS, -1)
    scale = VENT_READING / max(float(flat[:, j, i].mean()), 1e-12)
    return (flat * scale).astype(np.float32), currents


def write_fvcom(path: Path, dye: np.ndarray, currents: np.ndarray) -> None:
    """Write ``dye`` (time, siglay, node) and the uniform ``currents`` (time, 2) m/s with FVCOM's
    layout: x/y (m), nv (1-based, (3, nele)), siglay (siglay, node), h, zeta, Itime/Itime2 (MJD
    days, ms), float ``time``, u/v (time, siglay, nele) and ua/va (time, nele)."""
    import netCDF4

    x, y, tris = mesh()
    n_rec = dye.shape[0]
    with netCDF4.Dataset(path, "w") as ds:
        ds.createDimension("node", len(x))
        ds.createDimension("nele", len(tris))
        ds.createDimension("siglay", LAYERS)
        ds.createDimension("three", 3)
        ds.createDimension("time", None)
        ds.source = "nestsearch bench/particle_worlds.py (Lagrangian particles)"
        for name, values in (("x", x), ("y", y)):
            v = ds.createVariable(name, "f4", ("node",))
            v.units = "meters"
            v[:] = values
        ds.createVariable("lon", "f4", ("node",))[:] = np.zeros_like(x)
        ds.createVariable("lat", "f4", ("node",))[:] = np.zeros_like(x)
        ds.createVariable("nv", "i4", ("three", "nele"))[:] = (tris + 1).T
        ds.createVariable("h", "f4", ("node",))[:] = np.full(len(x), DEPTH_M)
        sig = -LAYER_DEPTH_M / DEPTH_M
        ds.createVariable("siglay", "f4", ("siglay", "node"))[:] = np.repeat(sig[:, None], len(x), 1)
        t_days = np.arange(n_rec) * RECORD_S / 86400.0
        mjd0 = 58640.5   # 2019-06-04T12:00Z
        tv = ds.createVariable("time", "f4", ("time",))
        tv.units = "days since 1858-11-17 00:00:00"
        tv[:] = mjd0 + t_days
        ds.createVariable("Itime", "i4", ("time",))[:] = np.floor(mjd0 + t_days).astype(int)
        ds.createVariable("Itime2", "i4", ("time",))[:] = np.round(((mjd0 + t_days) % 1) * 86400000).astype(int)
        ds.createVariable("zeta", "f4", ("time", "node"))[:] = np.zeros((n_rec, len(x)))
        for name, k in (("u", 0), ("v", 1)):
            cv = ds.createVariable(name, "f4", ("time", "siglay", "nele"))
            cv.units = "meters s-1"
            cv[:] = np.broadcast_to(currents[:, k, None, None], (n_rec, LAYERS, len(tris)))
            ds.createVariable(name + "a", "f4", ("time", "nele"))[:] = np.broadcast_to(
                currents[:, k, None], (n_rec, len(tris)))
        dv = ds.createVariable("DYE", "f4", ("time", "siglay", "node"))
        dv.units = "1"
        dv[:] = dye


def write_mission(path: Path, w: ParticleWorld, plume_file: Path, base: Path = BASE_MISSION) -> None:
    """The base mission's settings (all but its ``[plume]``, which must come last) with this world's
    start and its plume (the vent named as its source)."""
    text = base.read_text()
    head = text[: text.index("[plume]")]
    lines = [f"start = [{w.start[0]:.1f}, {w.start[1]:.1f}]" if ln.startswith("start =") else ln
             for ln in head.splitlines()]
    lines = [ln for ln in lines if not ln.startswith("#")]
    lines += ["[plume]", 'kind = "fvcom"', f'file = "{plume_file.name}"', 'variable = "DYE"',
              'time_outside = "clamp"', f"sources = [[{w.vent[0]:.2f}, {w.vent[1]:.2f}]]", ""]
    path.write_text("\n".join(lines))


def build(w: ParticleWorld, out: Path, base: Path = BASE_MISSION, tag_suffix: str = "") -> tuple[Path, Path]:
    """Generate world ``w`` under ``out`` (kept: a second run reuses it); its mission and its
    FVCOM file."""
    digest = hashlib.sha1((MODEL_VERSION + json.dumps(asdict(w))).encode()).hexdigest()[:10]
    tag = f"pw-{w.index:03d}-{digest}"
    nc, toml = out / f"{tag}.nc", out / f"{tag}{tag_suffix}.toml"
    if not nc.exists():
        tmp = nc.with_suffix(".tmp")
        write_fvcom(tmp, *simulate(w))
        tmp.rename(nc)
    write_mission(toml, w, nc, base)
    return toml, nc


def fly(job: tuple[str, str, str, list[tuple[float, float]]]) -> dict:
    """Fly one strategy in one world's mission and score it as the bench does."""
    mission_path, strategy, tree, decoys = job
    from autonomy.benchmark import score_row
    from autonomy.config import load_mission
    from autonomy.mission import run_mission
    from sim.worlds import attach_world

    t0 = time.perf_counter()
    m = load_mission(mission_path)
    attach_world(m)
    try:
        s = run_mission(m, tree_path=tree)
    except Exception as e:  # noqa: BLE001 -- a crash is a failed row
        return {"mission": mission_path, "strategy": strategy, "success": False,
                "failure_class": "crashed", "error": f"{type(e).__name__}: {e}"}
    row = score_row(s, m, 2 * m.search.final_spacing, decoys, t0)
    row.update({"mission": mission_path, "strategy": strategy})
    return row


def time_mean_top_offset(nc: Path, w: ParticleWorld, until_s: float, depths: tuple[float, float]) -> float:
    """How far (m) the dye's time-mean top (over the records up to ``until_s``, the layers within
    ``depths`` m, the nodes inside the region) lies from the vent."""
    import netCDF4

    with netCDF4.Dataset(nc) as ds:
        x, y = np.asarray(ds["x"][:]), np.asarray(ds["y"][:])
        n = int(until_s // RECORD_S) + 1
        mean = np.asarray(ds["DYE"][:n]).mean(axis=0)
    keep_z = (LAYER_DEPTH_M >= depths[0]) & (LAYER_DEPTH_M <= depths[1])
    inside = (x >= 0) & (x <= REGION_M) & (y >= 0) & (y <= REGION_M)
    mean = np.where(keep_z[:, None] & inside[None, :], mean, -np.inf)
    node = int(np.unravel_index(int(np.argmax(mean)), mean.shape)[1])
    return math.dist((float(x[node]), float(y[node])), w.vent)


def _table(rows: list[dict], strategies: list[str], radius_m: float) -> str:
    """Success, median error and failure classes per strategy, and success where the vent lies
    at the time-mean top and elsewhere."""
    out = ["| strategy | success | median error (m) | vent at the top / elsewhere | failure classes |",
           "|---|---|---|---|---|"]
    for s in strategies:
        mine = [r for r in rows if r["strategy"] == s]
        ok = sum(r["success"] for r in mine)
        err = [r["error_m"] for r in mine if r.get("error_m") is not None]
        at = [r for r in mine if r["field_top_offset_m"] <= radius_m]
        away = [r for r in mine if r["field_top_offset_m"] > radius_m]
        classes: dict[str, int] = {}
        for r in mine:
            classes[r["failure_class"]] = classes.get(r["failure_class"], 0) + 1
        med = f"{np.median(err):.1f}" if err else "-"
        split = (f"{sum(r['success'] for r in at)}/{len(at)} / {sum(r['success'] for r in away)}/{len(away)}")
        out.append(f"| {s} | {ok}/{len(mine)} ({100 * ok / max(len(mine), 1):.0f} %) | {med} | {split} | "
                   + ", ".join(f"{c} {n}" for c, n in sorted(classes.items(), key=lambda kv: -kv[1])) + " |")
    return "\n".join(out)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--worlds", type=int, default=40)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--strategies", default="robust,nested")
    ap.add_argument("--out", default=str(Path.home() / ".cache" / "nestsearch" / "particle_worlds"))
    ap.add_argument("--json", default=None)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--mission", default=str(BASE_MISSION),
                    help="base mission .toml: its settings, all but [plume] (which must come last)")
    a = ap.parse_args()
    from autonomy.benchmark import strategy_tree
    from autonomy.config import load_mission
    from autonomy.errors import UserError

    if a.worlds < 1 or a.workers < 1:
        ap.error("--worlds and --workers must be at least 1")
    strategies = [s for s in a.strategies.split(",") if s]
    try:
        trees = {s: str(strategy_tree(s)) for s in strategies}
        base = Path(a.mission).resolve()
        settings = load_mission(str(base))
    except UserError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    radius = 2 * settings.search.final_spacing
    depths = (settings.search.profile_min_depth, settings.search.profile_max_depth)
    out = Path(a.out) / f"seed{a.seed}"
    out.mkdir(parents=True, exist_ok=True)
    worlds = [draw_world(i, a.seed) for i in range(a.worlds)]
    jobs, offsets = [], {}
    t0 = time.perf_counter()
    with mp.Pool(a.workers) as pool:
        for k, (toml, nc) in enumerate(pool.imap(_build_job, [(w, out, base) for w in worlds])):
            offsets[str(toml)] = time_mean_top_offset(nc, worlds[k], settings.safety.timeout_s, depths)
            print(f"world {k + 1}/{len(worlds)} ready ({time.perf_counter() - t0:.0f} s)", file=sys.stderr)
            decoys = [(x, y) for x, y, _ in worlds[k].decoys]
            jobs += [(str(toml), s, trees[s], decoys) for s in strategies]
        rows = []
        for k, row in enumerate(pool.imap(fly, jobs)):
            row["world"] = int(Path(row["mission"]).name[3:6])
            row["field_top_offset_m"] = round(offsets[row["mission"]], 1)
            rows.append(row)
            print(f"mission {k + 1}/{len(jobs)}: world {row['world']} {row['strategy']} {row['failure_class']}"
                  f" ({time.perf_counter() - t0:.0f} s)", file=sys.stderr)
    print(_table(rows, strategies, radius))
    if a.json:
        Path(a.json).write_text(json.dumps({"seed": a.seed, "worlds": [asdict(w) for w in worlds],
                                            "missions": rows}, indent=1, default=str))
    return 0


def _build_job(job: tuple[ParticleWorld, Path, Path]) -> tuple[Path, Path]:
    w, out, base = job
    return build(w, out, base, "" if base == BASE_MISSION.resolve() else f"-{base.stem}")


if __name__ == "__main__":
    sys.exit(main())
