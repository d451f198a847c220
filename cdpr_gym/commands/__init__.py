"""Every `cdpr` subcommand: `<verb>.py` with `add_arguments(parser)` and `run(args)` (parse, call one library
function, print). argparse lives only here and in cdpr_gym/cli.py; modules import heavy libraries inside `run`,
so `cdpr X --help` stays light. The helpers below are shared argument types, error bridging and the `--json`
writer."""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from cdpr_gym.errors import CdprError, ValidationError

__all__ = ["add_follower_argument", "add_task_argument",
           "count", "image_size", "positive_int", "positive_seconds", "reraise", "seconds",
           "write_json"]


def write_json(path: Path | None, data) -> None:
    """Write a command's `--json` result (indented, trailing newline), creating its folder; None writes nothing.
    A path that cannot be written (under a file, read-only) is a one-line ValidationError naming --json."""
    if path is not None:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(json.dumps(data, indent=2) + "\n")
        except OSError as exc:
            raise ValidationError(f"--json: cannot write {path}: {exc.strerror or exc}") from exc


def _bounded_int(low: int):
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
        if value < low:
            raise argparse.ArgumentTypeError(f"must be at least {low}, got {value}")
        return value

    parse.__name__ = f"int>={low}"
    return parse


positive_int = _bounded_int(1)  # argparse type: an integer ≥ 1 (episodes, steps, cycles)
count = _bounded_int(0)  # argparse type: an integer ≥ 0 (how many videos)


def _seconds(positive: bool):
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected seconds, got {text!r}") from None
        if not (math.isfinite(value) and (value > 0 if positive else value >= 0)):
            raise argparse.ArgumentTypeError(f"must be a finite number of seconds {'>' if positive else '>='} 0, "
                                             f"got {text!r}")
        return value

    parse.__name__ = "seconds>0" if positive else "seconds>=0"
    return parse


seconds = _seconds(positive=False)  # argparse type: a finite number of seconds ≥ 0 (a latency, a reset pause)
positive_seconds = _seconds(positive=True)  # argparse type: a finite number of seconds > 0 (a duration)


def image_size(text: str) -> tuple[int, int]:
    """argparse type: an image size `HxW` in pixels, e.g. 240x320."""
    try:
        h, w = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected HxW like 240x320, got {text!r}") from None
    if h < 1 or w < 1:
        raise argparse.ArgumentTypeError(f"height and width must be positive, got {text!r}")
    return h, w


@contextmanager
def reraise(error: type[CdprError], *types: type[Exception]) -> Iterator[None]:
    """Re-raise the plain exceptions `types` that a library raises for a user's ordinary mistakes (a missing
    file, a value out of range) as the project's `error`, so the CLI prints them as one line."""
    try:
        yield
    except CdprError:
        raise
    except types as exc:
        raise error(str(exc)) from exc


def add_follower_argument(parser: argparse.ArgumentParser) -> None:
    """`--follower`: the follower's arms (cdpr_gym.follower.standard.FOLLOWERS), the seed's by default."""
    from cdpr_gym.follower.models import MODELS  # mujoco only, no mink

    parser.add_argument("--follower", choices=("seed", *MODELS), default="seed",
                        help="the follower's arms: the seed's 8-DoF arms on rails (default) or a standard model "
                             "through mink IK (aloha: ACT's ViperX pair, panda, ur5e, so100: the SO-101)")


def add_task_argument(parser: argparse.ArgumentParser, **kwargs) -> None:
    """`--task`: a task's short name (the registered tasks) or its full env id; kwargs go to add_argument."""
    from cdpr_gym.envs.tasks import TASKS

    parser.add_argument("--task", help=f"{' | '.join(TASKS)}, or a full env id", **kwargs)
