"""A static picture of a mission for reports (like the paper's Figs. 9-10), with matplotlib (Agg).

``plot_mission(summary, mission, path, track=None)`` draws the operating region, the path flown
coloured by the sensed plume strength, the survey bins (coloured by their mean), the nested
survey blocks, the detection, the best candidates and the true source; below, depth and plume
reading over time. The summary alone gives region, candidates and source; the path and bins come
from a :class:`TrackRecorder` that flew along (the mission loop's ``Recorder`` protocol):

    track = TrackRecorder()
    summary = run_mission(mission, recorder=track)   # or Recorders([rerun_recorder, track])
    plot_mission(summary, mission, "mission.png", track=track)
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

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


def plot_mission(summary: dict, mission: Any, path: str | Path, track: TrackRecorder | None = None) -> Path:
    """Write the mission picture (PNG) to ``path``; returns the path. Raises UserError if unwritable."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import PatchCollection
    from matplotlib.patches import Polygon, Rectangle

    path = Path(path)
    run = track.run if track is not None else None
    fig = plt.figure(figsize=(9.0, 11.0), dpi=110)
    ax = fig.add_axes([0.09, 0.30, 0.78, 0.62])
    cax = fig.add_axes([0.89, 0.30, 0.025, 0.62])
    ts = fig.add_axes([0.09, 0.05, 0.78, 0.19])
    cmap = plt.get_cmap("viridis")

    readings = np.asarray(track.reading if track else [], float)
    vmax = float(np.nanmax(readings)) if readings.size and np.isfinite(readings).any() else 1.0
    vmax = max(vmax, 1e-6)
    norm = matplotlib.colors.Normalize(0.0, vmax)

    # region
    if mission.region is not None:
        ax.add_patch(Polygon(np.asarray(mission.region.vertices), closed=True, fill=False, ec="0.3", lw=1.2,
                             label="operating region"))
    # bins, coarse to fine, coloured by mean
    if run is not None:
        bins = run.search.bins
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
        for plan in run.search.completed + run.search.stack:
            if plan.kind == "nested_lawnmower":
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
        for d in run.search.detections:
            ax.plot(d["x"], d["y"], marker="^", ms=10, mfc="yellow", mec="k", zorder=9, ls="none",
                    label="plume detected")
    # path coloured by plume strength
    if track is not None and track.x:
        x, y = np.asarray(track.x), np.asarray(track.y)
        ax.plot(x, y, color="0.55", lw=0.5, zorder=4)
        ok = np.isfinite(readings)
        ax.scatter(x[ok], y[ok], c=readings[ok], cmap=cmap, norm=norm, s=2.5, lw=0, zorder=5)
        if track.gps:
            g = np.asarray(track.gps)
            ax.plot(g[:, 0], g[:, 1], ls="none", marker="o", ms=3, mfc="none", mec="m", zorder=8,
                    label="GPS fixes")
    # start, candidates, source
    ax.plot(*mission.start, marker="*", ms=14, color="k", zorder=10, ls="none", label="start")
    cands = summary.get("candidates") or []
    if cands:
        c = np.array([[q["x"], q["y"]] for q in cands])
        ax.plot(c[1:, 0], c[1:, 1], ls="none", marker="o", ms=5, mfc="white", mec="k", zorder=10,
                label="other candidates")
        ax.plot(c[0, 0], c[0, 1], ls="none", marker="X", ms=12, mfc="white", mec="k", zorder=11,
                label="best candidate")
    if summary.get("vent"):
        ax.plot(summary["vent"]["x"], summary["vent"]["y"], ls="none", marker="*", ms=16, mfc="red", mec="k",
                zorder=12, label="true source (sim)")
    fig.colorbar(matplotlib.cm.ScalarMappable(norm=norm, cmap=cmap), cax=cax, label="sensed plume strength")
    handles, labels = ax.get_legend_handles_labels()
    uniq = dict(zip(labels, handles))
    ax.legend(uniq.values(), uniq.keys(), loc="upper left", fontsize=8, framealpha=0.85)
    ax.set_aspect("equal")
    ax.autoscale_view()
    if mission.region is not None:
        v = np.asarray(mission.region.vertices)
        pad = 0.03 * max(np.ptp(v[:, 0]), np.ptp(v[:, 1]))
        ax.set_xlim(v[:, 0].min() - pad, v[:, 0].max() + pad)
        ax.set_ylim(v[:, 1].min() - pad, v[:, 1].max() + pad)
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    err = summary.get("error_m")
    ax.set_title(f"{summary.get('mission', mission.name)}: {summary.get('outcome')}"
                 + (f", error {err:.1f} m" if err is not None else "")
                 + f"\n{summary.get('sim_time_s', 0) / 3600:.2f} h, {summary.get('distance_m', 0) / 1000:.2f} km, "
                 f"{summary.get('surfacings', 0)} GPS surfacings", fontsize=10)

    # time series: depth and reading
    if track is not None and track.t:
        t = np.asarray(track.t) / 3600.0
        ts.plot(t, track.depth, color="tab:blue", lw=0.6)
        ts.invert_yaxis()
        ts.set_ylabel("depth (m)", color="tab:blue")
        ts.set_xlabel("time (h)")
        tw = ts.twinx()
        tw.plot(t, readings, color="tab:orange", lw=0.5)
        tw.axhline(mission.search.plume_t, color="red", lw=0.8, ls="--")
        tw.set_ylabel("plume reading (-- plume_t)", color="tab:orange")
        for d in summary.get("decisions", []):
            if d["kind"] in ("detection", "refine", "localized", "exhausted"):
                ts.axvline(d["t"] / 3600.0, color="0.4", lw=0.6, ls=":")
    else:
        ts.text(0.5, 0.5, "no track recorded", ha="center", va="center", transform=ts.transAxes)
        ts.set_axis_off()
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(path)
    except OSError as e:
        raise UserError(f"{path}: cannot write the picture: {e.strerror}") from None
    finally:
        plt.close(fig)
    return path

