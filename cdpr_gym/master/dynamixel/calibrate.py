"""The real master's calibration procedure (`cdpr calibrate`): l0 at the home pose and the gimbal zero offsets,
optionally refined by the core's self-calibration from a short motion, into a calibration YAML.

Hold each handle at its home pose (gimbal at zero): l0 = cable_lengths(home) − delta_l, and each gimbal offset is
the joint's raw angle there. With a self-calibration time it then records delta_l while the handle moves through
the workspace and refines l0 (and, asked, the anchor positions). `DynamixelMaster(config, calibration=PATH)` (or
`calibration:` in the driver YAML) loads the result. delta_l counts from driver start-up, so calibrate after
powering on, before moving the handle elsewhere.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from cdpr_gym.core.calibration import self_calibrate
from cdpr_gym.core.kinematics import cable_lengths
from cdpr_gym.errors import ConfigError
from cdpr_gym.master.device import HandCommand
from cdpr_gym.master.dynamixel.config import DynamixelConfig, HandCalibration, load_calibration, save_calibration
from cdpr_gym.master.dynamixel.hand import DynamixelHand

__all__ = ["calibrate_hand", "calibrate"]


def _hold(hand, pretension: float):
    """One cycle that keeps the cables taut; the reading (ok readings only count)."""
    reading = hand.read()
    hand.write(HandCommand(tensions=np.full(hand.n_spool, pretension)))
    return reading


def calibrate_hand(hand, samples: int, self_seconds: float = 0.0, anchors: bool = False, rate: float = 50.0,
                   wait=None) -> tuple:
    """Calibrate one started DynamixelHand (built with zero gimbal offsets): (HandCalibration, info dict)."""
    geometry = hand.hand.load_geometry()
    pretension = max(hand.config.pretension, geometry.f_min)
    dl, gimbal = [], []
    while len(dl) < samples:
        r = _hold(hand, pretension)
        if r.ok:
            dl.append(r.delta_l)
            gimbal.append(r.gimbal)
    delta_l = np.median(dl, axis=0)
    l0 = cable_lengths(geometry, geometry.home_pose) - delta_l
    offsets = np.median(gimbal, axis=0) + hand.offsets  # raw joint angle at zero
    info = {}
    if self_seconds > 0:
        if wait is not None:
            wait(f"{hand.hand.side}: move the handle through the workspace for {self_seconds:.0f} s")
        motion = []
        t_end, next_sample = time.monotonic() + self_seconds, 0.0
        while time.monotonic() < t_end:
            r = _hold(hand, pretension)
            if r.ok and time.monotonic() >= next_sample:
                motion.append(r.delta_l)
                next_sample = time.monotonic() + 1.0 / rate
        result = self_calibrate(geometry, np.array(motion), l0_guess=l0, anchors=anchors)
        l0 = result.l0
        info = {"samples": len(motion), "residual_rms": float(result.residual_rms), "success": bool(result.success)}
        if anchors:
            info["anchors"] = np.asarray(result.anchors).tolist()
    return HandCalibration(np.asarray(l0, dtype=float), np.asarray(offsets, dtype=float)), info


def calibrate(config: DynamixelConfig, sides, out: Path, samples: int = 50, self_seconds: float = 0.0,
              anchors: bool = False, rate: float = 50.0, wait=None, report=None) -> dict:
    """Calibrate the hands `sides` of the master on `config` one after the other and write `out` (the other hand's
    entry already there is kept); {side: HandCalibration}. wait(text): asks the person to get ready (e.g. press
    Enter); report(side, calibration, info): called after each hand."""
    for side in sides:
        if side not in config.hands:
            raise ConfigError(f"dynamixel.hands.{side}: missing")
    results = load_calibration(out) if out.exists() else {}
    extra = {}
    for side in sides:
        hand = DynamixelHand(config.hands[side], config, gimbal_offsets=np.zeros(5))
        hand.start()
        try:
            if wait is not None:
                wait(f"{side}: hold the handle at the home pose, gimbal at zero")
            cal, info = calibrate_hand(hand, samples, self_seconds, anchors, rate, wait)
        finally:
            hand.close()
        results[side] = cal
        if info:
            extra[f"{side}_self_calibration"] = info
        if report is not None:
            report(side, cal, info)
    out.parent.mkdir(parents=True, exist_ok=True)
    save_calibration(out, results, **extra)
    return results
