"""The record loop: follower env + action source + EpisodeWriter, with episode control.

Per frame k of an episode: the observation before the step, then one step of the source's env (the teleop env:
the master loop for one env step, then the follower; or the scripted expert straight to the follower), the
follower action that step produced (`info["action"]`), the task's success after it and the master's raw side
after its loop (if any) → one dataset frame. In sim every frame advances exactly 1/fps s of sim time (the env's
control_dt; whole 1 ms physics steps, alternating 33 / 34 ms at 30 fps, exact over k frames), so no frame is ever
late or dropped; on a real master the loop is paced by the master and late frames (period > 1.5/fps) are counted.

Episode control: an episode ends `tail` s after the task succeeds (the operator finishes letting go and backs
off, so the frames just before success have their action chunks demonstrated, not padded: a policy then learns
the last release as it learns the others), at max_steps, or on an event: `keep` (save now), `rerecord`
(discard this attempt and record the same scene, same seed, again), `discard` (drop it, go on with a new
scene), `stop` (save it and end the session). Events come from the master's pedals / keyboard or, headless, from
`scripted_events` {(attempt, step): event}. `success_only` drops failed attempts; `start_gate` waits (follower
still) until the operator's hands line up with the follower; `reset_time` s of wall time pass between episodes
(the operator resets the scene / hands). Every frame's task text is the task's own instruction
(`Task.instruction`). The scripted operator's expert comes from `RecordConfig.expert_factory` (the command layer
passes policies.experts.make_expert).

Start-up runs in the order that lets every bad input fail before anything is shown or written: the config is
checked when it is made (RecordConfig), then the root is locked (a file, an unwritable folder or another recorder
on it: refused), the env, source and writer are opened (a damaged dataset, mismatched features, a bad driver YAML
or port: refused), and only then the view opens and the `start` progress event fires.
"""

from __future__ import annotations

import dataclasses
import datetime
import math
import signal
import threading
import time
from collections.abc import Callable
from contextlib import contextmanager
from pathlib import Path

import mujoco
import numpy as np

from cdpr_gym.errors import ValidationError
from cdpr_gym.registration import TASKS, episode_steps, resolve_task, task_name
from cdpr_gym.timing import RealTime, check_fps
from recorder.dataset import max_seed
from recorder.env import make_env
from recorder.lock import RootLock
from recorder.schema import (
    ACTION,
    ENV_STATE,
    IMAGES,
    SEED_LIMIT,
    STATE,
    SUCCESS,
    build_features,
    episode_facts,
    robot_type,
)
from recorder.sources import EVENTS, ExpertFactory, Source, check_operator, make_source
from recorder.writer import EpisodeWriter

__all__ = ["RecordConfig", "parse_events", "record"]


@dataclasses.dataclass
class RecordConfig:
    """One recording session, checked when made (ValidationError naming the field). fps: whole frames per second
    in 1..1000 (each frame is 1/fps s of sim time, exactly on average: on the 1 ms physics step 30 fps alternates
    33 and 34 ms frames); image_size (H, W) px; cameras () = state only; max_steps None = the task's episode limit
    scaled to fps; seed: first attempt's seed (None: 0, or on resume one past the dataset's largest seed; seeds
    are int64: every seed the session may use stays below 2**63); shard (I, N): this recorder's share of the
    scenes, seeds seed + I + N·k (k = 0, 1, ...: disjoint across the N shards, also on resume); reset_time: wall s
    between episodes (finite, >= 0); tail: s recorded after the task succeeds (finite, >= 0; whole frames, within
    max_steps); expert_factory(task, control_dt=s): the scripted operator's expert (needed
    for operator 'scripted'); master_loop: where a real master's loop runs (thread | process; None: its driver
    config's loop_mode); follower: the arms (FollowerEnv's `follower`: seed, aloha, panda, ur5e, so100)."""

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
    tail: float = 0.5
    max_attempts: int | None = None
    scripted_events: dict = dataclasses.field(default_factory=dict)
    dynamixel_config: Path | None = None
    ports: tuple[str, ...] = ()
    expert_factory: ExpertFactory | None = None
    shard: tuple[int, int] = (0, 1)
    master_loop: str | None = None
    follower: str = "seed"

    def __post_init__(self) -> None:
        self.task = task_name(resolve_task(self.task))
        self.root = Path(self.root)
        self.cameras, self.image_size = tuple(self.cameras), tuple(self.image_size)
        try:
            self.fps = check_fps(self.fps)
        except ValueError as exc:
            raise ValidationError(str(exc)) from None
        for name in ("episodes", "max_steps", "max_attempts"):
            value = getattr(self, name)
            if value is not None and (not isinstance(value, int) or value < 1):
                raise ValidationError(f"{name}: must be a whole number >= 1, got {value!r}")
        index, count = self.shard
        if not 0 <= index < count:
            raise ValidationError(f"shard: {index}/{count} needs 0 <= I < N")
        if self.seed is not None and not (isinstance(self.seed, int) and 0 <= self.seed < SEED_LIMIT):
            raise ValidationError(f"seed: must be in 0..2**63-1 (an int64 column), got {self.seed}")
        last = (self.seed or 0) + index + count * self.attempts_limit
        if last >= SEED_LIMIT:
            raise ValidationError(f"seed: {self.seed} leaves no room for the session's seeds below 2**63 (up to "
                                  f"{last})")
        for name in ("reset_time", "tail"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
                raise ValidationError(f"{name}: must be a finite number of seconds >= 0, got {value}")
        if len(self.image_size) != 2 or min(self.image_size) < 1:
            raise ValidationError(f"image_size: must be (H, W) in pixels, got {self.image_size}")
        if self.master_loop not in (None, "thread", "process"):
            raise ValidationError(f"master_loop: {self.master_loop!r} is not one of thread, process")
        if self.master_loop is not None and self.master != "dynamixel":
            raise ValidationError("master_loop: the real master's loop (--master dynamixel); the sim master runs in "
                                  "lockstep")
        check_operator(self.master, self.operator)

    @property
    def attempts_limit(self) -> int:
        """Attempts the session makes at most (max_attempts, else 3 per episode and at least 10 more)."""
        return self.max_attempts or max(3 * self.episodes, self.episodes + 10)

    @property
    def steps_limit(self) -> int:
        """Frames an episode records at most."""
        return self.max_steps or episode_steps(self.task, self.fps)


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


def _notes(cfg: RecordConfig, env, source: Source, seed: int, attempt: int, state0: np.ndarray) -> dict:
    """The session's notes on one episode (meta/cdpr_episodes.jsonl)."""
    return {
        "task": cfg.task,
        "env_id": resolve_task(cfg.task),
        "task_text": TASKS[cfg.task].instruction,
        "seed": seed,
        "attempt": attempt,
        "fps": cfg.fps,
        "control_dt": env.control_dt,
        "cameras": list(cfg.cameras),
        "image_size": list(cfg.image_size),
        "initial_sim_state": state0.tolist(),
        "mujoco_version": mujoco.__version__,
        "model_hash": env.model_hash(),
        "follower": cfg.follower,
        "follower_model": env.follower_model(),
        "recorded_at": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        **source.metadata(),
    }


class _Parts:
    """A session's open parts in start-up order (root lock, env, source, writer, view), closed in reverse."""

    def __init__(self, cfg: RecordConfig, view: Callable | None) -> None:
        self.lock = RootLock(cfg.root)
        self.env = self.source = self.writer = self.view = None
        try:
            self.env = make_env(cfg.task, cfg.cameras, cfg.image_size, cfg.fps, cfg.follower)
            self.source = make_source(self.env, cfg.master, cfg.operator, cfg.dynamixel_config, cfg.ports,
                                      cfg.expert_factory, cfg.master_loop)
            features = build_features(self.env, cfg.cameras, cfg.image_size, self.source.features())
            self.writer = EpisodeWriter(cfg.root, cfg.fps, features, resume=cfg.resume, lock=self.lock,
                                        robot_type=robot_type(cfg.follower))
            self.view = None if view is None else view(self.source.env)
        except BaseException:
            self.close(failed=True)
            raise

    def close(self, failed: bool = False) -> None:
        try:
            if self.writer is not None:
                self.writer.close()
        finally:
            if self.view is not None:
                self.view.close()
            if self.source is not None:
                self.source.close()  # closes the env
            elif self.env is not None:
                self.env.close()
            self.lock.release(remove_if_empty=failed and self.writer is None)


@contextmanager
def _sigterm_as_interrupt():
    """SIGTERM raises KeyboardInterrupt, as SIGINT does (only the main thread can set a handler)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def interrupt(signum, frame):
        raise KeyboardInterrupt

    old = signal.signal(signal.SIGTERM, interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


class _Loop:
    """The episodes of one session over its open parts; `stats` counts what happened."""

    def __init__(self, cfg: RecordConfig, parts: _Parts, progress: Callable[[dict], None] | None) -> None:
        self.cfg, self.parts, self.progress = cfg, parts, progress or (lambda ev: None)
        self.env, self.source, self.writer, self.view = parts.env, parts.source, parts.writer, parts.view
        self.stepper = self.source.env  # the one teleop loop: step(None) runs the master, then the follower
        self.clock = RealTime(1.0 / cfg.fps) if self.view is not None and cfg.master != "dynamixel" else None
        self.text = TASKS[cfg.task].instruction
        self.cam_keys = [(c, IMAGES + c) for c in cfg.cameras]
        self.stats = {"kept": 0, "successes": 0, "frames": 0, "attempts": 0, "discarded": 0,
                      "overhead_s": 0.0, "wait_s": [], "period_s": []}
        self.first_seed = self._first_seed()

    def _first_seed(self) -> int:
        """The shard's first seed: cfg.seed + I, or on resume one stride past the dataset's largest seed."""
        index, count = self.cfg.shard
        first = (self.cfg.seed or 0) + index
        top = max_seed(self.cfg.root) if self.cfg.resume and self.cfg.seed is None else None
        if top is not None:
            first += count * max(0, (top - first) // count + 1)
        return first

    def run(self) -> None:
        """Attempts until cfg.episodes are kept, the attempts run out, or `stop`."""
        event, scenes, seed = None, 0, self.first_seed
        while self.stats["kept"] < self.cfg.episodes and self.stats["attempts"] < self.cfg.attempts_limit:
            if event != "rerecord":  # a re-record repeats the scene of the attempt it replaces
                seed = self.first_seed + self.cfg.shard[1] * scenes
                scenes += 1
            attempt = self.stats["attempts"]
            outcome = self._attempt(attempt, seed)
            if outcome is None:
                return  # stop pressed at the start gate
            event = self._conclude(attempt, seed, *outcome)
            if event == "stop":
                return
            if (self.cfg.reset_time > 0 and self.stats["kept"] < self.cfg.episodes
                    and not _reset_period(self.cfg.reset_time, self.source)):
                return

    def _facts(self, seed: int, state0: np.ndarray) -> dict:
        facts = episode_facts(self.cfg.task, seed, state0, self.env.model_hash(), mujoco.__version__,
                              self.cfg.follower)
        return {k: v for k, v in facts.items() if k in self.writer.features}

    def _attempt(self, attempt: int, seed: int):
        """Record one attempt's frames; (steps, success, event, state0, last info), or None when stop was pressed
        first."""
        t_wait = time.perf_counter()
        obs, info = self.stepper.reset(seed=seed)
        if self.cfg.start_gate and not self.source.start_gate(self.env):
            return None
        state0 = self.env.get_sim_state()
        facts = self._facts(seed, state0)
        with_success = SUCCESS in self.writer.features
        self.stats["wait_s"].append(time.perf_counter() - t_wait)
        event, steps, t_prev = None, 0, time.perf_counter()
        tail, succeeded = round(self.cfg.tail * self.cfg.fps), None  # frames after success; the step it came
        while steps < self.cfg.steps_limit:
            env_state = self.env.environment_state().astype(np.float32)
            obs_next, _, terminated, _, info = self.stepper.step(None)
            if self.view is not None:
                self.view.update(self.stepper, info, {"episode": self.stats["kept"], "state": "recording"}, obs_next)
                if self.clock is not None:
                    self.clock.wait()
            t0 = time.perf_counter()
            frame = {ACTION: info["action"], STATE: obs["agent_pos"].astype(np.float32), ENV_STATE: env_state,
                     "task": self.text, **self.source.fields(), **facts}
            if with_success:
                frame[SUCCESS] = np.array([bool(info["is_success"])])
            for cam, key in self.cam_keys:
                frame[key] = obs["pixels"][cam]
            self.writer.add_frame(frame)
            self.stats["overhead_s"] += time.perf_counter() - t0
            obs = obs_next
            steps += 1
            now = time.perf_counter()
            self.stats["period_s"].append(now - t_prev)
            t_prev = now
            event = self.cfg.scripted_events.get((attempt, steps)) or next(
                (e for e in EVENTS if e in self.source.events()), None)
            self.progress({"kind": "frame", "episode": self.stats["kept"], "step": steps})
            if terminated and succeeded is None:
                succeeded = steps
            if event is not None or (succeeded is not None and steps - succeeded >= tail):
                break
        return steps, bool(info["is_success"]), event, state0, info

    def _conclude(self, attempt: int, seed: int, steps: int, success: bool, event: str | None,
                  state0: np.ndarray, info: dict) -> str | None:
        """Save or drop the attempt just recorded; returns its event."""
        self.stats["attempts"] += 1
        keep = event not in ("rerecord", "discard") and (success or not self.cfg.success_only)
        if self.view is not None:
            self.view.update(self.stepper, info, {"episode": self.stats["kept"],
                                                  "state": "saving" if keep else "reset", "event": event})
        if keep:
            notes = _notes(self.cfg, self.env, self.source, seed, attempt, state0)
            self.writer.save_episode({**notes, "length": steps, "success": success})
            self.stats["kept"] += 1
            self.stats["successes"] += int(success)
            self.stats["frames"] += steps
        else:
            self.writer.discard_episode()
            self.stats["discarded"] += 1
        self.progress({"kind": "saved" if keep else "discarded", "episode": self.stats["kept"], "success": success})
        return event


def record(cfg: RecordConfig, progress: Callable[[dict], None] | None = None, view=None) -> dict:
    """Record `cfg.episodes` kept episodes into the dataset at cfg.root; returns the session summary.
    view(env): opens the operator's view on the env the recorder steps (returns a view or None); it is updated
    once per frame (a snapshot, never blocking) and closed at the end; with one a sim master runs in real time
    (1/fps wall s per frame) and `fps` is the achieved rate.
    SIGINT / SIGTERM drop the episode being recorded, publish the saved ones and return (interrupted=True).
    progress(event dict) is called once when start-up is done ('start'), per frame ('frame') and per episode
    outcome ('saved' / 'discarded')."""
    parts = _Parts(cfg, view)
    interrupted = False
    t_session = time.perf_counter()
    try:
        loop = _Loop(cfg, parts, progress)
        loop.progress({"kind": "start", "episodes": cfg.episodes})
        with _sigterm_as_interrupt():
            try:
                loop.run()
            except KeyboardInterrupt:
                interrupted = True
                parts.writer.discard_episode()
    finally:
        t_record = time.perf_counter() - t_session
        t_close = time.perf_counter()
        parts.close()
    return _summary(cfg, loop, interrupted, t_record, time.perf_counter() - t_close)


def _summary(cfg: RecordConfig, loop: _Loop, interrupted: bool, record_s: float, close_s: float) -> dict:
    stats, writer = loop.stats, loop.writer
    periods = np.array(stats["period_s"][1:] or [0.0])
    paced = cfg.master == "dynamixel" or loop.clock is not None  # the wall clock sets the frame rate
    return {
        "root": str(cfg.root),
        "task": cfg.task,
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
        "fps": float(1.0 / periods.mean()) if paced and periods.mean() > 0 else float(cfg.fps),
        "fps_target": cfg.fps,
        **_master_loop_stats(loop.source),
        "cameras": list(cfg.cameras),
        "master": cfg.master,
        "operator": cfg.operator,
        "interrupted": interrupted,
        "record_s": record_s,
        "final_flush_s": close_s,
        "loop_fps": float(1.0 / periods.mean()) if periods.mean() > 0 else 0.0,
        "period_jitter_ms": float(periods.std() * 1e3),
        "overhead_ms_per_frame": stats["overhead_s"] / max(len(stats["period_s"]), 1) * 1e3,
        "inter_episode_wait_s_max": max(stats["wait_s"][1:], default=0.0),
        "background_save_s_max": max(writer.save_seconds, default=0.0),
    }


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
