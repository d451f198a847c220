"""Haptics: virtual fixtures (ellipsoid, box, plane; composable) and the vibration pattern.

The paper's fixture: outside the ellipsoidal virtual wall the cables render a repulsive force σ·q̂ toward the
centre, σ pulsed at high frequency so the operator notices it and re-centres with the clutch.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Protocol

import numpy as np

__all__ = [
    "Vibration",
    "VirtualFixture",
    "EllipsoidFixture",
    "BoxFixture",
    "PlaneFixture",
    "FixtureSet",
]


@dataclasses.dataclass(frozen=True)
class Vibration:
    """Pulsed vibration: a `frequency` (Hz) sine of `amplitude` (N) on during `duty` of every `period` (s)."""

    amplitude: float = 1.5
    frequency: float = 80.0
    period: float = 0.25
    duty: float = 0.5

    def __call__(self, t: float) -> float:
        """Added force magnitude at time t (s), N."""
        if (t % self.period) >= self.duty * self.period:
            return 0.0
        return self.amplitude * math.sin(2.0 * math.pi * self.frequency * t)


class VirtualFixture(Protocol):
    """A region the handle should stay in: `contains(p)` and the restoring force (3,) N at p (m), time t (s)."""

    def contains(self, p: np.ndarray) -> bool: ...

    def force(self, p: np.ndarray, t: float) -> np.ndarray: ...


def _pulse(gain: float, vibration: Vibration | None, t: float) -> float:
    return max(0.0, gain + (vibration(t) if vibration is not None else 0.0))


@dataclasses.dataclass
class EllipsoidFixture:
    """Ellipsoidal virtual wall: centre (3,) m, radii (3,) m (a, b, c); σ = gain (N) plus vibration."""

    centre: np.ndarray
    radii: np.ndarray
    gain: float = 3.0
    vibration: Vibration | None = dataclasses.field(default_factory=Vibration)

    def __post_init__(self) -> None:
        self.centre = np.asarray(self.centre, dtype=float).copy()
        self.radii = np.asarray(self.radii, dtype=float).copy()
        if self.centre.shape != (3,) or self.radii.shape != (3,) or np.any(self.radii <= 0):
            raise ValueError("EllipsoidFixture: centre and radii must be (3,), radii > 0")

    def level(self, p: np.ndarray) -> float:
        """Σ((p − centre)/radii)²: ≤ 1 inside (scalar math: one handle position per control cycle)."""
        x, y, z = np.asarray(p, dtype=float).tolist()
        (cx, cy, cz), (a, b, c) = self.centre.tolist(), self.radii.tolist()
        return ((x - cx) / a) ** 2 + ((y - cy) / b) ** 2 + ((z - cz) / c) ** 2

    def contains(self, p: np.ndarray) -> bool:
        return self.level(p) <= 1.0

    def force(self, p: np.ndarray, t: float) -> np.ndarray:
        """Zero inside; outside σ(t)·q̂ toward the centre, q̂ = (centre − p)/‖centre − p‖."""
        if self.level(p) <= 1.0:
            return np.zeros(3)
        d = self.centre - np.asarray(p, dtype=float)
        return d * (_pulse(self.gain, self.vibration, t) / math.sqrt(float(d @ d)))


@dataclasses.dataclass
class BoxFixture:
    """Axis-aligned box lower..upper (3,) m; outside, σ(t) along the direction back into the box."""

    lower: np.ndarray
    upper: np.ndarray
    gain: float = 3.0
    vibration: Vibration | None = None

    def contains(self, p: np.ndarray) -> bool:
        p = np.asarray(p, dtype=float)
        return bool(np.all(p >= self.lower) and np.all(p <= self.upper))

    def force(self, p: np.ndarray, t: float) -> np.ndarray:
        p = np.asarray(p, dtype=float)
        d = np.clip(p, self.lower, self.upper) - p
        n = np.linalg.norm(d)
        return np.zeros(3) if n == 0.0 else _pulse(self.gain, self.vibration, t) * d / n


@dataclasses.dataclass
class PlaneFixture:
    """Half-space {p : normal·(p − point) ≥ 0}; outside, σ(t) along the unit normal."""

    point: np.ndarray
    normal: np.ndarray
    gain: float = 3.0
    vibration: Vibration | None = None

    def __post_init__(self) -> None:
        self.point = np.asarray(self.point, dtype=float)
        self.normal = np.asarray(self.normal, dtype=float) / np.linalg.norm(self.normal)

    def contains(self, p: np.ndarray) -> bool:
        return float(self.normal @ (np.asarray(p, dtype=float) - self.point)) >= 0.0

    def force(self, p: np.ndarray, t: float) -> np.ndarray:
        return np.zeros(3) if self.contains(p) else _pulse(self.gain, self.vibration, t) * self.normal


@dataclasses.dataclass
class FixtureSet:
    """Intersection of fixtures: inside when inside all; the force is the sum over violated ones."""

    fixtures: list

    def contains(self, p: np.ndarray) -> bool:
        return all(f.contains(p) for f in self.fixtures)

    def force(self, p: np.ndarray, t: float) -> np.ndarray:
        return sum((f.force(p, t) for f in self.fixtures), np.zeros(3))
