"""`cdpr calibrate`: l0 at the home pose and gimbal zero offsets of the real (Dynamixel) master, into a YAML.

Hold each handle at its home pose (gimbal at zero) and run it: l0 = cable_lengths(home) − delta_l, and each gimbal
offset is the joint's raw angle there. With --self-calibrate SECONDS it then records delta_l while you move the
handle through the workspace and refines l0 (and with --anchors the anchor positions) by the core's
self-calibration. `DynamixelMaster(config, calibration=PATH)` (or `calibration:` in the driver YAML) loads it.
delta_l counts from driver start-up, so calibrate after powering on, before moving the handle elsewhere.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

from cdpr_gym.config import SIDES


def add_arguments(parser) -> None:
    parser.add_argument("--config", type=Path, help="driver YAML (default: the shipped dynamixel.yaml)")
    parser.add_argument("--out", type=Path, default=Path("calibration.yaml"), help="calibration YAML to write")
    parser.add_argument("--hand", choices=(*SIDES, "both"), default="both")
    parser.add_argument("--port-left", help="override the left hand's port")
    parser.add_argument("--port-right", help="override the right hand's port")
    parser.add_argument("--samples", type=int, default=50, help="readings averaged at the home pose")
    parser.add_argument("--self-calibrate", type=float, metavar="SECONDS", default=0.0,
                        help="then record this long while the handle moves, and refine l0")
    parser.add_argument("--anchors", action="store_true", help="self-calibration also estimates the anchors")
    parser.add_argument("--rate", type=float, default=50.0, help="self-calibration sample rate, Hz")
    parser.add_argument("--yes", action="store_true", help="do not wait for Enter before capturing")


def _hold(hand, pretension: float):
    """One cycle that keeps the cables taut; the reading (ok readings only count)."""
    from cdpr_gym.master.device import HandCommand

    reading = hand.read()
    hand.write(HandCommand(tensions=np.full(hand.n_spool, pretension)))
    return reading


def calibrate_hand(hand, samples: int, self_seconds: float = 0.0, anchors: bool = False, rate: float = 50.0,
                   wait=None) -> tuple:
    """Calibrate one started DynamixelHand (built with zero gimbal offsets): (HandCalibration, info dict)."""
    from cdpr_gym.core.kinematics import cable_lengths
    from cdpr_gym.master.dynamixel.config import HandCalibration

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
        from cdpr_gym.core.calibration import self_calibrate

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


def run(args) -> int:
    from cdpr_gym.errors import ConfigError
    from cdpr_gym.master.dynamixel.config import DynamixelConfig, load_calibration, save_calibration
    from cdpr_gym.master.dynamixel.hand import DynamixelHand

    def wait(text: str) -> None:
        print(text, flush=True)
        if not args.yes:
            input("press Enter to start ")

    try:
        config = DynamixelConfig.from_yaml(args.config) if args.config else DynamixelConfig.default()
        ports = {s: p for s, p in (("left", args.port_left), ("right", args.port_right)) if p}
        config = config.with_ports(**ports)
        sides = SIDES if args.hand == "both" else (args.hand,)
        for side in sides:
            if side not in config.hands:
                raise ConfigError(f"dynamixel.hands.{side}: missing")
        results = load_calibration(args.out) if args.out.exists() else {}  # keep the other hand's entry
        extra = {}
        for side in sides:
            hand = DynamixelHand(config.hands[side], config, gimbal_offsets=np.zeros(5))
            hand.start()
            try:
                wait(f"{side}: hold the handle at the home pose, gimbal at zero")
                cal, info = calibrate_hand(hand, args.samples, args.self_calibrate, args.anchors, args.rate, wait)
            finally:
                hand.close()
            results[side] = cal
            if info:
                extra[f"{side}_self_calibration"] = info
            print(f"{side}: l0 = {np.round(cal.l0, 5).tolist()} m, gimbal offsets = "
                  f"{np.round(cal.gimbal_offsets, 4).tolist()} rad" +
                  (f", residual {info['residual_rms']:.2e} m" if info else ""))
        args.out.parent.mkdir(parents=True, exist_ok=True)
        save_calibration(args.out, results, **extra)
        print(f"wrote {args.out}")
        return 0
    except (OSError, ValueError) as exc:  # a port that cannot be opened, too few self-calibration samples
        print(f"cdpr calibrate: {exc}", file=sys.stderr)
        return 2
