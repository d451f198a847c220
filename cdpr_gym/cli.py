"""The `cdpr` command: parses the subcommand name, then imports only that subcommand's module.

Each subcommand module (cdpr_gym/commands/<name>.py) defines `add_arguments(parser)` and `run(args) -> int`.
The project's own errors (cdpr_gym.errors.CdprError) and bad arguments reach the user as one line,
`cdpr <cmd>: <message>`, exit 2; `--debug` (before or after the command) shows the traceback instead.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from pathlib import Path

from cdpr_gym.errors import CdprError, ValidationError

# name -> (module, one-line help). Modules are imported only when their command runs.
COMMANDS: dict[str, tuple[str, str]] = {
    "demo": ("cdpr_gym.commands.demo", "run scripted bimanual teleop on the simulated default; write video + summary"),
    "workspace": ("cdpr_gym.commands.workspace", "wrench-feasible / near-zero-orientation workspace analysis, PNGs"),
    "calibrate": ("cdpr_gym.commands.calibrate", "calibrate l0 (home pose or self-calibration) and gimbal offsets"),
    "bench": ("cdpr_gym.commands.bench", "run a benchmark against its anchors; `cdpr bench --help` lists them"),
    "experts": ("cdpr_gym.commands.experts", "run a scripted expert on a task and report its success rate"),
    "hw": ("cdpr_gym.commands.hw", "Dynamixel hardware: scan | emulate | hil | bench"),
    "teleop": ("cdpr_gym.commands.teleop", "teleoperate the follower through the master, with a live view"),
    "record": ("cdpr_gym.commands.record", "record teleop demonstrations into a LeRobot v3.0 dataset"),
    "merge": ("cdpr_gym.commands.merge", "merge recorded shards (cdpr record --shard I/N) into one dataset"),
    "replay": ("cdpr_gym.commands.replay", "replay a recorded episode against the follower"),
    "train": ("cdpr_gym.commands.train", "train a lerobot policy on a recorded dataset"),
    "eval": ("cdpr_gym.commands.eval", "evaluate a trained policy in the follower env"),
    "pipeline": ("cdpr_gym.commands.pipeline", "record -> train -> eval -> report"),
    "paper": ("cdpr_gym.commands.paper", "rerun the seed paper's evaluation on the sim master: figures + table"),
}
DEBUG = "--debug"


class Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line, `<prog>: <message>`, exit 2 (usage: `<prog> --help`)."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: {message} (see `{self.prog} --help`)\n")


def _top_parser() -> Parser:
    lines = "\n".join(f"  {name:<10} {text}" for name, (_, text) in COMMANDS.items())
    parser = Parser(
        prog="cdpr",
        description="cdpr-gym: dual CDPR teleoperation master, bimanual follower, LeRobot recording.",
        epilog=f"commands:\n{lines}\n\nrun `cdpr COMMAND --help` for a command's options",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(DEBUG, action="store_true", help="show the traceback of an error instead of one line")
    parser.add_argument("command", nargs="?", help="one of: " + ", ".join(COMMANDS))
    return parser


def check_json_path(path: Path | None) -> None:
    """Before a command runs: a `--json` path it could not write (under a file, in a read-only folder) is a
    one-line ValidationError naming --json, not a failure after the work."""
    if path is None:
        return
    folder = Path(path).parent
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    if not folder.is_dir() or not os.access(folder, os.W_OK):
        raise ValidationError(f"--json: cannot write {path}: {folder} is not a writable folder")


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    end = argv.index("--") if "--" in argv else len(argv)
    debug = DEBUG in argv[:end]
    argv = [a for a in argv[:end] if a != DEBUG] + argv[end:]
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
    parser = Parser(prog=f"cdpr {name}", description=text)
    parser.add_argument(DEBUG, action="store_true", help="show the traceback of an error instead of one line")
    module.add_arguments(parser)
    args = parser.parse_args(argv[1:])
    try:
        check_json_path(getattr(args, "json", None))
        return int(module.run(args) or 0)
    except CdprError as exc:
        if debug:
            raise
        print(f"cdpr {name}: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
