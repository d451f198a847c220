"""`cdpr bench NAME [--json PATH]`: run a registered benchmark and print its cases (ours vs anchor, ratio > 1 =
better). The registry is cdpr_gym.benchmarks.BENCHMARKS."""

from __future__ import annotations

import argparse
from pathlib import Path

from cdpr_gym.benchmarks import BENCHMARKS
from cdpr_gym.commands import write_json
from cdpr_gym.errors import ValidationError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    parser.description = "run a benchmark and print its cases: ours vs the anchor, ratio > 1 = ours better"
    parser.epilog = "benchmarks:\n" + "\n".join(f"  {name:<8} {text}" for name, (_, text) in BENCHMARKS.items())
    parser.add_argument("name", choices=list(BENCHMARKS), metavar="NAME", help="one of: " + ", ".join(BENCHMARKS))
    parser.add_argument("--json", type=Path, default=None, help="write the cases (or the whole report) here")
    parser.add_argument("--scaling", action="store_true",
                        help="record only: per-episode save/recording and resume time at 10..10,000 episodes")


def print_cases(cases: list[dict]) -> None:
    """A small table of cases."""
    print(f"{'case':<44} {'ours':>12} {'anchor':>12} {'unit':>8} {'ratio':>8}")
    for c in cases:
        anchor = "-" if c.get("anchor") is None else f"{c['anchor']:.4g}"
        ratio = "-" if c.get("ratio") is None else f"{c['ratio']:.2f}"
        print(f"{c['case']:<44} {c['ours']:>12.4g} {anchor:>12} {c['unit']:>8} {ratio:>8}")


def run(args: argparse.Namespace) -> int:
    from cdpr_gym.benchmarks import run as run_benchmark

    if args.scaling and args.name != "record":
        raise ValidationError(f"--scaling: only the record benchmark has it, not {args.name}")
    result = run_benchmark(args.name, **({"scaling": True} if args.scaling else {}))
    print_cases(result["cases"] if isinstance(result, dict) else result)
    write_json(args.json, result)
    return 0
