"""Study: does a transport model fitted to a mission's readings place the source better than the
robust tree's top estimate? (docs/robust-search-log.md, "Tried and dropped"; the answer so far is no.)

    python bench/study_transport_fit.py [--seed 1] [--worlds 40] [--window-s S] [--along-current]
    python bench/study_transport_fit.py --seed 1 --profiles 5,8,23,25

Flies the robust tree in each world of the family (trees/world_family.toml, seed ``--seed``, two
processes), then fits a steady puff stream to the readings taken at the final survey's depth within
300 m of the tree's estimate (those of the last ``--window-s`` seconds before localizing, when
given) and prints, per world and in total, how far each estimate lies from the nearest true
source and how many lie within 50 m. Progress on stderr.

The model: a source of radius R releasing puffs that drift at v and grow with diffusivity K,

    C(p) = b + A * sum_k exp(-|p - s - v a_k|^2 / (2 w_k^2)) / w_k^2,   w_k^2 = R^2 + 2 K a_k

over puff ages a_k up to 6 h, with source s (m), drift v (m/s), R (m), K (m^2/s), amplitude A and
background b. Without a drift it is a dome centred on s; with one, a trail whose head is at s. The
drift is fitted (``--along-current``: only its speed, along the measured mean current), since the
water at the vehicle need not be the water carrying the plume.

``--profiles`` prints instead, for the worlds named, the plume's time-mean over the mission along
the mean current's axis through the vent, at the depth of its top: where the vent sits on the trail.
"""

from __future__ import annotations

import argparse
import math
import multiprocessing as mp
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
FAMILY = str(ROOT / "trees" / "world_family.toml")


@dataclass(frozen=True)
class PlumeFit:
    """A fitted puff stream: source (m), drift (m/s), radius R (m), diffusivity K (m^2/s), and
    the fraction of the readings' variance it explains."""

    x: float
    y: float
    drift: tuple[float, float]
    radius_m: float
    diffusivity_m2_s: float
    explained: float


#: puff ages (s) the model sums over: a steady stream of up to 6 h old puffs
AGES_S = np.linspace(0.0, 21600.0, 49)


def puff_stream(theta: np.ndarray, xy: np.ndarray, ages: np.ndarray = AGES_S) -> np.ndarray:
    """The model's concentration at points ``xy`` (n, 2) for parameters ``theta`` =
    (sx, sy, log A, log R, log K, vx, vy, b)."""
    sx, sy, log_a, log_r, log_k, vx, vy, b = theta
    w2 = math.exp(2 * log_r) + 2.0 * math.exp(log_k) * ages                     # (k,)
    cx = sx + vx * ages
    cy = sy + vy * ages
    d2 = (xy[:, 0:1] - cx[None, :]) ** 2 + (xy[:, 1:2] - cy[None, :]) ** 2       # (n, k)
    return b + math.exp(log_a) * (np.exp(-0.5 * d2 / w2[None, :]) / w2[None, :]).sum(axis=1)


def fit_plume(xy: np.ndarray, values: np.ndarray, guess: tuple[float, float],
              up_current: tuple[float, float] | None = None, max_points: int = 1500,
              search_m: float = 300.0, along_current: bool = False, ages: np.ndarray = AGES_S) -> PlumeFit | None:
    """Fit :func:`puff_stream` to readings ``values`` at ``xy`` (m), starting from ``guess`` (the
    top's estimate) and from points ``up_current`` of it and down (unit vector, optional); None
    when there are too few readings or no fit converges. The source stays within ``search_m`` of
    ``guess``; at most ``max_points`` readings (evenly strided) are used."""
    ok = np.isfinite(values) & np.all(np.isfinite(xy), axis=1)
    xy, values = xy[ok], values[ok]
    if len(values) < 50 or float(np.ptp(values)) <= 0:
        return None
    stride = max(1, len(values) // max_points)
    xy, values = xy[::stride], values[::stride]
    scale = float(np.percentile(values, 99)) or 1.0
    v = values / scale
    gx, gy = guess
    lo = [gx - search_m, gy - search_m, -30.0, math.log(5.0), math.log(1e-4), -0.05, -0.05, -0.5]
    hi = [gx + search_m, gy + search_m, 30.0, math.log(400.0), math.log(10.0), 0.05, 0.05, 1.0]
    starts = [(gx, gy)]
    if up_current is not None:
        starts += [(gx + 100.0 * up_current[0], gy + 100.0 * up_current[1]),
                   (gx - 60.0 * up_current[0], gy - 60.0 * up_current[1])]
    drift0 = (0.0, 0.0) if up_current is None else (-0.005 * up_current[0], -0.005 * up_current[1])
    down = None if not along_current or up_current is None else (-up_current[0], -up_current[1])
    best = None
    for sx, sy in starts:
        theta = np.array([sx, sy, 0.0, math.log(50.0), math.log(0.05), *drift0, float(np.percentile(v, 5))])
        peak = float(puff_stream(theta, np.array([[sx, sy]]))[0] - theta[-1])
        theta[2] = math.log(max(1e-12, (1.0 - theta[-1]) / peak)) if peak > 0 else 0.0
        theta = np.clip(theta, np.array(lo) + 1e-9, np.array(hi) - 1e-9)
        try:
            res = _solve(theta, np.array(lo), np.array(hi), xy, v, ages, down)
        except (ValueError, np.linalg.LinAlgError):
            continue
        if best is None or res.cost < best.cost:
            best = res
    if best is None:
        return None
    th = best.x
    resid = puff_stream(th, xy, ages) - v
    explained = 1.0 - float(np.var(resid)) / float(np.var(v) or 1.0)
    return PlumeFit(float(th[0]), float(th[1]), (float(th[5]), float(th[6])), float(math.exp(th[3])),
                    float(math.exp(th[4])), explained)


def _solve(theta: np.ndarray, lo: np.ndarray, hi: np.ndarray, xy: np.ndarray, v: np.ndarray, ages: np.ndarray,
           down: tuple[float, float] | None):
    """One robust least-squares fit from ``theta``; with ``down`` (unit vector) the drift is only a
    speed along it. The result's ``x`` is always the full parameter vector."""
    from scipy.optimize import least_squares

    if down is None:
        return least_squares(lambda th: puff_stream(th, xy, ages) - v, theta, bounds=(lo, hi), loss="soft_l1",
                             f_scale=0.1, max_nfev=200)

    def full(q: np.ndarray) -> np.ndarray:
        return np.array([*q[:5], q[5] * down[0], q[5] * down[1], q[6]])

    qlo, qhi = np.array([*lo[:5], 0.0, lo[7]]), np.array([*hi[:5], 0.05, hi[7]])
    q0 = np.clip(np.array([*theta[:5], 0.005, theta[7]]), qlo + 1e-9, qhi - 1e-9)
    res = least_squares(lambda q: puff_stream(full(q), xy, ages) - v, q0, bounds=(qlo, qhi), loss="soft_l1",
                        f_scale=0.1, max_nfev=200)
    res.x = full(res.x)
    return res


# -- the study ------------------------------------------------------------------------------

def fly(job: tuple[int, int, int]) -> dict:
    """Fly the robust tree in world ``index`` of ``worlds`` drawn with ``seed``; what the fit needs."""
    seed, worlds, index = job
    sys.path.insert(0, str(ROOT))
    from autonomy.benchmark import _family, family_mission
    from autonomy.config import load_mission
    from autonomy.mission import fly_until
    from sim.family import draw_worlds

    fam = _family(FAMILY)
    draw = draw_worlds(fam, load_mission(fam.mission_path).region, worlds, seed)[index]
    m, _ = family_mission(FAMILY, draw, False)
    s = fly_until(m, math.inf, ROOT / "trees" / "robust_search.xml").search
    fp = s.final_plan
    est = s.best_in(fp) if fp is not None else None
    localized = [d.t for d in s.decisions if d.kind in ("localized", "recentred")]
    return {"index": index, "obs": [o[:7] if len(o) >= 7 else (*o[:5], math.nan, math.nan) for o in s.observations],
            "depth": getattr(fp, "depth", None), "estimate": None if est is None else (est["x"], est["y"]),
            "localized_t": max(localized) if localized else s.t,
            "up_current": s.up_current_direction(),
            "sources": [draw.vent, *[tuple(x[:2]) for x in draw.sources[1:]]], "radius_m": draw.drawn["radius_m"]}


def evaluate(run: dict, window_s: float | None, along_current: bool) -> tuple[float, float, PlumeFit | None] | None:
    """(top estimate's error m, the fit's error m, the fit) for one flown mission; None unlocalized."""
    if run["estimate"] is None or run["depth"] is None:
        return None
    obs = np.asarray(run["obs"], dtype=float)
    est = run["estimate"]
    t1 = run["localized_t"]
    t0 = -math.inf if window_s is None else t1 - window_s
    sel = ((obs[:, 0] >= t0) & (obs[:, 0] <= t1) & (np.abs(obs[:, 3] - run["depth"]) <= 0.4)
           & (np.hypot(obs[:, 1] - est[0], obs[:, 2] - est[1]) <= 300.0))
    fit = fit_plume(obs[sel, 1:3], obs[sel, 4], est, run["up_current"], along_current=along_current)
    err = lambda p: min(math.dist(p, src) for src in run["sources"])  # noqa: E731
    return err(est), (err((fit.x, fit.y)) if fit else math.inf), fit


def along_axis(seed: int, worlds: int, index: int, step_m: float = 25.0) -> tuple[np.ndarray, np.ndarray, dict]:
    """(offsets m, time-mean readings) along the drawn mean current through the vent of world
    ``index``: 13 instants over the mission's timeout, at the depth of the plume's time-mean top."""
    sys.path.insert(0, str(ROOT))
    from autonomy.benchmark import _family, family_plume, world_top
    from autonomy.config import load_mission
    from sim.family import draw_worlds

    fam = _family(FAMILY)
    m = load_mission(fam.mission_path)
    draw = draw_worlds(fam, m.region, worlds, seed)[index]
    field, _ = family_plume(FAMILY, draw, m)
    depth = world_top(FAMILY, draw)["depth"]
    a = math.radians(draw.drawn["mean_current_toward_deg"])
    offsets = np.arange(-300.0, 400.0 + 1e-9, step_m)
    x = draw.vent[0] + offsets * math.sin(a)
    y = draw.vent[1] + offsets * math.cos(a)
    n = len(offsets)
    mean = np.nanmean([np.asarray(field.sample(np.full(n, t), x, y, np.full(n, depth)), dtype=float)
                       for t in np.linspace(0.0, m.safety.timeout_s, 13)], axis=0)
    return offsets, mean, draw.drawn


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--worlds", type=int, default=40)
    ap.add_argument("--window-s", type=float, default=None, help="only the readings this long before localizing")
    ap.add_argument("--along-current", action="store_true", help="drift along the measured mean current only")
    ap.add_argument("--profiles", default=None, help="comma-separated world indices: print their along-current profile")
    a = ap.parse_args(argv)
    if a.profiles:
        for i in (int(w) for w in a.profiles.split(",")):
            offsets, mean, drawn = along_axis(a.seed, a.worlds, i)
            off_vent = np.where(np.abs(offsets) >= 25.0, mean, -np.inf)   # the trail, not the vent's own point
            k = int(np.argmax(off_vent))
            at_vent = float(mean[int(np.argmin(np.abs(offsets)))])
            print(f"world {i}: radius {drawn['radius_m']:.0f} m, mean current {drawn['mean_current_m_s']:.3f} m/s; "
                  f"time-mean {at_vent:.1f} at the vent, {mean[k]:.1f} at the trail's top {offsets[k]:+.0f} m "
                  "down-current")
            print("  offset m: " + " ".join(f"{o:5.0f}" for o in offsets))
            print("  reading:  " + " ".join(f"{c:5.1f}" for c in mean))
        return 0
    runs = []
    with mp.Pool(2) as pool:
        for run in pool.imap_unordered(fly, [(a.seed, a.worlds, i) for i in range(a.worlds)]):
            runs.append(run)
            print(f"flown {len(runs)}/{a.worlds}", file=sys.stderr, flush=True)
    top_ok = fit_ok = either = n = 0
    print("| world | drawn radius m | top estimate error m | fit error m | fitted radius m | explained |")
    print("|---|---|---|---|---|---|")
    for run in sorted(runs, key=lambda r: r["index"]):
        res = evaluate(run, a.window_s, a.along_current)
        if res is None:
            print(f"| {run['index']} | {run['radius_m']:.0f} | not localized | | | |")
            continue
        e_top, e_fit, fit = res
        n += 1
        top_ok, fit_ok = top_ok + (e_top <= 50), fit_ok + (e_fit <= 50)
        either += e_top <= 50 or e_fit <= 50
        print(f"| {run['index']} | {run['radius_m']:.0f} | {e_top:.0f} | {e_fit:.0f} | "
              f"{fit.radius_m if fit else math.nan:.0f} | {fit.explained if fit else math.nan:.2f} |")
    print(f"within 50 m of a true source: top estimate {top_ok}, transport fit {fit_ok}, either {either}, "
          f"of {n} localized missions")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
