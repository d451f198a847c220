"""The master loop on its own thread for a real device: read → core cycle → write at a fixed period.

`MasterLoop` calls `cycle(t)` (t: s since start) every `period` s on a thread of its own, so the cables keep
their tensions while the env side steps, renders and records. Deadline accounting: cycle k is due at its slot
start + period; a cycle that ends after that is an overrun (counted), the next one starts at once (missed slots
are dropped, not made up). The safety rule is about stale cables: when `max_misses` whole periods in a row pass
without a write (the gap between two writes exceeds (max_misses + 1)·period), the device goes to its safe state
and the loop stops with a `MasterLoopFault`. A loop that runs a little slower than its period (a loaded machine)
thus keeps running and reports its overruns; a stalled one ends safe. A device fault raised by the cycle (a
`DynamixelFault` naming the hand) stops it the same way. Either reaches the env side on its next call of
`check()`. The env side takes `lock` to change what the cycle uses (reset, feedback); the cycle runs under it.
"""

from __future__ import annotations

import collections
import threading
import time
from collections.abc import Callable

import numpy as np

from cdpr_gym.errors import DeviceError, ValidationError

__all__ = ["MasterLoop", "MasterLoopFault"]


class MasterLoopFault(DeviceError):
    """The master loop stopped: missed deadlines in a row or a device fault (`cause`); the device is safe."""

    def __init__(self, message: str, cause: BaseException | None = None):
        super().__init__(message)
        self.cause = cause


class MasterLoop:
    """Runs `cycle(t)` every `period` s on a daemon thread with deadline accounting.

    device: what the cycle drives; its `safe()` (or, without one, `close()`) is called on a fault.
    max_misses: whole periods in a row without a write that fault the loop. warmup: first cycles not held to the
    deadline (the core's cold FK start). history: periods kept for the statistics.
    """

    def __init__(self, cycle: Callable[[float], None], device, period: float = 0.002, max_misses: int = 10,
                 warmup: int = 5, history: int = 1 << 18, name: str = "master-loop"):
        if not period > 0:
            raise ValidationError(f"period: must be > 0 s, got {period}")
        if max_misses < 1:
            raise ValidationError(f"max_misses: must be >= 1, got {max_misses}")
        self.cycle, self.device = cycle, device
        self.period, self.max_misses, self.warmup = float(period), int(max_misses), int(warmup)
        self.name = name
        self.lock = threading.RLock()
        self.fault: BaseException | None = None
        self._periods: collections.deque = collections.deque(maxlen=history)
        self._work: collections.deque = collections.deque(maxlen=history)
        self.cycles = self.overruns = self.misses_in_row = self.max_misses_in_row = 0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.t0 = time.perf_counter()

    @property
    def running(self) -> bool:
        """Whether the loop thread is alive."""
        return self._thread is not None and self._thread.is_alive()

    def now(self) -> float:
        """s since the loop's start (the `t` it gives the cycle)."""
        return time.perf_counter() - self.t0

    def start(self) -> None:
        """Start the thread."""
        if self.running:
            return
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name=self.name, daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Stop the thread and wait for it (the device is left as the last cycle wrote it)."""
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=5.0)
        self._thread = None

    def check(self) -> None:
        """Raise the loop's fault, if it stopped on one."""
        if self.fault is not None:
            raise self.fault

    def _safe(self) -> None:
        try:
            getattr(self.device, "safe", self.device.close)()
        except Exception:  # the device may be gone (the bus watchdog stops the motors then)
            pass

    def _run(self) -> None:
        slot = time.perf_counter()
        last_start = last_end = None
        while not self._stop.is_set():
            start = time.perf_counter()
            if last_start is not None:
                self._periods.append(start - last_start)
            last_start = start
            try:
                with self.lock:
                    self.cycle(start - self.t0)
            except Exception as exc:  # a device fault (names the hand) or a bug: stop in the safe state
                self._safe()
                self.fault = exc if isinstance(exc, DeviceError) else MasterLoopFault(
                    f"master loop: cycle failed ({type(exc).__name__}: {exc}); safe state applied", exc)
                return
            end = time.perf_counter()
            self._work.append(end - start)
            self.cycles += 1
            gap, last_end = (end - (start if last_end is None else last_end)), end
            deadline = slot + self.period
            if self.cycles <= self.warmup:
                slot = max(deadline, end)
                self._stop.wait(max(0.0, slot - time.perf_counter()))
                continue
            # whole periods the cables went without a write, before this one
            self.misses_in_row = max(0, int(gap / self.period) - 1)
            self.max_misses_in_row = max(self.max_misses_in_row, self.misses_in_row)
            if self.misses_in_row >= self.max_misses:
                self._safe()
                self.fault = MasterLoopFault(
                    f"master loop: {self.misses_in_row} missed deadlines in a row: no write for {gap * 1e3:.1f} ms "
                    f"(period {self.period * 1e3:.2f} ms, last cycle {(end - start) * 1e3:.2f} ms); safe state applied")
                return
            if end > deadline:
                self.overruns += 1
                slot = end  # drop the missed slots
            else:
                slot = deadline
                self._stop.wait(max(0.0, slot - time.perf_counter()))

    def reset_stats(self) -> None:
        """Forget the periods and counters measured so far."""
        with self.lock:
            self._periods.clear()
            self._work.clear()
            self.cycles = self.overruns = self.max_misses_in_row = 0

    def stats(self) -> dict:
        """cycles, overruns, max_misses_in_row; period_ms and cycle_ms (work per cycle) p50/p99/max; rate_hz
        p50 and p1 (the rate of the p50 and p99 periods)."""
        periods = np.array(self._periods) if self._periods else np.array([np.nan])
        work = np.array(self._work) if self._work else np.array([np.nan])
        p50, p99 = np.percentile(periods, [50, 99])
        return {
            "period_s": self.period,
            "cycles": self.cycles,
            "overruns": self.overruns,
            "max_misses_in_row": self.max_misses_in_row,
            "period_ms": {"p50": p50 * 1e3, "p99": p99 * 1e3, "max": float(periods.max() * 1e3)},
            "cycle_ms": {"p50": float(np.percentile(work, 50) * 1e3), "p99": float(np.percentile(work, 99) * 1e3)},
            "rate_hz": {"p50": float(1.0 / p50), "p1": float(1.0 / p99)},
        }
