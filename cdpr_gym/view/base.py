"""What every view shares: the View protocol, the per-step snapshot, the overlay text, the drawing thread, and the
cable segments and tension colours the views draw."""

from __future__ import annotations

import dataclasses
import os
import threading
import time
from typing import Protocol

import numpy as np

from cdpr_gym.config import SIDES
from cdpr_gym.core.kinematics import rotation_xyz
from cdpr_gym.errors import DeviceError, ValidationError

__all__ = ["VIEWS", "View", "NoView", "ThreadedView", "Snapshot", "HandState", "default_view", "describe",
           "overlay_lines", "runner_of", "master_lines", "tension_rgba"]


VIEWS = ("mujoco", "rerun", "none")


def default_view() -> str:
    """mujoco when a display is present (DISPLAY / WAYLAND_DISPLAY set), none otherwise."""
    return "mujoco" if os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY") else "none"


def describe(kind: str, asked: bool) -> str:
    """The one line a command prints about its view."""
    where = os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    why = "asked" if asked else (f"default: display {where}" if where else "default: no display")
    return f"view: {kind} ({why}; --view mujoco|rerun|none)"


@dataclasses.dataclass
class HandState:
    """One hand in a snapshot: FK pose (6,) m/rad, tensions (m,) N, clutch pressed, engaged, inside the virtual
    wall, halted, FK converged, tensions feasible."""

    pose: np.ndarray
    tensions: np.ndarray
    clutch: bool
    engaged: bool
    inside: bool
    halted: bool
    fk_ok: bool
    tension_ok: bool


@dataclasses.dataclass
class Snapshot:
    """What a view shows of one env step. t: follower sim time s since reset; qpos, mocap: follower state;
    hands: (left, right) HandState or None without a master; follower_halted (2,); rate_hz: master loop rate
    (core cycles per wall s); action (16,); image: head camera (H, W, 3) if the env rendered it."""

    frame: int
    t: float
    qpos: np.ndarray
    mocap_pos: np.ndarray
    mocap_quat: np.ndarray
    hands: tuple[HandState, HandState] | None
    follower_halted: np.ndarray
    rate_hz: float
    status: dict
    active_hand: str | None
    action: np.ndarray | None
    image: np.ndarray | None


def _flags(h: HandState, follower_halted: bool) -> str:
    return ", ".join(("clutch pressed" if h.clutch else "engaged", "inside wall" if h.inside else "OUTSIDE wall",
                       "HALTED" if h.halted or follower_halted else "following"))


def overlay_lines(s: Snapshot, keys: tuple = ()) -> list[tuple[str, str]]:
    """The overlay text as (label, value) lines: status, per hand flags, faults, loop rate, then the key map."""
    st = s.status
    lines = [(f"episode {st.get('episode', 0)}", f"t {s.t:6.2f} s   {st.get('state', 'teleop').upper()}")]
    if st.get("event"):
        lines.append(("last event", st["event"]))
    if s.hands is not None:
        faults = []
        for side, h, fh in zip(SIDES, s.hands, s.follower_halted, strict=True):
            lines.append((side + (" (jog)" if side == s.active_hand else ""), _flags(h, bool(fh))))
            faults += [f"FK {side}"] * (not h.fk_ok) + [f"tension {side}"] * (not h.tension_ok)
        lines.append(("faults", ", ".join(faults) or "none"))
        lines.append(("master loop", f"{s.rate_hz:5.0f} Hz"))
    return lines + list(keys)


def wrapper_attr(env, name: str):
    """`name` of env or of a wrapper under it (gymnasium's get_wrapper_attr), None where none has it."""
    try:
        return env.get_wrapper_attr(name)
    except AttributeError:
        return None


def runner_of(env):
    """The MasterRunner of a teleop env (cdpr_gym.teleop.env.Teleop, wrapped or not), None for a follower env."""
    return wrapper_attr(env, "runner")


def _hand_states(runner) -> tuple[HandState, HandState] | None:
    out = getattr(runner, "output", None)
    if out is None:
        return None
    readings = getattr(runner, "readings", None)
    hands = []
    for k, o in enumerate((out.left, out.right)):
        clutch = not o.engaged if readings is None else bool(readings[k].buttons.get("clutch", False))
        hands.append(HandState(o.pose.copy(), o.tensions.copy(), clutch, bool(o.engaged), bool(o.inside),
                               bool(o.halted), bool(o.fk_converged), bool(o.tension_feasible)))
    return tuple(hands)


class View(Protocol):
    """The operator's view: update() once per env step (never blocks), screenshot(path) a PNG of the last frame,
    close(); `kind` its name, `last_overlay` the overlay lines it drew last."""

    kind: str

    def update(self, env, info: dict | None = None, status: dict | None = None, obs=None) -> None: ...

    def screenshot(self, path) -> None: ...

    def close(self) -> None: ...


class NoView:
    """No view: update and close do nothing."""

    kind = "none"
    last_overlay: list = []

    def update(self, env, info: dict | None = None, status: dict | None = None, obs=None) -> None:
        pass

    def screenshot(self, path) -> None:
        raise ValidationError("screenshot: --view none shows nothing to capture; use --view mujoco")

    def close(self) -> None:
        pass


class ThreadedView:
    """update() on the loop's thread takes a snapshot; a daemon thread draws the latest at most max_fps a
    second (subclasses: _open(), _warm(), _draw(snapshot), _close(), all on that thread).

    The thread keeps the process's priority (a niced thread on a busy machine drew no frame at all) and yields by
    its CPU time instead: after a frame that cost c s of its own CPU it sleeps at least 2c, so it takes at most a
    third of a core from the loop whatever the load, and a frame late because the machine is busy does not make
    it wait longer. _warm() draws once before the first step (a software GL compiles its shaders on the first
    frame), so the first snapshot is on screen soon after the first step. `first_frame_s`: wall s from the first
    update() to its frame drawn; `max_gap_s`: the longest wall s between two drawn frames after it."""

    kind = "?"

    def __init__(self, model, geometries, keys: tuple = (), max_fps: float = 30.0) -> None:
        self.model, self.geometries, self.keys = model, geometries, tuple(keys)
        self.period = 1.0 / min(float(max_fps), 30.0)
        self.last_overlay: list[tuple[str, str]] = []
        self.frames_drawn, self.draw_s, self.draw_cpu_s = 0, 0.0, 0.0  # frames drawn, wall / own CPU s drawing them
        self.first_frame_s: float | None = None
        self.max_gap_s = 0.0
        self._first_update: float | None = None
        self._drawn: Snapshot | None = None  # the last snapshot drawn
        self._latest: Snapshot | None = None
        self._frame = 0
        self._rate = (None, 0, 0.0)  # (wall s, cycles, Hz) of the last rate sample
        self._stop = threading.Event()
        self._ready = threading.Event()
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, name=f"cdpr-view-{self.kind}", daemon=True)
        self._thread.start()
        self._ready.wait(30.0)
        if self._error is not None:
            raise DeviceError(f"view {self.kind}: cannot open ({self._error}); use --view none") from self._error

    # ------------------------------------------------------------ the loop's side
    def _loop_rate(self, runner) -> float:
        """Core cycles per wall s over the last ≥ 0.5 s (a real loop's count; the sim's lockstep cycles)."""
        cycles = runner.cycles
        now, (t0, c0, hz) = time.perf_counter(), self._rate
        if t0 is None:
            self._rate = (now, cycles, hz)
        elif now - t0 >= 0.5:
            self._rate = (now, cycles, (cycles - c0) / (now - t0))
        return self._rate[2]

    def update(self, env, info: dict | None = None, status: dict | None = None, obs=None) -> None:
        """Take this step's snapshot (env: the teleop env or a follower env; info: its step info; status: see the
        module docstring; obs: its observation, for the head image). Never blocks."""
        follower = env.unwrapped
        d = follower.data
        runner = runner_of(env)
        info = info or {}
        pixels = (obs or {}).get("pixels") if isinstance(obs, dict) else None
        hand_keys = wrapper_attr(env, "hand_keys")
        if self._first_update is None:
            self._first_update = time.perf_counter()
        self._frame += 1
        self._latest = Snapshot(
            frame=self._frame, t=float(d.time), qpos=d.qpos.copy(), mocap_pos=d.mocap_pos.copy(),
            mocap_quat=d.mocap_quat.copy(), hands=_hand_states(runner) if runner is not None else None,
            follower_halted=np.asarray(info.get("follower_halted", (False, False)), dtype=bool),
            rate_hz=self._loop_rate(runner) if runner is not None else 0.0, status=dict(status or {}),
            active_hand=getattr(hand_keys, "active", None),
            action=None if "action" not in info else np.asarray(info["action"]).copy(),
            image=None if not pixels or "head" not in pixels else pixels["head"].copy())

    # ------------------------------------------------------------ the view's thread
    def _run(self) -> None:
        try:
            self._open()
            self._warm()
        except BaseException as exc:  # reported by __init__ on the caller's thread
            self._error = exc
            self._ready.set()
            return
        self._ready.set()
        drawn, last = None, None
        try:
            while not self._stop.is_set():
                t0, c0 = time.perf_counter(), time.thread_time()
                snap = self._latest
                if snap is not None and snap is not drawn:
                    self.last_overlay = overlay_lines(snap, self.keys)
                    self._draw(snap)
                    now = time.perf_counter()
                    self.frames_drawn += 1
                    self.draw_s += now - t0
                    self.draw_cpu_s += time.thread_time() - c0
                    if last is None:
                        self.first_frame_s = now - (self._first_update or t0)
                    else:
                        self.max_gap_s = max(self.max_gap_s, now - last)
                    drawn, last = snap, now
                    self._drawn = snap
                self._idle()
                busy, cpu = time.perf_counter() - t0, time.thread_time() - c0  # at most 1/3 of a core
                time.sleep(max(self.period - busy, 2.0 * cpu, 0.001))
        finally:
            self._close()

    def _idle(self) -> None:
        """Between frames (window events)."""

    def _warm(self) -> None:
        """Once, after _open(), before the first step: draw what a first frame needs compiled."""

    def close(self) -> None:
        """Draw the last snapshot (a MujocoView with `screenshot_path` writes it as a PNG there), stop the thread
        and close the window / stream."""
        path = getattr(self, "screenshot_path", None)
        if path is not None and self._thread.is_alive():
            self.screenshot(path)
        t_end = time.monotonic() + 10.0  # let the last snapshot be drawn (a busy machine draws late, not never)
        while self._thread.is_alive() and self._drawn is not self._latest and time.monotonic() < t_end:
            time.sleep(0.01)
        if self._thread.is_alive():
            self._stop.set()
            self._thread.join(10.0)


def tension_rgba(t: np.ndarray, f_min: float, f_max: float) -> np.ndarray:
    """RGBA (…, 4) float32 per tension N: blue at f_min to red at f_max."""
    x = np.clip((np.asarray(t) - f_min) / max(f_max - f_min, 1e-9), 0.0, 1.0)
    return np.stack([x, 0.25 * np.ones_like(x), 1.0 - x, np.ones_like(x)], axis=-1).astype(np.float32)


def master_lines(geometry, pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Cable segments of one hand: anchors A_i (m, 3) and attachments q_t + R·B_i (m, 3), world m."""
    R = rotation_xyz(pose[3:6])
    return geometry.anchors, pose[:3] + geometry.attachments @ R.T
