"""`cdpr merge`: join recorded shards (`cdpr record --shard I/N`, one job each) into one LeRobot dataset."""

from __future__ import annotations

import argparse
from pathlib import Path

from cdpr_gym.commands import reraise, write_json
from cdpr_gym.errors import DatasetError, ValidationError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("out", type=Path, help="the merged dataset's directory (new)")
    parser.add_argument("shards", type=Path, nargs="+", help="the shard datasets, in the order to merge")
    parser.add_argument("--json", type=Path, help="write the summary here")


def run(args: argparse.Namespace) -> int:
    from recorder.parallel import merge

    with reraise(ValidationError, ValueError), reraise(DatasetError, OSError):
        summary = merge(args.out, args.shards)
    print(f"merged {summary['shards']} shards into {args.out}: {summary['episodes']} episodes, "
          f"{summary['frames']} frames in {summary['merge_s']:.1f} s")
    write_json(args.json, summary)
    return 0
