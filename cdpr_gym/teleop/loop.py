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

__all__ = ["MasterLoop", "MasterLoopFault", "CycleTrace", "loop_stats"]


class MasterLoopFault(DeviceError):
    """The master loop stopped: missed deadlines in a row or a device fault (`cause`); the device is safe."""

    def __init__(self, message: str, cause: BaseException | None = None):
        super().__init__(message)
        self.cause = cause


class MasterLoop:
    """Runs `cycle(t)` every `period` s on a daemon thread with deadline accounting.

    device: what the cycle drives; its `safe()` (or, without one, `close()`) is called on a fault.
    max_misses: whole periods in a row without a write that fault the loop. warmup: first cycles not held to the
    deadline (the core's cold FK start). history: periods kept for the statistics. t0: the perf_counter s its `t`
    counts from (default: now; perf_counter is one clock for every process on the machine).
    """

    def __init__(self, cycle: Callable[[float], None], device, period: float = 0.002, max_misses: int = 10,
                 warmup: int = 5, history: int = 1 << 18, name: str = "master-loop", t0: float | None = None):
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
        self.t0 = time.perf_counter() if t0 is None else float(t0)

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

    def run(self) -> None:
        """Run the loop in the calling thread (a loop process's main thread) until stop() or a fault."""
        self._stop.clear()
        self._run()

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
        """See `loop_stats`."""
        return loop_stats(self.period, self.cycles, self.overruns, self.max_misses_in_row, self._periods, self._work)


def loop_stats(period: float, cycles: int, overruns: int, max_misses_in_row: int, periods, work) -> dict:
    """A loop's deadline statistics: period_s, cycles, overruns, max_misses_in_row; period_ms and cycle_ms (work
    per cycle) p50/p99/max; rate_hz p50 and p1 (the rate of the p50 and p99 periods). periods, work: s."""
    periods = np.array(periods, dtype=float) if len(periods) else np.array([np.nan])
    work = np.array(work, dtype=float) if len(work) else np.array([np.nan])
    p50, p99 = np.percentile(periods, [50, 99])
    return {
        "period_s": float(period),
        "cycles": int(cycles),
        "overruns": int(overruns),
        "max_misses_in_row": int(max_misses_in_row),
        "period_ms": {"p50": float(p50 * 1e3), "p99": float(p99 * 1e3), "max": float(periods.max() * 1e3)},
        "cycle_ms": {"p50": float(np.percentile(work, 50) * 1e3), "p99": float(np.percentile(work, 99) * 1e3)},
        "rate_hz": {"p50": float(1.0 / p50), "p1": float(1.0 / p99)},
    }


class CycleTrace:
    """What each real-device cycle read and made, for a measurement against the truth (the HIL rig): the cycle's
    end (perf_counter s, a clock shared by every process on the machine), and per side the reading's spool counts
    and the FK position (3,) m. `arrays()` gives them as numpy arrays: {"t": (N,), side: {"counts": (N, m),
    "pos": (N, 3)}}."""

    def __init__(self) -> None:
        self.t: list[float] = []
        self.counts: tuple[list, list] = ([], [])
        self.pos: tuple[list, list] = ([], [])

    def __len__(self) -> int:
        return len(self.t)

    def add(self, t: float, readings, out) -> None:
        self.t.append(t)
        for k, (r, o) in enumerate(zip(readings, (out.left, out.right), strict=True)):
            self.counts[k].append(r.spool_counts)
            self.pos[k].append(o.pose[:3])

    @classmethod
    def from_arrays(cls, arrays: dict) -> CycleTrace:
        """The trace `arrays()` gave (e.g. sent from a loop process)."""
        trace = cls()
        trace.t = list(arrays["t"])
        for k, s in enumerate(("left", "right")):
            trace.counts[k].extend(arrays[s]["counts"])
            trace.pos[k].extend(arrays[s]["pos"])
        return trace

    def arrays(self) -> dict:
        sides = ("left", "right")
        return {"t": np.array(self.t, dtype=float),
                **{s: {"counts": np.array(self.counts[k], dtype=np.int64).reshape(len(self.t), -1),
                       "pos": np.array(self.pos[k], dtype=float).reshape(len(self.t), 3)}
                   for k, s in enumerate(sides)}}
