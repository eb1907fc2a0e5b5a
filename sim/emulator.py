"""What the frontseat emulators share: a simulation stepped K times faster than the wall clock.

Subclasses hold ``vehicle`` (a :class:`sim.vehicle.SimVehicle`), ``step_s`` (s of simulated
time per step), ``time_warp`` (K), ``_stop`` (threading.Event), ``_lock`` and ``_inject`` (raw
bytes queued by tests), and implement ``_step()`` (advance the simulation one step and talk),
``_deliver(data)`` (send injected bytes) and ``_io(wait)`` (serve the link for up to ``wait`` s).
"""

from __future__ import annotations

import threading
import time
from typing import Any

#: after a stall (a busy machine), simulated time catches up by at most this much (s)
MAX_CATCH_UP_S = 2.0


class TimeWarpedEmulator:
    """The time-warp loop and the test hooks common to the Iver2 and MAVLink emulators."""

    vehicle: Any
    step_s: float
    time_warp: float
    _stop: threading.Event
    _lock: threading.Lock
    _inject: list[bytes]
    thread_name = "frontseat-emulator"
    _thread: threading.Thread | None = None

    def start(self) -> Any:
        """Run the emulator in a daemon thread."""
        self._thread = threading.Thread(target=self._run, name=self.thread_name, daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop the thread, then close the link."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        self._close()

    def inject(self, data: bytes) -> None:
        """Send raw bytes to the backseat (tests: garbage, mutated sentences)."""
        with self._lock:
            self._inject.append(bytes(data))

    def __enter__(self) -> Any:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def _run(self) -> None:
        wall0, sim0 = time.monotonic(), self.vehicle.time_s
        while not self._stop.is_set():
            now = time.monotonic()
            due = sim0 + (now - wall0) * self.time_warp
            lag = due - self.vehicle.time_s
            if lag > MAX_CATCH_UP_S:
                # the process was stalled (a busy machine): simulated time pauses with it, rather
                # than jumping ahead past command timeouts the backseat had no chance to meet
                wall0 += (lag - MAX_CATCH_UP_S) / self.time_warp
                due = self.vehicle.time_s + MAX_CATCH_UP_S
            if due - self.vehicle.time_s >= 2 * self.step_s:
                # behind (a busy machine): first take what came meanwhile, at the time it was sent
                # for, so a command waiting in the socket is not timed out by the catch-up
                self._io(0.0)
            while self.vehicle.time_s + self.step_s <= due + 1e-9:
                self._step()
            with self._lock:
                pending, self._inject = self._inject, []
            for data in pending:
                self._deliver(data)
            self._io(max(0.0, min(0.02, (self.vehicle.time_s + self.step_s - due) / self.time_warp)))

    # to be provided by the emulator
    def _close(self) -> None: raise NotImplementedError
    def _step(self) -> None: raise NotImplementedError
    def _deliver(self, data: bytes) -> None: raise NotImplementedError
    def _io(self, wait: float) -> None: raise NotImplementedError
