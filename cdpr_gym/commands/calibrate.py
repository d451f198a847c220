"""`cdpr calibrate`: l0 at the home pose and gimbal zero offsets of the real (Dynamixel) master, into a YAML
(the procedure: cdpr_gym.master.dynamixel.calibrate)."""

from __future__ import annotations

import sys
from pathlib import Path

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


def run(args) -> int:
    import numpy as np

    from cdpr_gym.master.dynamixel.calibrate import calibrate
    from cdpr_gym.master.dynamixel.config import DynamixelConfig

    def wait(text: str) -> None:
        print(text, flush=True)
        if not args.yes:
            input("press Enter to start ")

    def report(side: str, cal, info: dict) -> None:
        print(f"{side}: l0 = {np.round(cal.l0, 5).tolist()} m, gimbal offsets = "
              f"{np.round(cal.gimbal_offsets, 4).tolist()} rad" +
              (f", residual {info['residual_rms']:.2e} m" if info else ""))

    try:
        config = DynamixelConfig.load(args.config)
        config = config.with_ports(**{s: p for s, p in (("left", args.port_left), ("right", args.port_right)) if p})
        calibrate(config, SIDES if args.hand == "both" else (args.hand,), args.out, args.samples,
                  args.self_calibrate, args.anchors, args.rate, wait, report)
        print(f"wrote {args.out}")
        return 0
    except (OSError, ValueError) as exc:  # a port that cannot be opened, too few self-calibration samples
        print(f"cdpr calibrate: {exc}", file=sys.stderr)
        return 2
