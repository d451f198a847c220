"""Both hands on their own Dynamixel buses as one MasterDevice, the two buses driven in parallel."""

from __future__ import annotations

import dataclasses
import warnings
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from cdpr_gym.config import SIDES
from cdpr_gym.errors import ConfigError
from cdpr_gym.master.device import HandCommand, HandReading
from cdpr_gym.master.dynamixel.config import DynamixelConfig, load_calibration
from cdpr_gym.master.dynamixel.hand import BUS_ERRORS, DynamixelFault, DynamixelHand

__all__ = ["DynamixelMaster", "DynamixelOpener"]


class DynamixelMaster:
    """Both hands on Dynamixel buses, as a MasterDevice. calibration: YAML path (default: config.calibration).

    read()/write() drive the two buses in parallel (the right hand on a worker thread); call them from one thread
    (the master loop's: `loop_period` s, `loop_max_misses` from the config, see cdpr_gym.teleop.loop).
    """

    def __init__(self, config: DynamixelConfig | str | Path | None = None, calibration: str | Path | None = None):
        config = DynamixelConfig.load(config)
        missing = set(SIDES) - set(config.hands)
        if missing:
            raise ConfigError(f"dynamixel.hands.{sorted(missing)[0]}: missing (the master needs both hands)")
        self.config = config
        self.loop_period = 1.0 / config.loop_rate_hz
        self.loop_max_misses = config.loop_max_misses
        path = calibration or config.calibration
        self.calibration = load_calibration(path) if path else {}
        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="dxl-right")  # the buses run in parallel
        for side, cal in self.calibration.items():
            if cal.l0.shape != (len(config.hands[side].spool_ids),):
                raise ConfigError(f"{path}: {side}.l0: {cal.l0.size} lengths for {len(config.hands[side].spool_ids)} "
                                  "spools")
        self.hands = {}
        for side in SIDES:
            cal = self.calibration.get(side)
            self.hands[side] = DynamixelHand(config.hands[side], config, None if cal is None else cal.gimbal_offsets)
        try:
            for hand in self.hands.values():
                hand.start()
        except Exception:
            self.close()
            raise

    @property
    def l0(self) -> dict[str, np.ndarray | None]:
        """Calibrated cable lengths at delta_l = 0 per side (None without a calibration)."""
        return {s: (c.l0 if (c := self.calibration.get(s)) else None) for s in SIDES}

    def _both(self, fn) -> tuple:
        """fn(hand) for left (this thread) and right (the worker) at once; on a fault both hands go safe."""
        future = self._pool.submit(fn, self.hands["right"])
        out, faults = {}, []
        try:
            out["left"] = fn(self.hands["left"])
        except DynamixelFault as exc:
            faults.append(exc)
        try:
            out["right"] = future.result()
        except DynamixelFault as exc:
            faults.append(exc)
        if faults:
            self.safe()
            raise faults[0]
        return out["left"], out["right"]

    def safe(self) -> None:
        """Every hand that still has its bus to its safe state (spools at pretension or 0, gimbal 0)."""
        for hand in self.hands.values():
            with hand._lock:
                if hand.port is not None and hand.current_writer is not None:
                    try:
                        hand._apply_safe()
                    except BUS_ERRORS as exc:  # this bus went too: its fault names it
                        hand._lost(exc)
                    except DynamixelFault:  # its goals refused past re-arming: kept in hand.fault
                        pass

    def read(self) -> tuple[HandReading, HandReading]:
        """(left, right) readings; a fault on one hand puts the other safe too and raises DynamixelFault."""
        return self._both(DynamixelHand.read)

    def write(self, left: HandCommand, right: HandCommand) -> None:
        """Send both hands' commands."""
        cmds = {"left": left, "right": right}
        self._both(lambda h: h.write(cmds[h.hand.side]))

    def close(self) -> None:
        """Both hands safe, torque off, ports closed."""
        for hand in self.hands.values():
            try:
                hand.close()
            except Exception as exc:  # close the other hand even if this bus is gone
                warnings.warn(f"{hand.hand.side}: close failed: {exc}", stacklevel=2)
        self._pool.shutdown(wait=True)


@dataclasses.dataclass(frozen=True)
class DynamixelOpener:
    """Opens a DynamixelMaster where it is called: what a master loop process gets instead of an open device
    (it is pickled there). loop_period, loop_max_misses, loop_nice: the config's (loop_nice: the loop process's
    niceness change)."""

    config: DynamixelConfig
    calibration: str | Path | None = None

    @property
    def loop_period(self) -> float:
        return 1.0 / self.config.loop_rate_hz

    @property
    def loop_max_misses(self) -> int:
        return self.config.loop_max_misses

    @property
    def loop_nice(self) -> int:
        return self.config.loop_nice

    @property
    def l0(self) -> dict[str, np.ndarray | None]:
        """Calibrated cable lengths at delta_l = 0 per side (None without a calibration), as DynamixelMaster.l0."""
        path = self.calibration or self.config.calibration
        cal = load_calibration(path) if path else {}
        return {s: (c.l0 if (c := cal.get(s)) else None) for s in SIDES}

    def __call__(self) -> DynamixelMaster:
        return DynamixelMaster(self.config, self.calibration)
