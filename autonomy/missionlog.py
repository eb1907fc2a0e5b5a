"""The mission log on disk, and resuming a mission from it.

One JSON object per line, flushed every tick, so a crash loses at most the tick being written:

    {"type": "start", "mission": PATH, "tree": PATH, "seed": N, "t": T}
    {"type": "tick", "t": T, "s": {vehicle state}, "o": [t, x, y, depth, value] | null, "dist": M}
    {"type": "decision", "t": T, "kind": K, "text": ...}      (the planner's, as they happen)
    {"type": "event", "t": T, "kind": K, "detail": ...}       (the safety actions)
    {"type": "resume", "t": T}                                 (a later run continued from here)
    {"type": "end", "outcome": ..., "t": T}

``o`` is the observation the tick fed to the planner (null when a safety branch held the tick).
Replaying the observations through a new planner rebuilds its bins, visited maxima and plan
stack exactly, which is how ``nestsearch run --resume LOG`` continues a mission.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

from autonomy.errors import UserError
from autonomy.safety import SafetyEvent
from autonomy.vehicles.base import DesiredCourse, VehicleState

STATE_FIELDS = ("time_s", "x", "y", "depth", "heading", "speed", "reading", "battery_wh",
                "battery_capacity_wh", "gps_fix_age_s", "true_x", "true_y", "state_age_s")


class MissionLog:
    """A :class:`~autonomy.mission.Recorder` that appends the mission to a JSON-lines file."""

    def __init__(self, path: str | Path, append: bool = False) -> None:
        self.path = Path(path)
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._f: IO[str] = self.path.open("a" if append else "w", encoding="utf-8")
        except OSError as e:
            raise UserError(f"{self.path}: cannot write the mission log: {e.strerror}") from None
        self.append = append
        self._n_obs = 0
        self._n_decisions = 0
        self._n_events = 0

    def _write(self, obj: dict) -> None:
        self._f.write(json.dumps(obj, separators=(",", ":")) + "\n")

    def on_start(self, run: Any) -> None:
        self._n_obs = len(run.planner.observations)
        self._n_decisions = len(run.planner.decisions)
        self._n_events = len(run.status.events)
        t = run.last_state.time_s if run.last_state else 0.0
        if self.append:
            self._write({"type": "resume", "t": t})
        else:
            self._write({"type": "start", "mission": str(run.mission.path), "tree": str(run.mission.tree),
                         "seed": run.mission.seed, "t": t})
        self._f.flush()

    def on_tick(self, run: Any, state: VehicleState, course: DesiredCourse) -> None:
        obs = run.planner.observations
        o = list(obs[-1]) if len(obs) > self._n_obs else None
        self._n_obs = len(obs)
        self._write({"type": "tick", "t": state.time_s, "s": {k: getattr(state, k) for k in STATE_FIELDS},
                     "o": o, "dist": run.distance_m})
        decisions = run.planner.decisions
        for d in decisions[self._n_decisions:]:
            self._write({"type": "decision", "t": d.t, "kind": d.kind, "text": d.text})
        self._n_decisions = len(decisions)
        events = run.status.events
        for e in events[self._n_events:]:
            self._write({"type": "event", "t": e.t, "kind": e.kind, "detail": e.detail})
        self._n_events = len(events)
        self._f.flush()

    def on_end(self, run: Any, summary: dict) -> None:
        """The events since the last tick (the abort, the pilot taking over), then the end line;
        a run that died (Ctrl-C, SIGTERM, an internal error: ``summary["resumable"]``) gets no
        end line, so ``--resume`` continues it."""
        events = run.status.events
        for e in events[self._n_events:]:
            self._write({"type": "event", "t": e.t, "kind": e.kind, "detail": e.detail})
        self._n_events = len(events)
        if not summary.get("resumable"):
            self._write({"type": "end", "outcome": summary["outcome"], "t": summary["sim_time_s"]})
        self._f.close()

    def close(self) -> None:
        if not self._f.closed:
            self._f.close()


@dataclass
class LoggedMission:
    """What a mission log holds, read back."""

    header: dict
    last_tick: dict | None
    observations: list[tuple[float, float, float, float, float]] = field(default_factory=list)
    events: list[SafetyEvent] = field(default_factory=list)
    ticks: int = 0
    ended: str | None = None


def read_log(path: str | Path) -> LoggedMission:
    """Parse a mission log; a torn last line (the crash) is ignored, anything else bad is an error."""
    path = Path(path)
    if not path.exists():
        raise UserError(f"{path}: mission log not found")
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except UnicodeDecodeError:
        raise UserError(f"{path}: not a mission log (not UTF-8 text)") from None
    out: LoggedMission | None = None
    for n, line in enumerate(lines, 1):
        if not line.strip():
            continue
        try:
            rec = json.loads(line)
        except json.JSONDecodeError:
            if n == len(lines):
                break  # the line being written when the mission stopped
            raise UserError(f"{path}:{n}: not a mission-log line (JSON expected)") from None
        kind = rec.get("type") if isinstance(rec, dict) else None
        if out is None:
            if kind != "start":
                raise UserError(f"{path}:{n}: a mission log starts with a \"start\" line")
            out = LoggedMission(header=rec, last_tick=None)
            continue
        if kind == "tick":
            out.last_tick = rec
            out.ticks += 1
            if rec.get("o") is not None:
                out.observations.append(tuple(float(v) for v in rec["o"]))  # type: ignore[arg-type]
        elif kind == "event":
            out.events.append(SafetyEvent(rec["t"], rec["kind"], rec["detail"]))
        elif kind == "end":
            out.ended = rec.get("outcome")
        elif kind == "resume":
            out.ended = None
    if out is None:
        raise UserError(f"{path}: empty mission log")
    if out.last_tick is None:
        raise UserError(f"{path}: the log holds no tick to resume from")
    return out


def restore_status(run: Any, logged: LoggedMission) -> None:
    """Put the safety status back as the log left it (events, GPS timer, why it was going home)."""
    st = run.status
    st.events = list(logged.events)
    s = logged.last_tick["s"]
    age = s.get("gps_fix_age_s")
    if age is not None and math.isfinite(age):
        st.gps.last_fix_s = s["time_s"] - age
    st.gps.surfacings = sum(1 for e in st.events if e.kind == "gps_surfacing")
    open_surfacing = False
    for e in st.events:
        if e.kind == "gps_surfacing":
            open_surfacing = True
        elif e.kind in ("gps_fix", "gps_denied"):
            open_surfacing = False
        elif e.kind == "timeout":
            st.returning = "timeout"
        elif e.kind == "battery_reserve":
            st.returning = "battery"
    if open_surfacing:
        st.gps.active = True
        st.gps.started_s = next(e.t for e in reversed(st.events) if e.kind == "gps_surfacing")
