"""One master cycle, shared by every runner: the core controller for two geometries, the master → follower frame,
the link-delay model, read → core cycle → write, and the reset that aligns the core with the follower.
"""

from __future__ import annotations

import numpy as np

from cdpr_gym.core.controller import FROM_GEOMETRY, DualController, HandController
from cdpr_gym.core.geometry import CdprGeometry
from cdpr_gym.core.mapping import HandMapping
from cdpr_gym.master.device import HandCommand

#: physics substeps (1 ms) per core cycle: the core loop runs at 500 Hz, the seed's ≥ 300–500 Hz haptic rate, on the
#: sim master and by default on the real one (the driver config's loop_rate_hz)
CONTROL_EVERY = 2
CORE_RATE_HZ = 1000.0 / CONTROL_EVERY

__all__ = ["CONTROL_EVERY", "CORE_RATE_HZ", "R_MASTER_TO_FOLLOWER", "make_controller", "Link", "core_cycle",
           "reset_controller"]


#: Master → follower frame rotation: the operator faces the master's +y; master −x (left) → follower +y (left),
#: master +y (away from the operator) → follower +x (forward), z up in both.
R_MASTER_TO_FOLLOWER = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])


def make_controller(
    geometries: tuple[CdprGeometry, CdprGeometry],
    follower_home: np.ndarray,
    scale: float = 1.0,
    frame: np.ndarray | None = None,
    l0: tuple[np.ndarray, np.ndarray] | None = None,
    orientation_hold: tuple[float, float] | None | str = FROM_GEOMETRY,
    tension_mode: str | None = None,
    pretension: float | None = None,
    **mapping_kwargs,
) -> DualController:
    """The core DualController for two geometries and a follower home action (16,); scale: follower m per
    master m; frame: R_mf, the master→follower frame rotation (default R_MASTER_TO_FOLLOWER); l0: per-hand
    cable lengths at calibration (default: the home pose); orientation_hold: (k N·m/rad, d N·m·s/rad) of the core's
    platform orientation hold, None for a passive orientation; tension_mode, pretension: HandController's (how
    the tensions are solved, the preferred tension N); by default the mode and hold each geometry names
    (CdprGeometry.tension_mode / orientation_hold); mapping_kwargs go to both HandMappings (trigger angles, rail
    gain / offset / range)."""
    home = np.asarray(follower_home, dtype=float)
    if home.shape != (16,):
        raise ValueError(f"follower_home: expected shape (16,), got {home.shape}")
    R = R_MASTER_TO_FOLLOWER if frame is None else frame
    hands = []
    for k, g in enumerate(geometries):
        mapping = HandMapping(home[8 * k : 8 * k + 8], scale=scale, frame=R, **mapping_kwargs)
        hands.append(HandController(g, mapping, l0=None if l0 is None else l0[k], orientation_hold=orientation_hold,
                                    tension_mode=tension_mode, pretension=pretension))
    return DualController(*hands)


class Link:
    """The master→follower link-delay model: each cycle's action arrives delay + U(0, jitter) s after the cycle, in
    order (seeded draws)."""

    def __init__(self, delay: float = 0.0, jitter: float = 0.0, seed: int | None = None) -> None:
        self.delay, self.jitter = float(delay), float(jitter)
        self.seed(seed)
        self.reset()

    def seed(self, seed: int | None) -> None:
        """Restart the jitter draws from `seed`."""
        self.rng = np.random.default_rng(seed)

    def reset(self) -> None:
        """Forget the last arrival."""
        self.last = -np.inf

    def arrival(self, t: float) -> float:
        """Arrival time (s) of the action of a cycle at `t`: never before the previous one's."""
        arrival = t + self.delay + (self.rng.uniform(0.0, self.jitter) if self.jitter > 0 else 0.0)
        self.last = max(arrival, self.last)
        return self.last


def core_cycle(device, controller: DualController, t: float, gimbal_current, press=None):
    """One master cycle on a device: read both hands, `press(readings)` (extra buttons) if given, the core's cycle
    at `t`, write the tensions and the gimbal currents ((2, 5) A); returns (readings, DualOutput)."""
    readings = device.read()
    if press is not None:
        press(readings)
    out = controller.cycle(readings, t)
    device.write(HandCommand(out.left.tensions, gimbal_current=gimbal_current[0]),
                 HandCommand(out.right.tensions, gimbal_current=gimbal_current[1]))
    return readings, out


def reset_controller(controller: DualController, follower_action=None) -> np.ndarray:
    """Disengage the core and align its mappings with the follower's current target (16,); returns the action held
    until the first one arrives (that target, else the mappings' follower poses)."""
    controller.reset()
    if follower_action is not None:
        controller.set_follower_targets(follower_action)
        return np.asarray(follower_action, dtype=float).copy()
    return np.concatenate([controller.left.mapping.X_s, controller.right.mapping.X_s])
