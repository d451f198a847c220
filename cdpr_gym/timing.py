"""Control steps on a fixed physics step: any control rate, exact on average.

A control step of `control_dt` s runs whole physics steps of `physics_dt` s; when control_dt is not a multiple of
physics_dt the count alternates (30 fps on the 1 ms physics: 33, 34, 33 ms, ...) so that after k control steps
exactly round(k · control_dt / physics_dt) physics steps have run (ties round up). The count of the next step
follows from the physics steps elapsed so far alone, so a restored simulation state (its time) picks up the
same schedule. RealTime paces a loop to the wall clock instead (a person watching or driving the sim).
"""

from __future__ import annotations

import math
import time
from fractions import Fraction

__all__ = ["MIN_FPS", "MAX_FPS", "RealTime", "StepClock", "check_fps"]

MIN_FPS, MAX_FPS = 1, 1000  # control rates (Hz) on the 1 kHz physics: at most one control step per physics step


def check_fps(fps, field: str = "fps") -> int:
    """fps as an int, or ValueError naming `field` unless it is a whole number in MIN_FPS..MAX_FPS."""
    ok = isinstance(fps, int | float) and not isinstance(fps, bool) and math.isfinite(fps) and fps == int(fps)
    if not ok or not MIN_FPS <= fps <= MAX_FPS:
        raise ValueError(f"{field}: must be a whole number of frames per second in {MIN_FPS}..{MAX_FPS}, got {fps!r}")
    return int(fps)


class StepClock:
    """The physics-step schedule of control steps of `control_dt` s on physics steps of `physics_dt` s
    (control_dt >= physics_dt). The ratio is taken as a fraction with a denominator <= 10000 (1/fps s: exact)."""

    def __init__(self, control_dt: float, physics_dt: float) -> None:
        control_dt, physics_dt = float(control_dt), float(physics_dt)
        if not (math.isfinite(control_dt) and math.isfinite(physics_dt) and physics_dt > 0):
            raise ValueError(f"control_dt: must be finite, got {control_dt} (physics step {physics_dt})")
        ratio = Fraction(control_dt / physics_dt).limit_denominator(10_000)
        if ratio < 1:
            raise ValueError(f"control_dt: must be at least the physics step {physics_dt} s, got {control_dt}")
        self.control_dt, self.physics_dt = control_dt, physics_dt
        self._p, self._q = ratio.numerator, ratio.denominator
        self.steps_per_control = float(ratio)  # physics steps per control step, on average

    def elapsed(self, k: int) -> int:
        """Physics steps after k control steps: round(k · control_dt / physics_dt), ties up."""
        return (2 * k * self._p + self._q) // (2 * self._q)

    def next_steps(self, elapsed: int) -> int:
        """Physics steps of the next control step when `elapsed` physics steps have run: up to the next
        elapsed(k) (>= 1; off the schedule, to the next point on it)."""
        k = (elapsed * self._q) // self._p
        while self.elapsed(k) <= elapsed:
            k += 1
        return self.elapsed(k) - elapsed

    @property
    def exact(self) -> bool:
        """Whether every control step runs the same number of physics steps."""
        return self._q == 1


class RealTime:
    """Paces a loop to the wall clock, `period` s per tick (a person watching or driving a sim): a tick waits
    until its slot; late ticks (a busy machine oversleeps) run at once until the loop has caught up, unless it
    fell more than `slack` s behind (then it starts again from now)."""

    def __init__(self, period: float, slack: float = 0.25) -> None:
        self.period, self.slack = float(period), float(slack)
        self._next: float | None = None

    def wait(self) -> None:
        now = time.perf_counter()
        self._next = now if self._next is None or now - self._next > self.slack else self._next + self.period
        if self._next > now:
            time.sleep(self._next - now)
