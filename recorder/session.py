"""The record loop: follower env + action source + EpisodeWriter, with episode control.

Per frame k of an episode: the observation before the step, then one step of the source's env (the teleop env:
the master loop for one env step, then the follower; or the scripted expert straight to the follower), the
follower action that step produced (`info["action"]`) and the master's raw side after its loop (if any) → one
dataset frame. In sim every frame advances exactly 1/fps s of
sim time (the env's control_dt; whole 1 ms physics steps, alternating 33 / 34 ms at 30 fps, exact over k frames),
so no frame is ever late or dropped; on a real master the loop is paced by
the master and late frames (period > 1.5/fps) are counted.

Episode control: an episode ends on task success, at max_steps, or on an event: `keep` (save now), `rerecord`
(discard this attempt and record the same scene, same seed, again), `discard` (drop it, go on with a new
scene), `stop` (save it and end the session). Events come from the
master's pedals / keyboard or, headless, from `scripted_events` {(attempt, step): event}. `success_only` drops
failed attempts; `start_gate` waits (follower still) until the operator's hands line up with the follower;
`reset_time` s of wall time pass between episodes (the operator resets the scene / hands). Every frame's
task text is the task's own instruction (`Task.instruction`). The scripted operator's expert comes from
`RecordConfig.expert_factory` (the command layer passes policies.experts.make_expert).
"""

from __future__ import annotations

import dataclasses
import datetime
import signal
import threading
import time
from collections.abc import Callable
from pathlib import Path

import gymnasium as gym
import mujoco
import numpy as np

from cdpr_gym.registration import TASKS, resolve_task, task_name
from cdpr_gym.timing import RealTime, check_fps
from recorder.dataset import REPLAY_MODEL, REPLAY_SEED, REPLAY_STATE, REPLAY_TASK, max_seed
from recorder.sources import EVENTS, ExpertFactory, Source, make_source
from recorder.writer import EpisodeWriter

__all__ = ["RecordConfig", "record", "build_features", "make_env", "parse_events"]


@dataclasses.dataclass
class RecordConfig:
    """One recording session. fps: whole frames per second in 1..1000 (each frame is 1/fps s of sim time, exactly
    on average: on the 1 ms physics step 30 fps alternates 33 and 34 ms frames); image_size (H, W) px; cameras ()
    = state only; max_steps None = the task's episode limit scaled to fps; seed: first attempt's seed (None: 0,
    or on resume one past the dataset's largest seed); shard (I, N): this recorder's share of the scenes, seeds
    seed + I + N·k (k = 0, 1, ...: disjoint across the N shards, also on resume); expert_factory(task,
    control_dt=s): the scripted operator's expert (needed for operator 'scripted')."""

    task: str
    root: Path
    episodes: int = 10
    master: str = "sim"
    operator: str = "scripted"
    cameras: tuple[str, ...] = ("head",)
    image_size: tuple[int, int] = (240, 320)
    fps: int = 50
    resume: bool = False
    seed: int | None = None
    max_steps: int | None = None
    success_only: bool = False
    start_gate: bool = False
    reset_time: float = 0.0
    max_attempts: int | None = None
    scripted_events: dict = dataclasses.field(default_factory=dict)
    dynamixel_config: Path | None = None
    ports: tuple[str, ...] = ()
    expert_factory: ExpertFactory | None = None
    shard: tuple[int, int] = (0, 1)


def parse_events(text: str | None) -> dict[tuple[int, int], str]:
    """'ATTEMPT:EVENT@STEP,...' (e.g. '0:rerecord@10,2:stop@5') → {(attempt, step): event}; attempts count
    from 0 in this session, steps from 1 (the event fires after that many frames)."""
    out = {}
    for item in filter(None, (text or "").split(",")):
        try:
            attempt, rest = item.split(":")
            event, step = rest.split("@")
            key = (int(attempt), int(step))
        except ValueError:
            raise ValueError(f"events: {item!r} is not ATTEMPT:EVENT@STEP") from None
        if event not in EVENTS:
            raise ValueError(f"events: {event!r} is not one of {', '.join(EVENTS)}")
        out[key] = event
    return out


def make_env(task: str, cameras: tuple[str, ...], image_size: tuple[int, int], fps: int):
    """The follower env for recording: 1/fps s per step, pixels + agent_pos (or state only without cameras)."""
    fps = check_fps(fps)
    kwargs = {"obs_type": "pixels_agent_pos", "cameras": tuple(cameras)} if cameras else {"obs_type": "state"}
    return gym.make(resolve_task(task), image_size=tuple(image_size), control_dt=1.0 / fps,
                    disable_env_checker=True, max_episode_steps=None, **kwargs).unwrapped


def build_features(env, cameras, image_size, master_features: dict) -> dict:
    """LeRobot features: action, observation.state, observation.environment_state, images, master fields and the
    per-frame replay columns (seed, initial MuJoCo state, model hash)."""
    h, w = image_size
    feats = {
        "action": {"dtype": "float32", "shape": (16,), "names": list(env.action_names)},
        "observation.state": {"dtype": "float32", "shape": (len(env.state_names),), "names": list(env.state_names)},
        "observation.environment_state": {"dtype": "float32", "shape": (len(env.environment_state_names),),
                                          "names": list(env.environment_state_names)},
    }
    for cam in cameras:
        feats[f"observation.images.{cam}"] = {"dtype": "video", "shape": (h, w, 3),
                                              "names": ["height", "width", "channels"]}
    feats.update(master_features)
    n_state = len(env.get_sim_state())
    feats[REPLAY_TASK] = {"dtype": "uint8", "shape": (32,), "names": [f"c{i}" for i in range(32)]}
    feats[REPLAY_SEED] = {"dtype": "int64", "shape": (1,), "names": ["seed"]}
    feats[REPLAY_STATE] = {"dtype": "float64", "shape": (n_state,), "names": [f"s{i}" for i in range(n_state)]}
    feats[REPLAY_MODEL] = {"dtype": "uint8", "shape": (32,), "names": [f"b{i}" for i in range(32)]}
    return feats


def replay_fields(task: str, seed: int, state0: np.ndarray, model_hash: str) -> dict:
    """An episode's per-frame replay columns: task name, env seed, MuJoCo state after reset, sha256 (hex) of the
    model."""
    return {REPLAY_TASK: np.frombuffer(task.encode("ascii").ljust(32, b"\0"), dtype=np.uint8).copy(),
            REPLAY_SEED: np.array([seed], dtype=np.int64), REPLAY_STATE: np.asarray(state0, dtype=np.float64),
            REPLAY_MODEL: np.frombuffer(bytes.fromhex(model_hash), dtype=np.uint8).copy()}


def _episode_metadata(cfg: RecordConfig, env, source: Source, seed: int, attempt: int, state0: np.ndarray) -> dict:
    return {
        "task": task_name(cfg.task),
        "env_id": resolve_task(cfg.task),
        "task_text": TASKS[task_name(cfg.task)].instruction,
        "seed": seed,
        "attempt": attempt,
        "fps": cfg.fps,
        "control_dt": env.control_dt,
        "cameras": list(cfg.cameras),
        "image_size": list(cfg.image_size),
        "initial_sim_state": state0.tolist(),
        "mujoco_version": mujoco.__version__,
        "model_hash": env.model_hash(),
        "recorded_at": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        **source.metadata(),
    }


def _raise_interrupt(signum, frame):
    raise KeyboardInterrupt


def record(cfg: RecordConfig, progress: Callable[[dict], None] | None = None, view=None) -> dict:
    """Record `cfg.episodes` kept episodes into the dataset at cfg.root; returns the session summary.
    view(env): opens the operator's view (cdpr_gym.view) on the env the recorder steps; it is updated once
    per frame (a snapshot, never blocking) and closed at the end; with one a sim master runs in real time (1/fps
    wall s per frame) and `fps` is the achieved rate.
    SIGINT / SIGTERM drop the episode being recorded, publish the saved ones and return (interrupted=True).
    progress(event dict) is called per frame ('frame') and per episode outcome ('saved'/'discarded')."""
    short = task_name(cfg.task)
    env = make_env(short, cfg.cameras, cfg.image_size, cfg.fps)
    try:
        source = make_source(env, cfg.master, cfg.operator, cfg.dynamixel_config, cfg.ports, cfg.expert_factory)
    except BaseException:
        env.close()
        raise
    stepper = source.env  # the one teleop loop: step(None) runs the master, then the follower
    try:
        view = None if view is None else view(stepper)
    except BaseException:
        source.close()
        raise
    max_steps = cfg.max_steps or round(TASKS[short].max_episode_steps * 0.02 * cfg.fps)
    features = build_features(env, cfg.cameras, cfg.image_size, source.features())
    try:
        writer = EpisodeWriter(cfg.root, cfg.fps, features, resume=cfg.resume)
    except BaseException:
        source.close()
        raise
    index, count = cfg.shard
    first_seed = (cfg.seed or 0) + index
    top = max_seed(cfg.root) if cfg.resume and cfg.seed is None else None
    if top is not None:  # the shard's first seed past the dataset's largest
        first_seed += count * max(0, (top - first_seed) // count + 1)
    text = TASKS[short].instruction
    cam_keys = [(c, f"observation.images.{c}") for c in cfg.cameras]
    stats = {"kept": 0, "successes": 0, "frames": 0, "attempts": 0, "discarded": 0,
             "overhead_s": 0.0, "wait_s": [], "period_s": []}
    interrupted = False
    main_thread = threading.current_thread() is threading.main_thread()  # signals can only be set there
    old_term = signal.signal(signal.SIGTERM, _raise_interrupt) if main_thread else None
    max_attempts = cfg.max_attempts or max(3 * cfg.episodes, cfg.episodes + 10)
    t_session = time.perf_counter()
    clock = RealTime(1.0 / cfg.fps) if view is not None and cfg.master != "dynamixel" else None
    event, scenes, seed = None, 0, first_seed
    try:
        while stats["kept"] < cfg.episodes and stats["attempts"] < max_attempts:
            attempt = stats["attempts"]
            if event != "rerecord":  # a re-record repeats the scene of the attempt it replaces
                seed = first_seed + count * scenes
                scenes += 1
            t_wait = time.perf_counter()
            obs, info = stepper.reset(seed=seed)
            if cfg.start_gate and not source.start_gate(env):
                break  # stop pressed while waiting
            state0 = env.get_sim_state()
            replay = replay_fields(short, seed, state0, env.model_hash())
            stats["wait_s"].append(time.perf_counter() - t_wait)
            event, steps = None, 0
            t_prev = time.perf_counter()
            while steps < max_steps:
                env_state = env.environment_state().astype(np.float32)
                obs_next, _, terminated, _, info = stepper.step(None)
                if view is not None:
                    view.update(stepper, info, {"episode": stats["kept"], "state": "recording"}, obs_next)
                    if clock is not None:
                        clock.wait()
                t0 = time.perf_counter()
                frame = {
                    "action": info["action"],
                    "observation.state": obs["agent_pos"].astype(np.float32),
                    "observation.environment_state": env_state,
                    "task": text,
                    **source.fields(),
                    **replay,
                }
                for cam, key in cam_keys:
                    frame[key] = obs["pixels"][cam]
                writer.add_frame(frame)
                stats["overhead_s"] += time.perf_counter() - t0
                obs = obs_next
                steps += 1
                now = time.perf_counter()
                stats["period_s"].append(now - t_prev)
                t_prev = now
                event = cfg.scripted_events.get((attempt, steps)) or next(
                    (e for e in EVENTS if e in source.events()), None)
                if progress is not None:
                    progress({"kind": "frame", "episode": stats["kept"], "step": steps})
                if terminated or event is not None:
                    break
            success = bool(info["is_success"])
            stats["attempts"] += 1
            keep = event not in ("rerecord", "discard") and (success or not cfg.success_only)
            if view is not None:
                view.update(stepper, info, {"episode": stats["kept"], "state": "saving" if keep else "reset",
                                            "event": event})
            if keep:
                meta = _episode_metadata(cfg, env, source, seed, attempt, state0)
                writer.save_episode({**meta, "length": steps, "success": success})
                stats["kept"] += 1
                stats["successes"] += int(success)
                stats["frames"] += steps
            else:
                writer.discard_episode()
                stats["discarded"] += 1
            if progress is not None:
                progress({"kind": "saved" if keep else "discarded", "episode": stats["kept"], "success": success})
            if event == "stop":
                break
            if cfg.reset_time > 0 and stats["kept"] < cfg.episodes and not _reset_period(cfg.reset_time, source):
                break
    except KeyboardInterrupt:
        interrupted = True
        writer.discard_episode()
    finally:
        if main_thread:
            signal.signal(signal.SIGTERM, old_term)
        t_record = time.perf_counter() - t_session
        t_close = time.perf_counter()
        try:
            writer.close()
        finally:
            if view is not None:
                view.close()
            source.close()
    periods = np.array(stats["period_s"][1:] or [0.0])
    summary = {
        "root": str(cfg.root),
        "task": short,
        "episodes": writer.published,
        "total_episodes": writer.start_episodes + writer.published,
        "frames": stats["frames"],
        "successes": stats["successes"],
        "success_rate": stats["successes"] / stats["kept"] if stats["kept"] else 0.0,
        "attempts": stats["attempts"],
        "discarded": stats["discarded"],
        "dropped_frames": stats["frames"] - sum(n for _, n in writer.saved),
        "late_frames": int(np.sum(periods > 1.5 / cfg.fps)) if cfg.master == "dynamixel" else 0,
        # achieved: frames per wall s on a real master (its loop paces the env) or with a view (the sim in real
        # time), the sim's exact 1/fps s otherwise
        "fps": float(1.0 / periods.mean()) if (cfg.master == "dynamixel" or clock is not None) and periods.mean() > 0
        else float(cfg.fps),
        "fps_target": cfg.fps,
        **_master_loop_stats(source),
        "cameras": list(cfg.cameras),
        "master": cfg.master,
        "operator": cfg.operator,
        "interrupted": interrupted,
        "record_s": t_record,
        "final_flush_s": time.perf_counter() - t_close,
        "loop_fps": float(1.0 / periods.mean()) if periods.mean() > 0 else 0.0,
        "period_jitter_ms": float(periods.std() * 1e3),
        "overhead_ms_per_frame": stats["overhead_s"] / max(len(stats["period_s"]), 1) * 1e3,
        "inter_episode_wait_s_max": max(stats["wait_s"][1:], default=0.0),
        "background_save_s_max": max(writer.save_seconds, default=0.0),
    }
    return summary


def _master_loop_stats(source) -> dict:
    """A real master's loop figures: master_rate_hz {p50, p1} (the rates of the p50 and p99 periods) and
    master_overruns (missed deadlines); nothing for a source without a loop thread."""
    loop = getattr(getattr(source, "runner", None), "loop", None)
    if loop is None:
        return {}
    stats = loop.stats()
    return {"master_rate_hz": stats["rate_hz"], "master_overruns": stats["overruns"]}


def _reset_period(seconds: float, source) -> bool:
    """Wall-clock pause between episodes while the master keeps running; False when `stop` was pressed."""
    end = time.perf_counter() + seconds
    while time.perf_counter() < end:
        source.tick()
        if "stop" in source.events():
            return False
    return True
