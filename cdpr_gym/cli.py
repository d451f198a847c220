"""The `cdpr` command: parses the subcommand name, then imports only that subcommand's module.

Each subcommand module (cdpr_gym/commands/<name>.py) defines
`add_arguments(parser)` and `run(args) -> int`.
"""

from __future__ import annotations

import argparse
import importlib
import sys

# name -> (module, one-line help). Modules are imported only when their command runs.
COMMANDS: dict[str, tuple[str, str]] = {
    "demo": ("cdpr_gym.commands.demo", "run scripted bimanual teleop on the simulated default; write video + summary"),
    "workspace": ("cdpr_gym.commands.workspace", "wrench-feasible / near-zero-orientation workspace analysis, PNGs"),
    "calibrate": ("cdpr_gym.commands.calibrate", "calibrate l0 (home pose or self-calibration) and gimbal offsets"),
    "bench": ("cdpr_gym.commands.bench", "benchmarks: core | env | record (ratios vs anchors, --json PATH)"),
    "experts": ("cdpr_gym.commands.experts", "run a scripted expert on a task and report its success rate"),
    "hw": ("cdpr_gym.commands.hw", "Dynamixel hardware: scan | emulate | bench"),
    "record": ("cdpr_gym.commands.record", "record teleop demonstrations into a LeRobot v3.0 dataset"),
    "replay": ("cdpr_gym.commands.replay", "replay a recorded episode against the follower"),
    "train": ("cdpr_gym.commands.train", "train a lerobot policy on a recorded dataset"),
    "eval": ("cdpr_gym.commands.eval", "evaluate a trained policy in the follower env"),
    "pipeline": ("cdpr_gym.commands.pipeline", "record -> train -> eval -> report"),
}


def _top_parser() -> argparse.ArgumentParser:
    lines = "\n".join(f"  {name:<10} {text}" for name, (_, text) in COMMANDS.items())
    parser = argparse.ArgumentParser(
        prog="cdpr",
        description="cdpr-gym: dual CDPR teleoperation master, bimanual follower, LeRobot recording.",
        epilog=f"commands:\n{lines}\n\nrun `cdpr COMMAND --help` for a command's options",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("command", nargs="?", help="one of: " + ", ".join(COMMANDS))
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    top = _top_parser()
    if not argv or argv[0] in ("-h", "--help"):
        top.print_help()
        return 0
    name = argv[0]
    if name not in COMMANDS:
        top.error(f"unknown command {name!r}; choose from: {', '.join(COMMANDS)}")
    module_name, text = COMMANDS[name]
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        if exc.name and module_name.startswith(exc.name):
            print(f"cdpr {name}: not available in this build ({module_name} missing)", file=sys.stderr)
            return 2
        raise
    parser = argparse.ArgumentParser(prog=f"cdpr {name}", description=text)
    module.add_arguments(parser)
    args = parser.parse_args(argv[1:])
    return int(module.run(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
