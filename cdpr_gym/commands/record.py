"""`cdpr record`: record teleop demonstrations into a LeRobot v3.0 dataset (progress bar + end summary)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from cdpr_gym.commands import add_follower_argument, add_task_argument, image_size, positive_int, reraise, write_json
from cdpr_gym.commands.teleop import add_view_arguments, view_kind, view_summary
from cdpr_gym.errors import CdprError, UnknownNameError, ValidationError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_task_argument(parser, required=True)
    parser.add_argument("--episodes", type=positive_int, default=10, help="episodes to keep (added to the dataset)")
    parser.add_argument("--root", type=Path, required=True, help="dataset directory (created; --resume appends)")
    parser.add_argument("--master", default="sim", choices=("sim", "dynamixel", "none"),
                        help="action source: the simulated master, the real Dynamixel master, or none (the "
                             "scripted expert straight to the follower)")
    parser.add_argument("--operator", default="scripted", choices=("scripted", "keyboard", "human"),
                        help="who moves the master: scripted or keyboard on the sim master; keyboard or human on a "
                             "real one (the person at the handles; keys for keep/rerecord/stop either way)")
    add_follower_argument(parser)
    parser.add_argument("--resume", action="store_true", help="append to an existing dataset")
    parser.add_argument("--cameras", default="head",
                        help="comma-separated cameras (head, left_wrist, ...; a wrong name lists them) or 'none' "
                             "for state only")
    parser.add_argument("--image-size", type=image_size, default=(240, 320), help="camera image HxW in pixels")
    parser.add_argument("--fps", type=int, default=50, help="frames per second, 1..1000 (e.g. 30: frames of 33 / 34 ms "
                        "of sim time, exact on average)")
    parser.add_argument("--seed", type=int, help="seed of the first attempt, then +1 per attempt (default 0; on "
                        "--resume one past the dataset's last)")
    parser.add_argument("--max-steps", type=positive_int, help="max frames per episode (default: the task's limit)")
    parser.add_argument("--success-only", action="store_true", help="drop episodes that do not succeed")
    parser.add_argument("--start-gate", action="store_true",
                        help="start each episode once the operator's hands line up with the follower")
    parser.add_argument("--reset-time", type=float, default=0.0, help="wall-clock seconds between episodes")
    parser.add_argument("--tail", type=float, default=0.5,
                        help="seconds recorded after the task succeeds (the release finished; 0: stop at success)")
    parser.add_argument("--events", help="headless episode events: ATTEMPT:keep|rerecord|discard|stop@STEP,...")
    parser.add_argument("--dynamixel-config", type=Path, help="driver YAML for --master dynamixel")
    parser.add_argument("--port", help="--master dynamixel: LEFT[,RIGHT] serial ports (e.g. `cdpr hw emulate` ptys)")
    parser.add_argument("--master-loop", choices=("thread", "process"),
                        help="--master dynamixel: the master loop on a thread of the recorder or in a process of its "
                             "own with shared memory, out of reach of the renderer's and encoder's GIL (default: the "
                             "driver config's loop_mode)")
    parser.add_argument("--workers", type=positive_int, default=1,
                        help="recorder processes over disjoint scene seeds, merged into one dataset at the end "
                             "(lerobot's merge; shards kept in ROOT.shards/ until it succeeds)")
    parser.add_argument("--shard", help="I/N: record shard I of N (seeds seed+I+N*k) into --root, one job per "
                        "shard (SLURM array, Ray task); join the shards with `cdpr merge OUT SHARD...`")
    parser.add_argument("--push-to-hub", metavar="REPO", help="upload the dataset to the Hugging Face Hub as REPO "
                        "(LeRobotDataset.push_to_hub) once recorded")
    add_view_arguments(parser)
    parser.add_argument("--json", type=Path, help="write the end summary here")


def _cameras(text: str) -> tuple[str, ...]:
    """The --cameras list: names of the follower env's cameras, or none."""
    from cdpr_gym.envs.follower_env import CAMERAS

    cams = () if text.strip().lower() == "none" else tuple(c.strip() for c in text.split(",") if c)
    for c in cams:
        if c not in CAMERAS:
            raise UnknownNameError(f"cameras: unknown camera {c!r}; choose from {', '.join(CAMERAS)} or none")
    return cams


class _ViewOpener:
    """Opens the operator's view on the env the recorder steps (record's `view`, called once start-up has
    succeeded: only then is the view's line printed), and keeps it for the summary."""

    def __init__(self, args: argparse.Namespace, keys: tuple) -> None:
        self.args, self.keys = args, keys
        self.view = None

    def __call__(self, env):
        from cdpr_gym.view import make_view

        kind = view_kind(self.args)
        if kind == "none":
            return None
        self.view = make_view(kind, env, keys=self.keys, rerun_save=self.args.rerun_save,
                              screenshot=self.args.screenshot)
        return self.view


def _view_opener(args: argparse.Namespace, cfg) -> _ViewOpener | None:
    """The view the recording shows (--view; parallel workers record headless)."""
    from cdpr_gym.inputs.keyboard import KEY_MAP, RECORD_KEYS

    if args.workers > 1:
        if args.view not in (None, "none") or args.screenshot is not None:
            raise ValidationError("view: parallel workers record headless; use --view none or --workers 1")
        return None
    return _ViewOpener(args, (KEY_MAP if cfg.master == "sim" and cfg.operator == "keyboard" else ()) + RECORD_KEYS)


class _Progress:
    """The progress bar (and, for a person, the key line), shown once the recorder has started."""

    def __init__(self, cfg) -> None:
        self.cfg, self.bar, self.wins = cfg, None, [0, 0]

    def __call__(self, ev: dict) -> None:
        from tqdm import tqdm

        if ev["kind"] == "start" or self.bar is None:
            if self.bar is None:
                if self.cfg.operator != "scripted":
                    print("keys: n = keep (save now), r = re-record, x = discard, q / Esc = stop"
                          + (", space = clutch; Tab / 1 / 2 pick the jogged hand: w/s a/d e/c move, u/j i/k o/l "
                             "rotate, t/g trigger, y/h rotation" if self.cfg.master == "sim" else ""), file=sys.stderr)
                self.bar = tqdm(total=self.cfg.episodes, desc=f"record {self.cfg.task}", unit="ep")
            if ev["kind"] == "start":
                return
        ok = f"{self.wins[0]}/{self.wins[1]}"
        if ev["kind"] == "frame":
            if ev["step"] % 25 == 0:
                self.bar.set_postfix(step=ev["step"], ok=ok)
        elif ev["kind"] == "saved":
            self.wins[0] += int(ev["success"])
            self.wins[1] += 1
            self.bar.set_postfix(ok=f"{self.wins[0]}/{self.wins[1]}")
            self.bar.update(1)
        else:
            self.bar.set_postfix(ok=ok, note="discarded")

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def run(args: argparse.Namespace) -> int:
    from policies.experts import make_expert
    from recorder.parallel import parse_shard, record_parallel
    from recorder.session import RecordConfig, parse_events, record

    with reraise(ValidationError, ValueError):
        cfg = RecordConfig(
            task=args.task, root=args.root, episodes=args.episodes, master=args.master, operator=args.operator,
            fps=args.fps, resume=args.resume, seed=args.seed, max_steps=args.max_steps,
            success_only=args.success_only, start_gate=args.start_gate, reset_time=args.reset_time, tail=args.tail,
            scripted_events=parse_events(args.events), dynamixel_config=args.dynamixel_config,
            ports=tuple(p for p in (args.port or "").split(",") if p), cameras=_cameras(args.cameras),
            image_size=args.image_size, expert_factory=make_expert, master_loop=args.master_loop,
            shard=parse_shard(args.shard) if args.shard else (0, 1), follower=args.follower)
        if args.workers > 1 and (cfg.operator != "scripted" or cfg.master == "dynamixel"):
            raise ValidationError("workers: parallel recording is for headless sessions (--master none|sim "
                                  "--operator scripted)")
    open_view = _view_opener(args, cfg)
    progress = _Progress(cfg)
    try:
        with reraise(ValidationError, ValueError), reraise(CdprError, OSError):
            summary = record_parallel(cfg, args.workers, progress) if args.workers > 1 else record(
                cfg, progress, view=open_view)
    finally:
        progress.close()
    print(f"episodes {summary['episodes']} (dataset total {summary['total_episodes']}), frames {summary['frames']}, "
          f"success rate {summary['success_rate']:.0%}, dropped frames {summary['dropped_frames']}, "
          f"discarded attempts {summary['discarded']}, "
          f"recorder overhead {summary['overhead_ms_per_frame']:.2f} ms/frame, "
          f"max wait between episodes {summary['inter_episode_wait_s_max']:.2f} s"
          + (f", {summary['workers']} workers: {summary['episodes_per_s']:.2f} episodes/s, merge "
             f"{summary['merge_s']:.1f} s" if "workers" in summary else "")
          + (" (interrupted)" if summary["interrupted"] else ""))
    if open_view is not None and open_view.view is not None:
        summary.update(view_summary(open_view.view, summary["record_s"], args.screenshot))
    write_json(args.json, summary)
    if args.push_to_hub and not summary["interrupted"]:
        from recorder.dataset import push_to_hub

        push_to_hub(args.root, args.push_to_hub)
        print(f"pushed to the Hub as {args.push_to_hub}")
    return 130 if summary["interrupted"] else 0
