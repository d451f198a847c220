"""Hand-target sources: where the operator's hand moves each handle, `sample(t) -> (x8, v8)`.

A hand target is an 8-vector [x, y, z, rx, ry, rz, trigger, rotation]: handle position (m, world), handle
orientation (XYZ Euler, rad, world) and the two finger joints (rad); v8 its rate.
"""

from __future__ import annotations

import bisect

import numpy as np

from cdpr_gym.inputs.keyboard import JOG_KEYS, KeyReader

__all__ = ["RateLimitedTarget", "WaypointTrajectory", "ReplayTrajectory", "KeyboardTarget"]


def _speed_limits(max_speed: float, max_ang_speed: float) -> np.ndarray:
    return np.array([max_speed] * 3 + [max_ang_speed] * 5)


class RateLimitedTarget:
    """Moves toward a goal (8,) set at any time, at most max_speed m/s (position) and max_ang_speed rad/s
    (orientation, fingers) per component; the online form of a waypoint trajectory."""

    def __init__(self, start: np.ndarray, max_speed: float = 0.3, max_ang_speed: float = 2.0) -> None:
        self.target = np.asarray(start, dtype=float).copy()
        self.goal = self.target.copy()
        self.limits = _speed_limits(max_speed, max_ang_speed)
        self._t: float | None = None
        self._v = np.zeros(8)

    def set_goal(self, goal: np.ndarray) -> None:
        """New goal (8,); NaN entries keep the current goal's value."""
        goal = np.asarray(goal, dtype=float)
        self.goal = np.where(np.isnan(goal), self.goal, goal)

    def reached(self, tol: float = 1e-9) -> bool:
        """Whether the moving target has arrived at the goal."""
        return bool(np.all(np.abs(self.goal - self.target) <= tol))

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        dt = 0.0 if self._t is None else max(t - self._t, 0.0)
        self._t = t
        if dt > 0:
            reach = self.limits * dt
            step = np.minimum(np.maximum(self.goal - self.target, -reach), reach)
            self.target = self.target + step
            self._v = step / dt
        return self.target, self._v


class WaypointTrajectory:
    """Scripted hand motion through waypoints (N, 8) with bounded speed: each segment is a quintic
    (minimum-jerk) blend whose peak speed stays within max_speed (m/s) / max_ang_speed (rad/s); holds
    (N,) s wait at each waypoint; starts at t0 s."""

    def __init__(
        self,
        waypoints: np.ndarray,
        max_speed: float = 0.2,
        max_ang_speed: float = 1.5,
        holds: np.ndarray | float = 0.0,
        t0: float = 0.0,
    ) -> None:
        self.waypoints = np.atleast_2d(np.asarray(waypoints, dtype=float))
        if self.waypoints.shape[1] != 8:
            raise ValueError(f"waypoints: expected shape (N, 8), got {self.waypoints.shape}")
        lim = _speed_limits(max_speed, max_ang_speed)
        n = len(self.waypoints)
        holds = np.broadcast_to(np.asarray(holds, dtype=float), (n,))
        # quintic blend: peak speed = 1.875 × distance / duration
        wp = self.waypoints
        durations = [float(np.max(1.875 * np.abs(b - a) / lim)) for a, b in zip(wp[:-1], wp[1:], strict=True)]
        self.segments = []  # (start s, end s, a, b)
        t = t0 + holds[0]
        for k, d in enumerate(durations):
            self.segments.append((t, t + d, self.waypoints[k], self.waypoints[k + 1]))
            t += d + holds[k + 1]
        self._ends = [end for _, end, _, _ in self.segments]
        self.t0 = t0
        self.duration = t - t0

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        k = bisect.bisect_right(self._ends, t)  # the first segment that has not ended by t
        if k == len(self.segments):
            return self.waypoints[-1], np.zeros(8)
        start, end, a, b = self.segments[k]
        if t < start:  # holding at a before this segment
            return a, np.zeros(8)
        s = (t - start) / (end - start)
        blend = s**3 * (10 - 15 * s + 6 * s * s)
        rate = 30 * s**2 * (1 - s) ** 2 / (end - start)
        return a + blend * (b - a), rate * (b - a)


class ReplayTrajectory:
    """Replay of recorded hand motion: times (N,) s and targets (N, 8), linearly interpolated (held outside),
    shifted to start at t0 s."""

    def __init__(self, times: np.ndarray, targets: np.ndarray, t0: float = 0.0) -> None:
        self.times = np.asarray(times, dtype=float) - float(np.asarray(times, dtype=float)[0]) + t0
        self.targets = np.asarray(targets, dtype=float)
        if self.targets.shape != (len(self.times), 8):
            raise ValueError(f"targets: expected shape ({len(self.times)}, 8), got {self.targets.shape}")
        if np.any(np.diff(self.times) <= 0):
            raise ValueError("times: must be strictly increasing")

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        k = int(np.searchsorted(self.times, t, side="right"))
        if k == 0:
            return self.targets[0], np.zeros(8)
        if k >= len(self.times):
            return self.targets[-1], np.zeros(8)
        t0, t1 = self.times[k - 1], self.times[k]
        v = (self.targets[k] - self.targets[k - 1]) / (t1 - t0)
        return self.targets[k - 1] + (t - t0) * v, v


class KeyboardTarget:
    """Jog the hand target from the keyboard (JOG_KEYS: w/s ±x, a/d ±y, e/c ±z by `step` m per key, u/j i/k o/l
    ±roll/pitch/yaw and t/g trigger, y/h rotation by `ang_step` rad), smoothed by a RateLimitedTarget.
    keys: a KeyReader, or any object with keys() (e.g. a KeyboardButtons' leftovers)."""

    def __init__(self, start: np.ndarray, keys=None, step: float = 0.01, ang_step: float = 0.05) -> None:
        self.keys = keys if keys is not None else KeyReader()
        self.smooth = RateLimitedTarget(start)
        self.steps = np.array([step] * 3 + [ang_step] * 5)

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        for key in self.keys.keys():
            if key in JOG_KEYS:
                i, sign = JOG_KEYS[key]
                goal = self.smooth.goal.copy()
                goal[i] += sign * self.steps[i]
                self.smooth.set_goal(goal)
        return self.smooth.sample(t)
