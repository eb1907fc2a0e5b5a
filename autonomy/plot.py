"""A static picture of a mission for reports (like the paper's Figs. 9-10), with matplotlib (Agg).

``plot_mission(summary, mission, path, track=None)`` draws the operating region, the path flown
coloured by the sensed plume strength, the survey bins (coloured by their mean), the nested
survey blocks with the maximum each refined, the detection, the best candidates and the true
source, each in the legend; below, depth (its range per time step when the vehicle undulates)
and the plume reading against plume_t, on separate axes, with the main decisions labelled and any
GPS-denied window shaded. The summary alone gives region, candidates and source; the path and bins come
from a :class:`TrackRecorder` that flew along (the mission loop's ``Recorder`` protocol):

    track = TrackRecorder()
    summary = run_mission(mission, recorder=track)   # or Recorders([rerun_recorder, track])
    plot_mission(summary, mission, "mission.png", track=track)
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal

import numpy as np

from autonomy.errors import UserError


class TrackRecorder:
    """Keeps what a picture needs: time, navigated x/y, depth and reading each tick, and the run."""

    def __init__(self) -> None:
        self.t: list[float] = []
        self.x: list[float] = []
        self.y: list[float] = []
        self.depth: list[float] = []
        self.reading: list[float] = []
        self.gps: list[tuple[float, float]] = []
        self.run: Any = None
        self._fix = True

    def on_start(self, run: Any) -> None:
        self.run = run

    def on_tick(self, run: Any, state: Any, course: Any) -> None:
        self.t.append(state.time_s)
        self.x.append(state.x)
        self.y.append(state.y)
        self.depth.append(state.depth)
        self.reading.append(state.reading)
        if state.gps_fix and not self._fix:
            self.gps.append((state.x, state.y))
        self._fix = state.gps_fix

    def on_end(self, run: Any, summary: dict) -> None:
        self.run = run


def _fault_windows(mission: Any, kind: str) -> list[tuple[float, float]]:
    """(start, end) s of the mission's faults of ``kind`` (tables or Fault objects)."""
    out = []
    for f in getattr(mission, "faults", None) or []:
        get = f.get if isinstance(f, dict) else (lambda k, d=None, f=f: getattr(f, k, d))
        if get("kind") == kind:
            t0 = float(get("t", 0.0) or 0.0)
            out.append((t0, t0 + float(get("duration_s", 0.0) or 0.0)))
    return out


def _envelope(t: np.ndarray, v: np.ndarray, n: int = 700) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(time, min, max) of ``v`` over ``n`` equal time steps: a dense yo-yo drawn as its range."""
    edges = np.linspace(t[0], t[-1], n + 1)
    idx = np.clip(np.searchsorted(edges, t, side="right") - 1, 0, n - 1)
    lo = np.full(n, np.nan)
    hi = np.full(n, np.nan)
    ok = np.isfinite(v)
    np.fmin.at(lo, idx[ok], v[ok])
    np.fmax.at(hi, idx[ok], v[ok])
    return 0.5 * (edges[:-1] + edges[1:]), lo, hi


#: short labels for the decision lines of the time series
_DECISION_TAGS = {"detection": "detected", "refine": "refine", "localized": "localized", "exhausted": "exhausted"}


Corner = Literal["upper left", "upper right", "lower left", "lower right"]


def emptiest_corner(ax: Any, width: float = 0.42, height: float = 0.3) -> Corner:
    """The corner of ``ax`` ("upper left", ...) whose box of ``width`` x ``height`` (fractions of
    the axes) covers the least of what is drawn: the path and the markers by their points, the
    survey bins and blocks by their area. Ties go to the upper left."""
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    fx, fy = np.linspace(0.0, 1.0, 41), np.linspace(0.0, 1.0, 41)
    gx, gy = np.meshgrid(x0 + fx * (x1 - x0), y0 + fy * (y1 - y0))
    ink = np.zeros(gx.shape)  # how much is drawn over each point of a grid across the axes
    boxes = [patch.get_extents().transformed(ax.transData.inverted()) for patch in ax.patches]
    for coll in ax.collections:  # the survey bins, drawn as collections of rectangles in data units
        if coll.get_transform() == ax.transData:
            boxes += [path.get_extents() for path in coll.get_paths()]
    for b in boxes:
        if b.width < 0.9 * (x1 - x0) or b.height < 0.9 * (y1 - y0):  # not the operating region's frame
            ink += (gx >= b.x0) & (gx <= b.x1) & (gy >= b.y0) & (gy <= b.y1)
    for line in ax.lines:
        xy = np.asarray(line.get_xydata(), dtype=float)
        xy = xy[np.all(np.isfinite(xy), axis=1)]
        if len(xy):
            i = np.clip(((xy[:, 0] - x0) / (x1 - x0) * 40).round().astype(int), 0, 40)
            j = np.clip(((xy[:, 1] - y0) / (y1 - y0) * 40).round().astype(int), 0, 40)
            np.add.at(ink, (j, i), 3.0)
    corners: dict[Corner, tuple[float, float]] = {"upper left": (0.0, 1.0 - height), "upper right": (1.0 - width, 1.0 - height),
               "lower left": (0.0, 0.0), "lower right": (1.0 - width, 0.0)}
    cover = {name: float(ink[(fy[:, None] >= cy) & (fy[:, None] <= cy + height)
                             & (fx[None, :] >= cx) & (fx[None, :] <= cx + width)].sum())
             for name, (cx, cy) in corners.items()}
    return min(corners, key=lambda name: (cover[name], name != "upper left"))


def plot_mission(summary: dict, mission: Any, path: str | Path, track: TrackRecorder | None = None) -> Path:
    """Write the mission picture (PNG) to ``path``; returns the path. Raises UserError if unwritable."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import PatchCollection
    from matplotlib.patches import Patch, Polygon, Rectangle

    from autonomy.search.bins import bin_label

    path = Path(path)
    run = track.run if track is not None else None
    fig = plt.figure(figsize=(9.0, 12.0), dpi=110)
    ax = fig.add_axes((0.09, 0.36, 0.78, 0.57))
    cax = fig.add_axes((0.89, 0.36, 0.025, 0.57))
    ts = fig.add_axes((0.09, 0.18, 0.78, 0.10))
    ps = fig.add_axes((0.09, 0.05, 0.78, 0.11), sharex=ts)
    cmap = plt.get_cmap("viridis")

    readings = np.asarray(track.reading if track else [], float)
    vmax = float(np.nanmax(readings)) if readings.size and np.isfinite(readings).any() else 1.0
    vmax = max(vmax, 1e-6)
    norm = matplotlib.colors.Normalize(0.0, vmax)
    extra: list[Any] = []  # legend entries for things drawn as collections or patches

    # region
    if mission.region is not None:
        ax.add_patch(Polygon(np.asarray(mission.region.vertices), closed=True, fill=False, ec="0.3", lw=1.2,
                             label="operating region"))
    # bins, coarse to fine, coloured by mean
    if run is not None:
        search = run.search  # the search state: bins, plans, detections
        bins = search.bins
        by_level: dict[int, list] = {}
        for key, st in bins.stats.items():
            if st.count and bins.exists(key):
                by_level.setdefault(key[0], []).append((key, st))
        for level in sorted(by_level):
            s = bins.spacing(level)
            rects = [Rectangle(bins.corner(k), s, s) for k, _ in by_level[level]]
            pc = PatchCollection(rects, cmap=cmap, norm=norm, alpha=0.35 + 0.15 * min(level, 2),
                                 ec="0.5", lw=0.3, zorder=1 + level)
            pc.set_array(np.array([st.mean for _, st in by_level[level]]))
            ax.add_collection(pc)
        if by_level:
            sides = ", ".join(f"{bins.spacing(lv):.3g}" for lv in sorted(by_level))
            extra.append(Patch(fc=cmap(0.6), ec="0.5", alpha=0.5, label=f"survey bins ({sides} m; colour = mean)"))
        nested = [p for p in search.completed + search.stack if p.kind == "nested_lawnmower"]
        for plan in nested:
            x0, y0 = plan.block_sw
            ax.add_patch(Rectangle((x0, y0), plan.block_side, plan.block_side, fill=False, ec="darkred",
                                   lw=1.3, zorder=6))
            leg = np.array([p for a, b, _ in plan.legs for p in (a, b)])
            if len(leg):
                ax.plot(leg[:, 0], leg[:, 1], color="darkred", lw=0.6, alpha=0.6, zorder=6)
            mx, my = bins.centre(plan.maximum)
            sm = bins.spacing(plan.maximum[0])
            ax.add_patch(Rectangle((mx - sm / 2, my - sm / 2), sm, sm, fill=False, ec="limegreen", lw=1.6,
                                   zorder=7))
            ax.annotate(bin_label(tuple(plan.maximum), sm), (mx + sm / 2, my - sm / 2), xytext=(3, -9),
                        textcoords="offset points", fontsize=7, color="darkgreen", zorder=13)
        if nested:
            extra.append(Patch(fill=False, ec="darkred", lw=1.3, label="nested survey: block of 9 x 9 bins"))
            extra.append(Patch(fill=False, ec="limegreen", lw=1.6, label="maximum refined (its bin)"))
        for d in search.detections:
            ax.plot(d["x"], d["y"], marker="^", ms=10, mfc="yellow", mec="k", zorder=9, ls="none",
                    label="plume detected")
    # path coloured by plume strength
    if track is not None and track.x:
        x, y = np.asarray(track.x), np.asarray(track.y)
        ax.plot(x, y, color="0.55", lw=0.5, zorder=4, label="path flown (dots: readings)")
        ok = np.isfinite(readings)
        ax.scatter(x[ok], y[ok], c=readings[ok], cmap=cmap, norm=norm, s=2.5, lw=0, zorder=5)
        if track.gps:
            g = np.asarray(track.gps)
            ax.plot(g[:, 0], g[:, 1], ls="none", marker="o", ms=3, mfc="none", mec="m", zorder=8,
                    label="GPS fixes")
    # start, source under the candidates (hollow, so the best candidate shows through)
    ax.plot(*mission.start, marker="*", ms=14, color="k", zorder=10, ls="none", label="start")
    if summary.get("vent"):
        ax.plot(summary["vent"]["x"], summary["vent"]["y"], ls="none", marker="*", ms=20, mfc="none", mec="red",
                mew=1.6, zorder=10, label="true source (sim)")
    cands = summary.get("candidates") or []
    if cands:
        c = np.array([[q["x"], q["y"]] for q in cands])
        ax.plot(c[1:, 0], c[1:, 1], ls="none", marker="o", ms=5, mfc="white", mec="k", zorder=11,
                label="other candidates")
        ax.plot(c[0, 0], c[0, 1], ls="none", marker="X", ms=11, mfc="white", mec="k", zorder=12,
                label=f"best candidate (value {cands[0].get('value', float('nan')):.2f})")
    fig.colorbar(matplotlib.cm.ScalarMappable(norm=norm, cmap=cmap), cax=cax, label="sensed plume strength")
    handles, labels = ax.get_legend_handles_labels()
    uniq = dict(zip(labels, handles))
    for h in extra:
        uniq[h.get_label()] = h
    ax.set_aspect("equal")
    ax.autoscale_view()
    if mission.region is not None:
        v = np.asarray(mission.region.vertices)
        pad = 0.03 * max(np.ptp(v[:, 0]), np.ptp(v[:, 1]))
        ax.set_xlim(v[:, 0].min() - pad, v[:, 0].max() + pad)
        ax.set_ylim(v[:, 1].min() - pad, v[:, 1].max() + pad)
    ax.legend(uniq.values(), uniq.keys(), loc=emptiest_corner(ax), fontsize=7.5, framealpha=0.85)
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    err = summary.get("error_m")
    events = summary.get("events") or []
    fixes = sum(1 for e in events if e.get("kind") == "gps_fix")
    surf = summary.get("surfacings", 0)
    gps = f"{surf} GPS surfacings" + (f", {fixes} with a fix" if events and fixes != surf else "")
    denied = _fault_windows(mission, "gps_denied")
    if denied:
        gps += "; GPS denied " + ", ".join(f"{a / 60:.0f}-{b / 60:.0f} min" for a, b in denied)
    ax.set_title(f"{summary.get('mission', mission.name)}: {summary.get('outcome')}"
                 + (f", error {err:.1f} m" if err is not None else "")
                 + f"\n{summary.get('sim_time_s', 0) / 3600:.2f} h, {summary.get('distance_m', 0) / 1000:.2f} km, "
                 + gps, fontsize=10)

    # time series: depth (top) and reading against plume_t (bottom), on their own axes
    if track is not None and track.t:
        t = np.asarray(track.t) / 3600.0
        depth = np.asarray(track.depth, float)
        tc, lo, hi = _envelope(t, depth) if len(t) > 2000 else (t, depth, depth)
        ts.fill_between(tc, lo, hi, color="tab:blue", alpha=0.35, lw=0, step="mid")
        ts.plot(tc, hi if len(t) > 2000 else depth, color="tab:blue", lw=0.5, label="depth (band: range per step)")
        ts.legend(loc="lower left", fontsize=7, framealpha=0.8)
        ts.set_ylim(max(1.0, float(np.nanmax(depth)) * 1.1), 0.0)  # surface at the top
        ts.set_ylabel("depth (m)")
        ts.tick_params(labelbottom=False)
        tc, lo, hi = _envelope(t, readings) if len(t) > 2000 else (t, readings, readings)
        ps.fill_between(tc, lo, hi, color="tab:orange", alpha=0.5, lw=0, step="mid")
        ps.plot(tc, hi, color="tab:orange", lw=0.5, label="plume reading (range per step)")
        ps.axhline(mission.search.plume_t, color="red", lw=0.8, ls="--", label=f"plume_t = {mission.search.plume_t:g}")
        ps.set_ylabel("plume reading")
        ps.set_xlabel("time (h)")
        ps.legend(loc="upper left", fontsize=7, framealpha=0.8)
        for a, b in denied:
            for axis in (ts, ps):
                axis.axvspan(a / 3600.0, b / 3600.0, color="m", alpha=0.12, lw=0)
            ps.text((a + b) / 7200.0, 0.5, "GPS\ndenied", transform=ps.get_xaxis_transform(), fontsize=7,
                    color="m", ha="center", va="center")
        shown = 0
        for d in summary.get("decisions", []):
            tag = _DECISION_TAGS.get(d["kind"])
            if tag is None:
                continue
            for axis in (ts, ps):
                axis.axvline(d["t"] / 3600.0, color="0.35", lw=0.7, ls=":")
            ts.text(d["t"] / 3600.0, 1.03 + 0.2 * (shown % 2), tag, transform=ts.get_xaxis_transform(),
                    fontsize=7, color="0.25", ha="center", va="bottom")
            shown += 1
    else:
        for axis in (ts, ps):
            axis.set_axis_off()
        ts.text(0.5, 0.5, "no track recorded", ha="center", va="center", transform=ts.transAxes)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(path)
    except OSError as e:
        raise UserError(f"{path}: cannot write the picture: {e.strerror}") from None
    finally:
        plt.close(fig)
    return path
