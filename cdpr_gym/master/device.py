"""The master device protocols: `MasterDevice` (the simulated and the real Dynamixel master), `SimulatedDevice` (a
device whose physics the caller steps: the sim master) and `RealDevice` (one on the wall clock: the Dynamixel
master), with the reading/command records.

A device carries both hands; everything is ordered left, right. Units SI, angles rad.
"""

from __future__ import annotations

import dataclasses
from typing import Protocol, runtime_checkable

import numpy as np

__all__ = ["HandReading", "add_buttons", "HandCommand", "MasterDevice", "SimulatedDevice", "RealDevice",
           "GIMBAL_JOINTS", "PEDAL_BUTTONS"]

GIMBAL_JOINTS = ("roll", "pitch", "yaw", "trigger", "rotation")
PEDAL_BUTTONS = ("clutch", "keep", "rerecord", "discard", "stop")


@dataclasses.dataclass(slots=True)
class HandReading:
    """One hand's sensors at `timestamp` (s).

    delta_l (m,): cable length change since calibration, m (l = l0 + delta_l), from spool encoders.
    spool_counts (m,): multi-turn encoder counts (4096 per rev) behind delta_l.
    gimbal (5,): roll, pitch, yaw, trigger, rotation joint angles, rad (offsets applied).
    buttons: pedal / button states by name (PEDAL_BUTTONS).
    ok: False when this reading is a held last-good value after a failed bus read.
    """

    timestamp: float
    delta_l: np.ndarray
    spool_counts: np.ndarray
    gimbal: np.ndarray
    buttons: dict[str, bool] = dataclasses.field(default_factory=dict)
    ok: bool = True


def add_buttons(reading: HandReading, pressed) -> None:
    """OR pressed buttons ({name: bool}) into a reading's."""
    reading.buttons = {**reading.buttons, **{b: reading.buttons.get(b, False) or bool(v) for b, v in pressed.items()}}


@dataclasses.dataclass(slots=True)
class HandCommand:
    """One hand's actuator command.

    tensions (m,): cable tensions to render, N (the device converts to spool currents, clipped to limits).
    gimbal_mode: 'current' (backdrivable, gimbal_current used) or 'position' (gimbal_goal used).
    gimbal_goal (5,): joint goals, rad, in position mode. gimbal_current (5,): A, in current mode.
    """

    tensions: np.ndarray
    gimbal_mode: str = "current"
    gimbal_goal: np.ndarray | None = None
    gimbal_current: np.ndarray | None = None


@runtime_checkable
class MasterDevice(Protocol):
    """Anything that reads both hands and takes both hands' commands."""

    def read(self) -> tuple[HandReading, HandReading]:
        """Latest (left, right) readings."""
        ...

    def write(self, left: HandCommand, right: HandCommand) -> None:
        """Send (left, right) commands."""
        ...

    def close(self) -> None:
        """Put the actuators in a safe state and release the device."""
        ...


@runtime_checkable
class SimulatedDevice(MasterDevice, Protocol):
    """A MasterDevice whose physics advances only when stepped (lockstep substeps, deterministic datasets);
    a device that is not one runs on the wall clock."""

    @property
    def timestep(self) -> float:
        """Physics step, s."""
        ...

    @property
    def time(self) -> float:
        """Simulation time, s."""
        ...

    def step(self, n: int = 1) -> None:
        """Advance the physics n steps."""
        ...


@runtime_checkable
class RealDevice(MasterDevice, Protocol):
    """A MasterDevice on the wall clock (the real master, or its opener for a loop process): the period its master
    loop runs at, the missed deadlines in a row that fault it, and the safe state the loop applies then."""

    @property
    def loop_period(self) -> float:
        """The master loop's period, s."""
        ...

    @property
    def loop_max_misses(self) -> int:
        """Whole periods in a row without a write before the loop faults."""
        ...

    def safe(self) -> None:
        """Every hand whose bus still answers to its safe state (spools at pretension or 0, gimbal 0)."""
        ...

