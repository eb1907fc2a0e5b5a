"""The vehicle clock the links run on, and the wall clock they use for their timeouts.

Mission time comes from the stamps the vehicle sends (``time_boot_ms``, GPRMC UTC). Over UDP
frames arrive duplicated and late, so only a stamp newer than every stamp seen so far moves
the clock; a stamp that goes back is a reboot only when the vehicle keeps counting from the
new origin for several frames in a row with nothing newer in between. A stamp that leaps far
ahead of where the clock can be (one corrupt frame with a valid checksum: a GPRMC dated years
on, a ``time_boot_ms`` of 0xFFFFFFFF) is held to the same proof: it moves nothing unless the
vehicle keeps counting from it, and then mission time carries straight on, as after a reboot.
"""

from __future__ import annotations

import time
from collections import deque

#: consecutive stamps behind the newest one, counting up among themselves at the clock's rate
#: over at least REBOOT_CONFIRM_WALL_S of wall time with nothing newer in between, prove a reboot
REBOOT_CONFIRM_STAMPS = 5
REBOOT_CONFIRM_WALL_S = 1.0
#: the most vehicle seconds a clock may run per wall second (a warped emulator runs K times faster)
MAX_RATE = 1e4
#: a stamp this many seconds ahead of the farthest the clock can have run since its newest stamp
#: (4x the measured rate, MAX_RATE until measured) is a leap, not time passing
JUMP_TOLERANCE_S = 60.0


class VehicleClock:
    """Mission time (s, from 0 at the first observation) derived from vehicle time stamps.

    ``observe(stamp, wall)`` records a vehicle time stamp (any origin: UTC seconds, boot time)
    received at wall time ``wall``; ``now(wall)`` extrapolates from the newest stamp at the rate
    vehicle time has been running against the wall clock (1.0 until measured; a time-warped
    emulator runs K times faster). The output never goes backwards. A duplicated or late stamp
    (not newer than the newest) changes nothing and is counted in ``late_stamps``. A vehicle
    clock that really went back (a reboot: :data:`REBOOT_CONFIRM_STAMPS` stamps in a row over
    :data:`REBOOT_CONFIRM_WALL_S`, all behind the newest, advancing as the wall clock does) is re-based so mission time
    continues; ``reboots`` counts them. Until then the clock runs on from its newest stamp.
    A stamp more than :data:`JUMP_TOLERANCE_S` ahead of where the clock can be changes nothing
    either (``jumped_stamps`` counts it; :meth:`observe` then returns the time as if it had not
    come) unless the same proof shows the vehicle's clock was set forward: then it is re-based
    like a reboot (``jumps`` counts those). The rate is measured over the last ``window_wall_s``
    of wall time: 30 s, so that stamps in whole seconds (a GPS receiver's $GPRMC) read at 1 Hz
    give it within a few per cent.
    """

    def __init__(self, window_wall_s: float = 30.0) -> None:
        self.window_wall_s = window_wall_s
        self.rate = 1.0
        self.stamps_seen = 0
        self.late_stamps = 0
        self.reboots = 0
        self.jumped_stamps = 0
        self.jumps = 0
        self._rate_measured = False
        self._offset: float | None = None
        self._newest: float | None = None
        self._anchor_t: float | None = None
        self._anchor_wall = 0.0
        self._last_out = 0.0
        self._samples: deque[tuple[float, float]] = deque()
        self._behind: list[tuple[float, float]] = []  # (wall, stamp) of a possible reboot
        self._ahead: list[tuple[float, float]] = []   # (wall, stamp) of a possible forward leap

    def observe(self, stamp: float, wall: float) -> float:
        """Record a vehicle stamp (s) received at ``wall`` (s); return mission time at ``wall``."""
        self.stamps_seen += 1
        if self._offset is None or self._newest is None:
            base = self.now(wall) if self._anchor_t is not None else 0.0
            self._offset = base - stamp
            self._newest = stamp
        elif stamp <= self._newest:
            if not self._run_confirmed(self._behind, stamp, wall):
                self.late_stamps += 1
                return self.now(wall)
            self.reboots += 1
            self._rebase(stamp, wall)
        elif self._leaps(stamp, wall):
            if not self._run_confirmed(self._ahead, stamp, wall):
                self.jumped_stamps += 1
                return self.now(wall)
            self.jumps += 1
            self._rebase(stamp, wall)
        else:
            self._newest = stamp
            self._behind.clear()
            self._ahead.clear()
        self._samples.append((wall, stamp))
        while len(self._samples) > 2 and wall - self._samples[0][0] > self.window_wall_s:
            self._samples.popleft()
        w0, s0 = self._samples[0]
        if wall - w0 >= 0.02 and stamp > s0:
            self.rate = min(MAX_RATE, max(0.01, (stamp - s0) / (wall - w0)))
            self._rate_measured = True
        self._anchor_t, self._anchor_wall = stamp + self._offset, wall
        return self.now(wall)

    def _leaps(self, stamp: float, wall: float) -> bool:
        """A stamp newer than the newest but farther ahead than the clock can have run since."""
        assert self._newest is not None
        bound = 4.0 * self.rate if self._rate_measured else MAX_RATE
        return stamp - self._newest > JUMP_TOLERANCE_S + bound * max(0.0, wall - self._anchor_wall)

    def _rebase(self, stamp: float, wall: float) -> None:
        """The vehicle's clock has a new origin: mission time carries straight on from it."""
        self._offset = self.now(wall) - stamp
        self._newest = stamp
        self._samples.clear()
        self._behind.clear()
        self._ahead.clear()

    def _run_confirmed(self, run: list[tuple[float, float]], stamp: float, wall: float) -> bool:
        """A stamp off the clock (behind the newest, or leaping ahead): True once enough of them
        count up in a row from one another as the wall clock does (a reboot, or a clock set)."""
        if run:
            w0, s0 = run[0]
            expected = self.rate * (wall - w0)
            if stamp <= run[-1][1] or abs((stamp - s0) - expected) > 0.2 + 0.2 * expected:
                run.clear()  # not counting up with the wall clock: stray frames, not a new origin
        run.append((wall, stamp))
        if len(run) < REBOOT_CONFIRM_STAMPS or wall - run[0][0] < REBOOT_CONFIRM_WALL_S:
            return False
        run.clear()
        return True

    def now(self, wall: float) -> float:
        """Estimated mission time (s) at wall time ``wall``."""
        if self._anchor_t is None:
            self._anchor_t, self._anchor_wall = 0.0, wall
        t = self._anchor_t + max(0.0, wall - self._anchor_wall) * self.rate
        self._last_out = max(t, self._last_out)
        return self._last_out

    @property
    def rate_measured(self) -> bool:
        """True once two stamps far enough apart have measured the vehicle clock's rate."""
        return self._rate_measured

    def wall_seconds(self, vehicle_s: float) -> float:
        """Wall seconds that ``vehicle_s`` of vehicle time take at the measured rate."""
        return vehicle_s / self.rate


def wall_clock() -> float:
    """The wall clock the links use for their timeouts (monotonic seconds)."""
    return time.monotonic()
