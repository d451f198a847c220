"""Clutch and master→follower mapping (the paper's eqs. for X_m and X_s), per hand and for both hands.

Per hand: X_m = [q_t − q_t0, q_m] (8,) and the follower target
X_s = [x_o + s·R_mf·(q_t − q_t0), orientation, gripper, rail] (8,), where the gimbal's roll/pitch/yaw map
1:1 through the fixed master→follower frame rotation R_mf (`frame`), the trigger (rad) maps to the gripper
opening (0 closed … 1 open) and the gimbal's rotation joint (rad) to the follower's rail carriage (m).
Engaging latches q_t0 at the current handle position and x_o at the current follower target, so the follower
never jumps. While the handle is outside the fixture (or FK failed) the follower target is held; on return x_o
is re-latched, again without a jump.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from cdpr_gym.core.kinematics import euler_entries, euler_from_rotation, rotation_entries, rotation_xyz

__all__ = ["HandMapping", "MappingOutput", "DualMapping"]


@dataclasses.dataclass(slots=True)
class MappingOutput:
    """X_m (8,), X_s (8,) follower target, engaged (clutch closed), halted (target held this cycle)."""

    X_m: np.ndarray
    X_s: np.ndarray
    engaged: bool
    halted: bool


class HandMapping:
    """One hand's clutch and mapping.

    scale: translation scaling s (follower m per master m). frame: R_mf (3, 3), the master → follower frame
    rotation. follower_home (8,): the follower target before the first engage. orientation_offset (3,) rad:
    follower orientation at gimbal zero (XYZ Euler). trigger_open/trigger_closed: trigger angles (rad) of
    gripper 1 and 0. rail_gain (m/rad), rail_offset (m), rail_range (lo, hi) m: rail carriage per gimbal
    rotation joint angle.
    """

    def __init__(
        self,
        follower_home: np.ndarray,
        scale: float = 1.0,
        frame: np.ndarray | None = None,
        orientation_offset: np.ndarray | None = None,
        trigger_open: float = 0.0,
        trigger_closed: float = 0.6,
        rail_gain: float = 0.1,
        rail_offset: float = 0.0,
        rail_range: tuple[float, float] = (-np.inf, np.inf),
    ) -> None:
        home = np.asarray(follower_home, dtype=float)
        if home.shape != (8,) or not np.all(np.isfinite(home)):
            raise ValueError(f"mapping.follower_home: expected 8 finite values, got {home.shape}")
        if not (np.isfinite(scale) and scale > 0):
            raise ValueError(f"mapping.scale: must be > 0, got {scale}")
        self.scale = float(scale)
        R = np.eye(3) if frame is None else np.array(frame, dtype=float)
        if R.shape != (3, 3) or not np.allclose(R @ R.T, np.eye(3), atol=1e-9):
            raise ValueError("mapping.frame: must be a 3×3 rotation matrix")
        R.flags.writeable = False
        self._frame = R
        offset = home[3:6] if orientation_offset is None else np.asarray(orientation_offset, dtype=float)
        self.orientation_offset = rotation_xyz(offset)
        self._back = R.T @ self.orientation_offset  # R_mfᵀ·R_offset, constant
        self._frame9, self._back9 = tuple(R.ravel().tolist()), tuple(self._back.ravel().tolist())  # hot path
        if trigger_open == trigger_closed:
            raise ValueError("mapping.trigger_closed: must differ from trigger_open")
        self.trigger_open, self.trigger_closed = float(trigger_open), float(trigger_closed)
        self.rail_gain, self.rail_offset = float(rail_gain), float(rail_offset)
        self.rail_range = tuple(map(float, rail_range))
        self.home = home.copy()
        self.reset()

    def reset(self) -> None:
        """Disengaged, follower target at follower_home."""
        self.engaged = False
        self.q_t0 = np.zeros(3)
        self.x_o = self.home[:3].copy()
        self.X_s = self.home.copy()
        self._holding = False

    @property
    def frame(self) -> np.ndarray:
        """R_mf (3, 3), read-only: the master → follower frame rotation."""
        return self._frame

    def follower_orientation(self, gimbal_rpy: np.ndarray) -> np.ndarray:
        """Follower XYZ Euler angles (3,) rad for gimbal roll, pitch, yaw (rad), 1:1 through R_mf."""
        return np.array(self._follower_euler(*np.asarray(gimbal_rpy, dtype=float).tolist()))

    def _follower_euler(self, a: float, b: float, c: float) -> tuple[float, float, float]:
        """follower_orientation in scalar math: euler(R_mf · Rxyz(a, b, c) · R_mfᵀ·R_offset) (hot path)."""
        g0, g1, g2, g3, g4, g5, g6, g7, g8 = rotation_entries(a, b, c)
        k0, k1, k2, k3, k4, k5, k6, k7, k8 = self._back9
        p = (g0 * k0 + g1 * k3 + g2 * k6, g0 * k1 + g1 * k4 + g2 * k7, g0 * k2 + g1 * k5 + g2 * k8,
             g3 * k0 + g4 * k3 + g5 * k6, g3 * k1 + g4 * k4 + g5 * k7, g3 * k2 + g4 * k5 + g5 * k8,
             g6 * k0 + g7 * k3 + g8 * k6, g6 * k1 + g7 * k4 + g8 * k7, g6 * k2 + g7 * k5 + g8 * k8)
        r0, r1, r2, r3, r4, r5, r6, r7, r8 = self._frame9
        m00 = r0 * p[0] + r1 * p[3] + r2 * p[6]
        m01 = r0 * p[1] + r1 * p[4] + r2 * p[7]
        m02 = r0 * p[2] + r1 * p[5] + r2 * p[8]
        m12 = r3 * p[2] + r4 * p[5] + r5 * p[8]
        m22 = r6 * p[2] + r7 * p[5] + r8 * p[8]
        return euler_entries(m00, m01, m02, m12, m22)

    def gripper(self, trigger: float) -> float:
        """Gripper opening 0 (closed) … 1 (open) for a trigger angle, rad."""
        g = (trigger - self.trigger_closed) / (self.trigger_open - self.trigger_closed)
        return float(min(1.0, max(0.0, g)))

    def rail(self, rotation: float) -> float:
        """Rail carriage target (m) for the gimbal rotation joint angle (rad)."""
        lo, hi = self.rail_range
        return float(min(hi, max(lo, self.rail_offset + self.rail_gain * rotation)))

    def master_target(self, X_s: np.ndarray) -> np.ndarray:
        """The inverse mapping: handle position (3,) m and gimbal joints (5,) rad, as [q_t, q_m] (8,), that
        command the follower target X_s (8,) with the current latch (q_t0, x_o)."""
        X_s = np.asarray(X_s, dtype=float)
        out = np.empty(8)
        out[:3] = self.q_t0 + self.frame.T @ (X_s[:3] - self.x_o) / self.scale
        out[3:6] = euler_from_rotation(self.frame.T @ rotation_xyz(X_s[3:6]) @ self._back.T)
        out[6] = self.trigger_closed + float(np.clip(X_s[6], 0.0, 1.0)) * (self.trigger_open - self.trigger_closed)
        out[7] = (X_s[7] - self.rail_offset) / self.rail_gain
        return out

    def update(self, q_t: np.ndarray, q_m: np.ndarray, engage: bool, inside: bool = True) -> MappingOutput:
        """One cycle: handle position q_t (3,) m, gimbal q_m (5,) rad, clutch state, fixture test."""
        q_t = np.asarray(q_t, dtype=float)
        if engage and not self.engaged:  # re-latch: no jump
            self.q_t0 = q_t.copy()
            self.x_o = self.X_s[:3].copy()
            self._holding = False
        self.engaged = bool(engage)
        # scalar math from here: a handful of numbers per cycle (hot path)
        x, y, z = q_t.tolist()
        x0, y0, z0 = self.q_t0.tolist()
        dx, dy, dz = x - x0, y - y0, z - z0
        a, b, c, trigger, rotation = np.asarray(q_m, dtype=float).tolist()
        X_m = np.array((dx, dy, dz, a, b, c, trigger, rotation))
        halted = not (self.engaged and inside)
        if halted:
            self._holding = True
            return MappingOutput(X_m, self.X_s.copy(), self.engaged, True)
        r0, r1, r2, r3, r4, r5, r6, r7, r8 = self._frame9
        s = self.scale
        offset = (s * (r0 * dx + r1 * dy + r2 * dz), s * (r3 * dx + r4 * dy + r5 * dz),
                  s * (r6 * dx + r7 * dy + r8 * dz))
        if self._holding:  # back inside after a hold: continue from the held target
            self.x_o = self.X_s[:3] - offset
            self._holding = False
        ox, oy, oz = self.x_o.tolist()
        X_s = np.array((ox + offset[0], oy + offset[1], oz + offset[2], *self._follower_euler(a, b, c),
                        self.gripper(trigger), self.rail(rotation)))
        self.X_s = X_s
        return MappingOutput(X_m, X_s.copy(), True, False)

    def set_follower_target(self, X_s: np.ndarray) -> None:
        """Align with a follower target (8,) while disengaged (e.g. after an env reset)."""
        self.X_s = np.asarray(X_s, dtype=float).copy()
        self.x_o = self.X_s[:3].copy()
        self._holding = self.engaged


class DualMapping:
    """Left and right HandMapping → the 16-D follower action (left 8 ‖ right 8)."""

    def __init__(self, left: HandMapping, right: HandMapping) -> None:
        self.left, self.right = left, right

    def update(self, left: tuple, right: tuple) -> tuple[np.ndarray, MappingOutput, MappingOutput]:
        """left/right: (q_t, q_m, engage, inside) per hand → (action (16,), left output, right output)."""
        lo = self.left.update(*left)
        ro = self.right.update(*right)
        return np.concatenate([lo.X_s, ro.X_s]), lo, ro
