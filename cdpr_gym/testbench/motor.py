"""Motor physics behind the emulated Dynamixel bus: the `Plant` protocol and a first-order DC motor model.

The emulator (`cdpr_gym.testbench.emulator`) keeps the control tables and serves the packets; a plant turns the
motors' goal currents, modes and goal positions into their positions, velocities and currents, in SI units.
`MotorPlant` is the default (unloaded motors); the HIL rig's `SimPlant` binds the motors to the simulated master.
"""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np

from cdpr_gym.master.dynamixel.protocol import GIMBAL_MODEL, MODE_CURRENT, POSITION_MODES, SPOOL_MODEL

__all__ = ["Plant", "MotorPlant"]


class Plant(Protocol):
    """Motor physics behind the emulated bus, in SI units, one entry per motor in `Emulator.ids` order.

    step(dt, goal_current, mode, goal_position, torque_on) advances the motors by dt (s) and returns
    (position rad, velocity rad/s, current A), each (n,), position continuous (multi-turn, output shaft).
    Inputs (n,): goal_current A — the current command in mode 0, the current bound in position modes
    (mode 5: |Goal Current|, modes 3/4: Current Limit), 0 when the bus watchdog has tripped;
    mode — Operating Mode (0 current, 1 velocity, 3 position, 4 extended position, 5 current-based position,
    16 PWM); goal_position rad in the same frame as the returned positions; torque_on bool.
    Optional: set_position(i, rad) lets the `set_position` control command move motor i (tests, scripted hands).

    A HIL plant binds these to a simulated master. With the driver's conventions (dynamixel.yaml): spool i's
    angle θ_i = θ_i0 + direction_i·(l_i − l_i0)/spool_radius and its cable tension
    T_i = max(0, −direction_i·I_i)·torque_constant/spool_radius (I_i = goal_current in mode 0); gimbal joint j's
    motor angle = sign_j·(q_j + offset_j). step() runs on the serving thread every loop turn (at least every
    physics_dt) and before each batch of received packets is answered.
    """

    def step(
        self, dt: float, goal_current: np.ndarray, mode: np.ndarray, goal_position: np.ndarray, torque_on: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...


# Per-model toy parameters from the eManual at 5 V: torque/current N·m/A, stall torque N·m, no-load speed rad/s.
_MOTOR = {SPOOL_MODEL: (0.146, 0.215, 383 * 2 * math.pi / 60), GIMBAL_MODEL: (0.333, 0.60, 129 * 2 * math.pi / 60)}


class MotorPlant:
    """First-order DC motors: current lags its command (tau_e s), J·dω/dt = kt·I − b·ω (unloaded output shaft).

    Position modes close a PD loop on the motor current, bounded by the current bound. Torque off: I = 0.
    """

    def __init__(self, models: list[int], tau_e: float = 0.001, tau_m: float = 0.02, kp: float = 8.0, kd: float = 0.3):
        kt, stall, w0 = np.array([_MOTOR[m] for m in models]).T
        self.kt = kt  # N·m/A
        self.b = stall / w0  # N·m·s/rad: stall torque reached at zero speed, none at no-load speed
        self.J = self.b * tau_m  # kg·m²
        self.tau_e, self.kp, self.kd = tau_e, kp, kd  # s, A/rad, A·s/rad
        n = len(models)
        self.position = np.zeros(n)
        self.velocity = np.zeros(n)
        self.current = np.zeros(n)

    def set_position(self, i: int, rad: float) -> None:
        """Put motor i at `rad`, at rest."""
        self.position[i] = rad
        self.velocity[i] = 0.0

    def step(self, dt, goal_current, mode, goal_position, torque_on):
        pos_mode = np.isin(mode, POSITION_MODES)
        pd = self.kp * (goal_position - self.position) - self.kd * self.velocity
        cmd = np.where(pos_mode, np.clip(pd, -goal_current, goal_current), goal_current)
        cmd = np.where(torque_on & (pos_mode | (mode == MODE_CURRENT)), cmd, 0.0)
        self.current += (cmd - self.current) * min(1.0, dt / self.tau_e)
        h = min(dt, 0.0005)  # semi-implicit Euler substeps for the stiff position loop
        for _ in range(max(1, int(math.ceil(dt / h)))):
            self.velocity += h * (self.kt * self.current - self.b * self.velocity) / self.J
            self.position += h * self.velocity
        return self.position.copy(), self.velocity.copy(), self.current.copy()
