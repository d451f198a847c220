"""`cdpr paper`: rerun the seed paper's evaluation (Cheng & Hughes) on the simulated master with the real device's
error sources (cdpr_gym.core.errors_model.ErrorModel.paper()) and write its figures (PNG), a markdown table (the
paper's number beside ours) and a JSON summary (cdpr_gym.studies.evaluation)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from cdpr_gym.commands import positive_int, write_json


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=Path, default=Path("out/paper"), help="folder for the PNG figures and table")
    parser.add_argument("--json", type=Path, default=None, help="write the summary here")
    parser.add_argument("--quick", action="store_true",
                        help="fewer poses (2000), a coarser workspace grid and 4 episodes per latency")
    parser.add_argument("--poses", type=positive_int, default=None,
                        help="displacement poses over both hands (default 9000, --quick 2000)")
    parser.add_argument("--episodes", type=positive_int, default=None,
                        help="pick_place episodes per link latency (default 20, --quick 4)")
    parser.add_argument("--spacing", type=float, default=None,
                        help="workspace grid spacing, m (default 0.02, --quick 0.03)")
    parser.add_argument("--geometry", default="default", metavar="NAME",
                        help="'default' for the default layout cdpr_<side>.yaml (alternating: nominal mode, "
                             "passive orientation; the README's table), or a shipped geometry variant "
                             "cdpr_<side>_NAME.yaml: crossed (the seed's), twisted_wide, twisted, twisted30 "
                             "(default: default)")
    parser.add_argument("--tension-mode", choices=["nominal", "measured"], default=None,
                        help="the core's tension mode for the haptic and latency runs (nominal: the seed's mode, no "
                             "orientation hold; default: the geometry's own, nominal but for crossed)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the device draw, poses and episodes")


def run(args: argparse.Namespace) -> int:
    from cdpr_gym.core import CdprGeometry
    from cdpr_gym.studies.evaluation import run_study, table
    from policies.experts import make_expert

    geometries = None if args.geometry == "default" else CdprGeometry.variant(args.geometry)
    summary = run_study(args.out, make_expert, geometries, poses=args.poses or (2000 if args.quick else 9000),
                        episodes=args.episodes or (4 if args.quick else 20),
                        spacing=args.spacing or (0.03 if args.quick else 0.02), tension_mode=args.tension_mode,
                        seed=args.seed, quick=args.quick)
    print(table(summary))
    write_json(args.json, summary)
    print(json.dumps({k: summary[k] for k in ("passive_rotation", "displacement", "workspace", "latency", "timing")}))
    return 0
