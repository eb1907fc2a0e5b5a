"""Fault injection for the simulated vehicle, from the mission's ``[faults]`` or ``--fault``.

A fault is ``{kind, t, duration_s, ...}`` (times in s of simulation time):

- ``battery_drop``: at ``t`` the battery loses ``wh`` Wh (a failing cell);
- ``gps_denied``: no GPS fix from ``t`` for ``duration_s``;
- ``current_push``: an extra current ``current = [east, north]`` m/s for ``duration_s``;
- ``sensor_dropout``: the plume sensor reads NaN for ``duration_s``;
- ``state_silence``: the vehicle stops reporting for ``duration_s`` (its state goes stale).

On the command line: ``--fault KIND@T[+DURATION][:VALUE[,VALUE]]``, e.g. ``battery_drop@3600:300``,
``gps_denied@1200+900``, ``current_push@2000+600:0.8,0``, ``state_silence@4000+30``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from autonomy.errors import UserError, did_you_mean

KINDS = ("battery_drop", "gps_denied", "current_push", "sensor_dropout", "state_silence")
#: values after the colon each kind takes on the command line
VALUES = {"battery_drop": 1, "current_push": 2, "gps_denied": 0, "sensor_dropout": 0, "state_silence": 0}
MAX_CURRENT = 5.0  # m/s, as for [vehicle] current


@dataclass(frozen=True)
class Fault:
    """One injected fault: ``kind`` from ``t`` (s) for ``duration_s`` (s); ``wh``; ``current`` m/s."""

    kind: str
    t: float
    duration_s: float = 0.0
    wh: float = 0.0
    current: tuple[float, float] = (0.0, 0.0)

    def active(self, now: float) -> bool:
        return self.t <= now < self.t + self.duration_s


def parse_fault_table(entry: object, where: str) -> Fault:
    """A fault from a mission-file table; errors name ``where``."""
    if not isinstance(entry, dict):
        raise UserError(f"{where}: expected a table {{ kind = ..., t = ... }}, got {entry!r}")
    known = {"kind", "t", "duration_s", "wh", "current"}
    bad = sorted(set(entry) - known)
    if bad:
        raise UserError(f"{where}.{bad[0]}: unknown key{did_you_mean(bad[0], known)}; a fault has {', '.join(sorted(known))}")
    kind = entry.get("kind")
    if kind not in KINDS:
        raise UserError(f"{where}.kind: expected one of {', '.join(KINDS)}, got {kind!r}")

    def num(key: str, default: float) -> float:
        v = entry.get(key, default)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
            raise UserError(f"{where}.{key}: expected a number >= 0, got {v!r}")
        return float(v)

    cur = entry.get("current", [0.0, 0.0])
    if not (isinstance(cur, (list, tuple)) and len(cur) == 2
            and all(isinstance(c, (int, float)) and not isinstance(c, bool) and math.isfinite(c) for c in cur)):
        raise UserError(f"{where}.current: expected [east, north] in m/s (two numbers), got {cur!r}")
    if math.hypot(float(cur[0]), float(cur[1])) > MAX_CURRENT:
        raise UserError(f"{where}.current: {math.hypot(float(cur[0]), float(cur[1])):g} m/s; at most {MAX_CURRENT} m/s")
    if "t" not in entry:
        raise UserError(f"{where}.t: required (when the fault starts, s)")
    f = Fault(kind, num("t", 0.0), num("duration_s", 0.0), num("wh", 0.0), (float(cur[0]), float(cur[1])))
    if kind != "battery_drop" and f.duration_s <= 0:
        raise UserError(f"{where}.duration_s: a {kind} needs a positive duration")
    return f


def parse_fault_arg(text: str) -> Fault:
    """``KIND@T[+DURATION][:VALUE[,VALUE]]`` from the command line."""
    where = f"--fault {text}"
    usage = "expected KIND@T[+DURATION][:VALUE[,VALUE]], e.g. battery_drop@3600:300 or gps_denied@1200+900"
    if "@" not in text:
        raise UserError(f"{where}: {usage}")
    kind, rest = text.split("@", 1)
    if kind not in KINDS:
        raise UserError(f"{where}: unknown fault {kind!r}{did_you_mean(kind, KINDS)}; one of {', '.join(KINDS)}")
    value = None
    if ":" in rest:
        rest, value = rest.split(":", 1)
    t, dur = (rest.split("+", 1) + ["0"])[:2]
    try:
        table: dict = {"kind": kind, "t": float(t), "duration_s": float(dur)}
        parts = [float(v) for v in value.split(",")] if value is not None else []
    except ValueError:
        raise UserError(f"{where}: {usage}") from None
    want = VALUES[kind]
    if value is not None and len(parts) != want and not (kind == "current_push" and len(parts) == 1):
        takes = {0: "takes no value", 1: "takes one value (Wh lost)", 2: "takes EAST[,NORTH] in m/s"}[want]
        raise UserError(f"{where}: a {kind} {takes}, got {len(parts)} value(s) {value!r}")
    if kind == "battery_drop":
        if not parts:
            raise UserError(f"{where}: a battery_drop needs the Wh lost, e.g. battery_drop@3600:300")
        table["wh"] = parts[0]
    elif kind == "current_push" and parts:
        table["current"] = parts if len(parts) == 2 else [parts[0], 0.0]
    try:
        return parse_fault_table(table, where)
    except UserError as e:  # "--fault X.current: ..." reads better as "--fault X: current: ..."
        msg = str(e)
        raise UserError(f"{where}: {msg[len(where) + 1:]}" if msg.startswith(where + ".") else msg) from None


class FaultSchedule:
    """The faults of one mission, queried by the simulated vehicle each step."""

    def __init__(self, faults: list[Fault]) -> None:
        self.faults = sorted(faults, key=lambda f: f.t)
        self._drops_done: set[int] = set()

    def active(self, kind: str, now: float) -> bool:
        return any(f.kind == kind and f.active(now) for f in self.faults)

    def extra_current(self, now: float) -> tuple[float, float]:
        e = n = 0.0
        for f in self.faults:
            if f.kind == "current_push" and f.active(now):
                e += f.current[0]
                n += f.current[1]
        return e, n

    def battery_drops(self, now: float) -> float:
        """Wh lost by drops due by ``now`` and not yet applied."""
        lost = 0.0
        for k, f in enumerate(self.faults):
            if f.kind == "battery_drop" and f.t <= now and k not in self._drops_done:
                self._drops_done.add(k)
                lost += f.wh
        return lost

    def __bool__(self) -> bool:
        return bool(self.faults)
