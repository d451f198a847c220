"""Where a task's table layout lies for a follower.

Tasks and their experts are written for the seed follower's table: its arms stand at x = -0.30, y = ±0.30, and a
task's objects, zones and free-space heights (carry, approach, hand-over points) lie within x ∈ [-0.05, 0.25],
|y| ≤ 0.46, z ≤ 0.26 m. A follower whose arms reach less (the SO-ARM's ~0.3 m) declares a Layout: a layout point
(x, y, z) lies at (x0 + s·x, s·y, s·z) in the world, so the arrangement shrinks toward the arms without changing its
shape. What belongs to the objects and grippers keeps its size: object dimensions, grasp heights above an object,
success tolerances. The seed's layout is the identity (x0 = 0, s = 1: every value unchanged, bit for bit).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Layout", "IDENTITY"]


@dataclass(frozen=True)
class Layout:
    """scale s (1 = the seed's table), x0 (m): where the layout's x = 0 lies in the world."""

    scale: float = 1.0
    x0: float = 0.0

    def xy(self, x: float, y: float) -> tuple[float, float]:
        """World (x, y) (m) of a layout table point."""
        return self.x0 + self.scale * x, self.scale * y

    def point(self, p) -> np.ndarray:
        """World (x, y, z) (m) of a layout point."""
        x, y, z = p
        return np.array([self.x0 + self.scale * x, self.scale * y, self.scale * z])

    def height(self, z: float) -> float:
        """World height (m) of a free-space layout height (a carry or approach height, not a grasp height)."""
        return self.scale * z


IDENTITY = Layout()
