"""`cdpr hw`: Dynamixel hardware tools — scan a bus, serve the emulator, serve the hardware-in-the-loop rig,
benchmark the driver cycle."""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from cdpr_gym.commands import write_json
from cdpr_gym.errors import ValidationError


def add_arguments(parser) -> None:
    sub = parser.add_subparsers(dest="action", required=True)
    scan = sub.add_parser("scan", help="broadcast-ping a bus; list id, model number, model name, firmware")
    scan.add_argument("--port", required=True, help="serial device, e.g. /dev/ttyUSB0 or an emulator pty")
    scan.add_argument("--baud", type=int, default=4_000_000, help="baud rate (default 4000000)")
    scan.add_argument("--json", type=Path, help="write the list of motors here")
    emulate = sub.add_parser("emulate", help="serve an emulated bus on a pty; prints the pty path first")
    emulate.add_argument("--config", type=Path, help="emulator YAML (default: one hand, ids 1-8 XL330, 9-13 XC330)")
    hil = sub.add_parser("hil", help="serve both hands' emulated buses bound to the simulated master (--serve, the "
                         "default: pty paths on stdout, 'left PTY', 'right PTY'), or with --seconds run the real "
                         "driver and the master loop against them (the rig in a process of its own) and print the "
                         "measurement as JSON")
    hil.add_argument("--config", type=Path, help="driver YAML the buses follow (default: the shipped dynamixel.yaml)")
    hil.add_argument("--write-config", type=Path, help="write the driver YAML on the rig's ptys here")
    hil.add_argument("--motion", type=float, default=0.0, metavar="M",
                     help="the operator moves both handles around a square of this half-side (m), repeatedly")
    hil.add_argument("--time-scale", type=float, default=1.0, help="simulated s per wall-clock s (see HilPhysics)")
    hil.add_argument("--latency-ms", type=float, default=3.0,
                     help="the driver's latency_timer_ms on the rig (packet-timeout slack: the emulated buses "
                          "answer from Python threads, late on a loaded CPU)")
    mode = hil.add_mutually_exclusive_group()
    mode.add_argument("--serve", action="store_true", help="serve the buses until killed (the default)")
    mode.add_argument("--seconds", type=float, metavar="T",
                      help="run the master loop over the driver for this much simulated time; print the "
                           "measurement (time_scale, per hand rate_hz, error_p99_m, tilt_max_deg, the loop's "
                           "deadline statistics, the load average) as JSON")
    hil.add_argument("--loop-rate", type=float, metavar="HZ",
                     help="the master loop's rate (default: the driver config's loop_rate_hz)")
    hil.add_argument("--loop", choices=("thread", "process"), default=None,
                     help="--seconds: the master loop on a thread of the measuring process or in a loop process of "
                          "its own with shared memory (default: the driver config's loop_mode)")
    hil.add_argument("--rig", choices=("process", "inline"), default="process",
                     help="--seconds: the buses and physics in a process of their own (default, as real hardware "
                          "shares no interpreter with the driver) or on threads of the measuring process")
    hil.add_argument("--rig-nice", type=int, default=0, metavar="N",
                     help="add N to the rig's niceness (e.g. -10: the emulated motors keep their share of a loaded "
                          "CPU, as real ones have their own processors; needs root / CAP_SYS_NICE)")
    hil.add_argument("--loop-nice", type=int, default=None, metavar="N",
                     help="--seconds --loop process: the loop process's niceness change (default: the driver "
                          "config's loop_nice)")
    hil.add_argument("--geometry", metavar="NAME",
                     help="a shipped geometry variant cdpr_<side>_NAME.yaml for the sim master and the driver (e.g. "
                          "twisted_wide or crossed; 'default': cdpr_<side>.yaml; default: the driver config's)")
    hil.add_argument("--tension-mode", choices=("measured", "nominal"), default=None,
                     help="--seconds: the core's tension mode (default: the geometry's; nominal: the passive "
                          "layouts', no orientation hold)")
    hil.add_argument("--json", type=Path, help="--seconds: also write the measurement here")
    bench = sub.add_parser("bench", help="driver cycle rate and software cost (default: against an emulator)")
    bench.add_argument("--port", help="bus to measure (default: start an emulator process)")
    bench.add_argument("--config", type=Path, help="driver YAML (default: the shipped dynamixel.yaml, left hand)")
    bench.add_argument("--cycles", type=int, default=2000, help="measured cycles (default 2000)")
    bench.add_argument("--no-anchor", action="store_true", help="skip the lerobot DynamixelMotorsBus anchor")
    bench.add_argument("--json", type=Path, help="write the report here")


def scan(port: str, baud: int) -> list[dict]:
    """Motors answering a broadcast ping: [{id, model_number, model_name, firmware}]."""
    from dynamixel_sdk import COMM_SUCCESS, PacketHandler, PortHandler

    from cdpr_gym.master.dynamixel.protocol import MODELS

    handler = PortHandler(port)
    try:
        opened = handler.openPort() and handler.setBaudRate(baud)
    except Exception as exc:  # pyserial: SerialException / OSError on a bad path
        raise OSError(f"cannot open {port}: {exc}") from None
    if not opened:
        raise OSError(f"cannot open {port} at {baud} baud")
    try:
        found, result = PacketHandler(2.0).broadcastPing(handler)
    finally:
        handler.closePort()
    if result != COMM_SUCCESS and not found:
        return []
    return [{"id": i, "model_number": model, "model_name": MODELS[model].name if model in MODELS else "unknown",
             "firmware": fw} for i, (model, fw) in sorted(found.items())]


def _hil(args) -> int:
    """Serve the HIL rig until interrupted, or run its benchmark."""
    from cdpr_gym.config import SIDES
    from cdpr_gym.testbench.hil_bench import hil_bench
    from cdpr_gym.testbench.rig import hil_rig, write_config
    from cdpr_gym.testbench.rig_process import RigProcess

    rig_kwargs = {"config": args.config, "motion": args.motion, "time_scale": args.time_scale,
                  "latency_ms": args.latency_ms, "loop_rate": args.loop_rate, "geometry": args.geometry,
                  "loop_nice": args.loop_nice}
    if args.seconds is not None and not args.seconds > 0:  # before a rig starts
        raise ValidationError(f"seconds: simulated seconds must be > 0, got {args.seconds}")
    if not args.time_scale > 0:
        raise ValidationError(f"time_scale: must be > 0, got {args.time_scale}")
    in_process = args.seconds is not None and args.rig == "process"
    if args.rig_nice and not in_process:
        from cdpr_gym.processes import renice

        renice(args.rig_nice)  # --serve: this process is the rig
    rig = RigProcess(nice=args.rig_nice, **rig_kwargs) if in_process else hil_rig(**rig_kwargs)
    try:
        if args.seconds is not None:
            loop = args.loop or rig.config.loop_mode
            result = {"motion_m": args.motion, "geometry": args.geometry or "config", "rig_nice": args.rig_nice,
                      **hil_bench(rig, args.seconds, loop=loop, tension_mode=args.tension_mode)}
            print(json.dumps(result, indent=1))
            write_json(args.json, result)
            return 0
        if args.write_config:
            write_config(rig.config, args.config, args.write_config)
        for side in SIDES:
            print(side, rig.ports[side], flush=True)
        while True:
            time.sleep(1.0)
    except KeyboardInterrupt:
        return 0
    finally:
        rig.close()


def run(args) -> int:
    try:
        if args.action == "scan":
            motors = scan(args.port, args.baud)
            for m in motors:
                print(f"id {m['id']:3d}  model {m['model_number']:5d}  {m['model_name']:<12} firmware {m['firmware']}")
            if not motors:
                print(f"no motor answered on {args.port} at {args.baud} baud", file=sys.stderr)
            write_json(args.json, motors)
            return 0 if motors else 1
        if args.action == "emulate":
            from cdpr_gym.testbench.emulator import EmulatorConfig, serve_process

            cfg = EmulatorConfig.from_yaml(args.config) if args.config else EmulatorConfig.default()
            return serve_process(cfg)
        if args.action == "hil":
            return _hil(args)
        from cdpr_gym.benchmarks.hw import run_bench
        report = run_bench(args.port, args.cycles, args.config, anchor=not args.no_anchor)
        print(report["device"])
        for c in report["cases"]:
            print(f"{c['case']:<34} ours {c['ours']:9.3f} {c['unit']:<3} anchor {c['anchor']:9.3f}  "
                  f"ratio {c['ratio']:6.2f}")
        w = report["wire_budget"]
        print(f"wire budget at {w['baudrate']} baud, {w['motors']} motors: {w['cycle_ms_fast_sync_read']:.3f} ms "
              f"(fast sync read + sync write), {w['cycle_ms_sync_read']:.3f} ms (sync read + sync write), "
              "plus turnarounds and USB latency on hardware")
        write_json(args.json, report)
        return 0
    except OSError as exc:  # a port or pty that cannot be opened; the project's errors go to the CLI
        print(f"cdpr hw {args.action}: {exc}", file=sys.stderr)
        return 2
