"""The mission log on disk, and resuming a mission from it.

One JSON object per line, flushed every tick, so a crash loses at most the tick being written:

    {"type": "start", "mission": PATH, "tree": PATH, "seed": N, "t": T,   (paths absolute)
     "inputs": {"mission": SHA256, "tree": SHA256, "plume": FINGERPRINT}}  (what a resume must find unchanged)
    {"type": "tick", "t": T, "s": {vehicle state}, "o": [t, x, y, depth, value, ce, cn] | null, "dist": M}
    {"type": "decision", "t": T, "kind": K, "text": ...}      (the search's, as they happen)
    {"type": "event", "t": T, "kind": K, "detail": ...}       (the safety actions)
    {"type": "resume", "t": T}                                 (a later run continued from here)
    {"type": "end", "outcome": ..., "t": T}

``o`` is the observation the tick fed to the search (null when a safety branch held the tick).
Replaying the observations through the same tree rebuilds the search state (bins, visited maxima,
pending surveys) exactly, which is how ``nestsearch run --resume LOG`` continues a mission. Before a resume
appends, a torn last line (the crash) is cut off, so the log survives any number of crashes.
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

    def __init__(self, path: str | Path, append: bool = False, tree: str | Path | None = None) -> None:
        self.path = Path(path)
        self.tree = tree
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            if append:
                cut_torn_tail(self.path)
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
        self._n_obs = len(run.search.observations)
        self._n_decisions = len(run.search.decisions)
        self._n_events = len(run.status.events)
        t = run.last_state.time_s if run.last_state else 0.0
        if self.append:
            self._write({"type": "resume", "t": t})
        else:
            tree = Path(self.tree if self.tree is not None else run.mission.tree)
            self._write({"type": "start", "mission": str(Path(run.mission.path).resolve()),
                         "tree": str(tree.resolve()), "seed": run.mission.seed, "t": t,
                         "inputs": input_fingerprints(run.mission, tree)})
        self._f.flush()

    def on_tick(self, run: Any, state: VehicleState, course: DesiredCourse) -> None:
        obs = run.search.observations
        o = list(obs[-1]) if len(obs) > self._n_obs else None
        self._n_obs = len(obs)
        self._write({"type": "tick", "t": state.time_s, "s": {k: getattr(state, k) for k in STATE_FIELDS},
                     "o": o, "dist": run.distance_m})
        decisions = run.search.decisions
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


def cut_torn_tail(path: Path) -> int:
    """Make ``path`` end on a whole line before appending: a last line without its newline is
    cut off when it is not a whole JSON record (the line a crash tore), else completed with a
    newline. Returns the bytes cut."""
    if not path.is_file():
        return 0
    with path.open("rb+") as f:
        data = f.read()
        if not data or data.endswith(b"\n"):
            return 0
        start = data.rfind(b"\n") + 1
        try:
            json.loads(data[start:].decode("utf-8"))
        except (ValueError, UnicodeDecodeError):
            f.truncate(start)
            return len(data) - start
        f.write(b"\n")
        return 0


def _file_fingerprint(path: Path, whole: bool = True) -> str:
    """sha256 of a file's bytes; with ``whole`` False (a plume file, perhaps gigabytes) of its size
    and its first and last MiB, enough to tell an edited or replaced file from the one flown."""
    import hashlib

    h = hashlib.sha256()
    with path.open("rb") as f:
        if whole:
            for block in iter(lambda: f.read(1 << 20), b""):
                h.update(block)
        else:
            size = path.stat().st_size
            h.update(str(size).encode())
            h.update(f.read(1 << 20))
            if size > 2 << 20:
                f.seek(size - (1 << 20))
                h.update(f.read())
    return h.hexdigest()


def plume_input_file(mission: Any) -> Path | None:
    """The file a mission's plume is read or generated from (an FVCOM file, a synthetic world's
    WORLD.toml), None when it has none (analytic, none)."""
    section = mission.plume_section
    key = {"fvcom": "file", "synthetic": "world"}.get(section.get("kind", "analytic"))
    value = section.get(key) if key else None
    if not isinstance(value, str) or not value:
        return None
    p = Path(value).expanduser()
    return p if p.is_absolute() else mission.base_dir / p


def input_fingerprints(mission: Any, tree: Path) -> dict[str, str]:
    """What a mission log's readings were flown with: the mission file, the tree with every file it
    includes, the plume file (see :func:`_file_fingerprint`); a resume refuses changed ones."""
    import hashlib

    from autonomy.tree import resolve_includes

    out = {"mission": _file_fingerprint(Path(mission.path))}
    try:
        files = sorted({tree.resolve(), *(p.resolve() for p in resolve_includes(tree)[1].values())})
    except (UserError, OSError):
        files = [tree.resolve()]
    h = hashlib.sha256()
    for f in files:
        h.update(str(f).encode() + b"\0" + _file_fingerprint(f).encode())
    out["tree"] = h.hexdigest()
    plume = plume_input_file(mission)
    if plume is not None and plume.is_file():
        out["plume"] = _file_fingerprint(plume, whole=False)
    return out


def changed_inputs(header: dict, mission: Any, tree: Path) -> list[str]:
    """Which of mission, tree and plume differ from what the log's start line recorded (none for
    logs written before it recorded them)."""
    logged = header.get("inputs")
    if not isinstance(logged, dict):
        return []
    now = input_fingerprints(mission, tree)
    return [k for k in ("mission", "tree", "plume") if k in logged and logged.get(k) != now.get(k)]


def logged_path(value: object, log_path: str | Path, what: str) -> Path | None:
    """A path stored in a log's start line: absolute as written, or (older logs) relative to the
    current folder, else to the log's folder."""
    if value is None:
        return None
    if not isinstance(value, str) or not value:
        raise UserError(f"{log_path}:1: start line: {what} must be a path, got {value!r}")
    p = Path(value)
    if p.is_absolute() or p.exists():
        return p
    return Path(log_path).parent / p


@dataclass
class LoggedMission:
    """What a mission log holds, read back: ``samples`` are every tick's (time s, x, y, depth,
    reading, true x, true y), the rows of the samples file."""

    header: dict
    last_tick: dict | None
    observations: list[tuple[float, ...]] = field(default_factory=list)
    events: list[SafetyEvent] = field(default_factory=list)
    ticks: int = 0
    ended: str | None = None
    samples: list[tuple[float, ...]] = field(default_factory=list)


_SAMPLE_FIELDS = ("time_s", "x", "y", "depth", "reading", "true_x", "true_y")


def _number(v: object) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _check_tick(rec: dict) -> str | None:
    """What is wrong with a tick record, or None."""
    if not _number(rec.get("t")):
        return "a tick needs a time t (s)"
    s = rec.get("s")
    if not isinstance(s, dict):
        return "a tick needs the vehicle state s = {...}"
    missing = [k for k in ("time_s", "x", "y", "depth", "heading", "speed")
               if not (_number(s.get(k)) and math.isfinite(s[k]))]
    if missing:
        return f"the tick's state lacks finite numbers for {', '.join(missing)}"
    bad = [k for k, v in s.items() if v is not None and not _number(v)]
    if bad:
        return f"the tick's state has non-numbers in {', '.join(bad)}"
    o = rec.get("o")
    if o is not None and not (isinstance(o, list) and len(o) in (5, 7) and all(_number(v) for v in o)):
        return "a tick's observation o must be null or [t, x, y, depth, value(, current east, north)]"
    if "dist" in rec and not _number(rec["dist"]):
        return "a tick's dist must be a number (m)"
    return None


def read_log(path: str | Path) -> LoggedMission:
    """Parse a mission log; a torn last line (the crash) is ignored, anything else bad is an error
    naming the line."""
    path = Path(path)
    if not path.exists():
        raise UserError(f"{path}: mission log not found")
    if path.is_dir():
        raise UserError(f"{path}: is a folder; expected a mission log (.jsonl) file")
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except UnicodeDecodeError:
        raise UserError(f"{path}: not a mission log (not UTF-8 text)") from None
    except OSError as e:
        raise UserError(f"{path}: cannot read the mission log: {e.strerror}") from None
    out: LoggedMission | None = None
    for n, line in enumerate(lines, 1):
        if not line.strip():
            continue
        try:
            rec = json.loads(line)
        except (json.JSONDecodeError, RecursionError):
            if n == len(lines):
                break  # the line being written when the mission stopped
            raise UserError(f"{path}:{n}: not a mission-log line (JSON expected)") from None
        if not isinstance(rec, dict):
            raise UserError(f"{path}:{n}: not a mission-log line (a JSON object expected)")
        kind = rec.get("type")
        if out is None:
            if kind != "start":
                raise UserError(f"{path}:{n}: a mission log starts with a \"start\" line")
            out = LoggedMission(header=rec, last_tick=None)
            continue
        if kind == "tick":
            problem = _check_tick(rec)
            if problem:
                raise UserError(f"{path}:{n}: {problem}")
            out.last_tick = rec
            out.ticks += 1
            s = rec["s"]
            out.samples.append(tuple(float(s[k]) if s.get(k) is not None else math.nan for k in _SAMPLE_FIELDS))
            if rec.get("o") is not None:
                out.observations.append(tuple(float(v) for v in rec["o"]))  # type: ignore[arg-type]
        elif kind == "event":
            if not (_number(rec.get("t")) and isinstance(rec.get("kind"), str) and isinstance(rec.get("detail"), str)):
                raise UserError(f"{path}:{n}: an event needs t (s), kind and detail")
            out.events.append(SafetyEvent(float(rec["t"]), rec["kind"], rec["detail"]))
        elif kind == "end":
            out.ended = str(rec.get("outcome"))
        elif kind == "resume":
            out.ended = None
        elif kind not in ("decision", "start"):
            raise UserError(f"{path}:{n}: unknown mission-log line type {kind!r}")
    if out is None:
        raise UserError(f"{path}: empty mission log")
    if out.last_tick is None:
        raise UserError(f"{path}: the log holds no tick to resume from")
    return out


def restore_status(run: Any, logged: LoggedMission) -> None:
    """Put the safety status back as the log left it (events, GPS timer, why it was going home)."""
    st = run.status
    st.events = list(logged.events)
    assert logged.last_tick is not None  # read_log refuses a log without a tick
    s = logged.last_tick["s"]
    age = s.get("gps_fix_age_s")
    if age is not None and math.isfinite(age):
        st.gps.last_fix_s = s["time_s"] - age
    st.gps.surfacings = sum(1 for e in st.events if e.kind == "gps_surfacing")
    denied = [e.t for e in st.events if e.kind == "gps_denied"]
    if denied:
        st.gps.last_try_s = denied[-1]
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
