"""`cdpr bench KIND [--json PATH]`: run a benchmark and print its cases (ours vs anchor, ratio > 1 = better)."""

from __future__ import annotations

import importlib
import json
from pathlib import Path

KINDS = {
    "core": "cdpr_gym.benchmarks.core",
    "env": "cdpr_gym.benchmarks.env",
    "master": "cdpr_gym.benchmarks.master",
    "record": "cdpr_gym.benchmarks.record",
}


def add_arguments(parser) -> None:
    parser.add_argument("kind", choices=sorted(KINDS), help="what to measure")
    parser.add_argument("--json", type=Path, default=None, help="write the list of cases here")


def print_cases(cases: list[dict]) -> None:
    """A small table of cases."""
    print(f"{'case':<44} {'ours':>12} {'anchor':>12} {'unit':>8} {'ratio':>8}")
    for c in cases:
        anchor = "-" if c.get("anchor") is None else f"{c['anchor']:.4g}"
        ratio = "-" if c.get("ratio") is None else f"{c['ratio']:.2f}"
        print(f"{c['case']:<44} {c['ours']:>12.4g} {anchor:>12} {c['unit']:>8} {ratio:>8}")


def run(args) -> int:
    cases = importlib.import_module(KINDS[args.kind]).run()
    print_cases(cases)
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(cases, indent=2))
    return 0
