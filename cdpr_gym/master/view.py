"""The operator's live view while teleoperating and recording (`cdpr teleop` / `cdpr record --view ...`).

A view has `update(env, info, status)`, called once per env step on the loop's thread: it copies what it shows
(the follower's qpos, the master's last core cycle: FK pose, tensions, clutch / wall / halted flags, faults) into a
snapshot and returns at once. Its own thread draws the latest snapshot at most `max_fps` (30) times a second, so
drawing never blocks the env step and never runs on the master loop (a real master's loop is its own thread).

- MujocoView: one window drawn with MuJoCo's renderer: the follower scene (mouse: left drag rotates, right drag
  moves, scroll zooms), the follower's head camera inset, the master (both CDPRs from the core geometry and the
  FK pose, cables coloured by tension, blue f_min → red f_max, the virtual-wall ellipsoid), and a text overlay
  (episode, time, recording state, per hand clutch / wall / halted, faults, master loop rate, the key map).
  Keys typed with the window focused reach the keyboard inputs (a KeyFeed); closing the window is `stop`.
  `screenshot(path)` writes the window's last frame as a PNG.
- RerunView: the same as rerun streams (rerun-sdk, from lerobot's `viz` extra: `pip install 'cdpr-gym[viz]'`): head
  camera, follower action, master pose / tensions / cables / flags per hand, the overlay text and events.
- NoView: nothing.

status (from the loop): episode (int), state ("teleop", "recording", "saving", "reset"), event (the last one).
"""

from __future__ import annotations

import dataclasses
import math
import os
import threading
import time
from pathlib import Path

import numpy as np

from cdpr_gym.config import SIDES
from cdpr_gym.core.kinematics import rotation_xyz
from cdpr_gym.errors import DeviceError, ValidationError
from cdpr_gym.master.inputs import KeyFeed, add_key_feed, remove_key_feed
from cdpr_gym.timing import RealTime  # the operator's clock lives with StepClock; re-exported for the commands

__all__ = ["VIEWS", "KEY_MAP", "MujocoView", "NoView", "RealTime", "RerunView", "default_view", "make_view",
           "overlay_lines"]

VIEWS = ("mujoco", "rerun", "none")
#: the operator's key map (jog keys move the active hand; Tab / 1 / 2 choose it)
KEY_MAP = (
    ("w / s, a / d, e / c", "hand x, y, z (1 cm)"),
    ("u / j, i / k, o / l", "hand roll, pitch, yaw"),
    ("t / g, y / h", "trigger, rotation"),
    ("Tab, 1, 2", "jog the other / left / right hand"),
    ("space", "clutch (both hands)"),
)
RECORD_KEYS = (("n / r / x", "keep / re-record / discard"), ("q, Esc", "stop"))
TELEOP_KEYS = (("q, Esc", "stop"),)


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


def _attr(env, name: str):
    """`name` of env or of the first wrapper under it that has one (gymnasium wrappers do not forward it)."""
    while env is not None:
        if name in vars(env):
            return vars(env)[name]
        env = vars(env).get("env")
    return None


def _hand_states(agent) -> tuple[HandState, HandState] | None:
    out = getattr(agent, "output", None)
    if out is None:
        return None
    readings = getattr(agent, "readings", None)
    hands = []
    for k, o in enumerate((out.left, out.right)):
        clutch = not o.engaged if readings is None else bool(readings[k].buttons.get("clutch", False))
        hands.append(HandState(o.pose.copy(), o.tensions.copy(), clutch, bool(o.engaged), bool(o.inside),
                               bool(o.halted), bool(o.fk_converged), bool(o.tension_feasible)))
    return tuple(hands)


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


class _ThreadedView:
    """update() on the loop's thread takes a snapshot; a daemon thread draws the latest at most max_fps a
    second (subclasses: _open(), _draw(snapshot), _close(), all on that thread)."""

    kind = "?"

    def __init__(self, model, geometries, keys: tuple = (), max_fps: float = 30.0) -> None:
        self.model, self.geometries, self.keys = model, geometries, tuple(keys)
        self.period = 1.0 / min(float(max_fps), 30.0)
        self.last_overlay: list[tuple[str, str]] = []
        self.frames_drawn, self.draw_s = 0, 0.0  # frames drawn, wall s spent drawing them
        self._latest: Snapshot | None = None
        self._frame = 0
        self._rate = (None, 0, 0.0)  # (wall s, cycles, Hz) of the last rate sample
        self._cycles = 0
        self._stop = threading.Event()
        self._ready = threading.Event()
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, name=f"cdpr-view-{self.kind}", daemon=True)
        self._thread.start()
        self._ready.wait(30.0)
        if self._error is not None:
            raise DeviceError(f"view {self.kind}: cannot open ({self._error}); use --view none") from self._error

    # ------------------------------------------------------------ the loop's side
    def _loop_rate(self, agent) -> float:
        """Core cycles per wall s over the last ≥ 0.5 s (a real loop's count; the sim's lockstep cycles)."""
        loop = getattr(agent, "loop", None)
        if loop is None:
            self._cycles += math.ceil(agent.substeps / agent.control_every)
        cycles = self._cycles if loop is None else loop.cycles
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
        agent = _attr(env, "agent")
        info = info or {}
        pixels = (obs or {}).get("pixels") if isinstance(obs, dict) else None
        hand_keys = _attr(env, "hand_keys")
        self._frame += 1
        self._latest = Snapshot(
            frame=self._frame, t=float(d.time), qpos=d.qpos.copy(), mocap_pos=d.mocap_pos.copy(),
            mocap_quat=d.mocap_quat.copy(), hands=_hand_states(agent) if agent is not None else None,
            follower_halted=np.asarray(info.get("follower_halted", (False, False)), dtype=bool),
            rate_hz=self._loop_rate(agent) if agent is not None else 0.0, status=dict(status or {}),
            active_hand=getattr(hand_keys, "active", None),
            action=None if "action" not in info else np.asarray(info["action"]).copy(),
            image=None if not pixels or "head" not in pixels else pixels["head"].copy())

    # ------------------------------------------------------------ the view's thread
    def _run(self) -> None:
        try:  # the view's thread (and the GL threads it starts) yield the CPU to the loop: nice 19 on Linux
            os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), 19)
        except (AttributeError, OSError):
            pass
        try:
            self._open()
        except BaseException as exc:  # reported by __init__ on the caller's thread
            self._error = exc
            self._ready.set()
            return
        self._ready.set()
        drawn = None
        try:
            while not self._stop.is_set():
                t0 = time.perf_counter()
                snap = self._latest
                if snap is not None and snap is not drawn:
                    self.last_overlay = overlay_lines(snap, self.keys)
                    self._draw(snap)
                    self.frames_drawn += 1
                    self.draw_s += time.perf_counter() - t0
                    drawn = snap
                self._idle()
                busy = time.perf_counter() - t0  # a slow (software) renderer draws at most 1/3 of the time
                time.sleep(max(self.period - busy, 2.0 * busy, 0.001))
        finally:
            self._close()

    def _idle(self) -> None:
        """Between frames (window events)."""

    def close(self) -> None:
        """Draw the last snapshot (a MujocoView with `screenshot_path` writes it as a PNG there), stop the thread
        and close the window / stream."""
        path = getattr(self, "screenshot_path", None)
        if path is not None and self._thread.is_alive():
            self.screenshot(path)
        if self._thread.is_alive():
            time.sleep(2 * self.period)  # let the last snapshot be drawn
            self._stop.set()
            self._thread.join(10.0)


def _tension_rgba(t: np.ndarray, f_min: float, f_max: float) -> np.ndarray:
    x = np.clip((np.asarray(t) - f_min) / max(f_max - f_min, 1e-9), 0.0, 1.0)
    return np.stack([x, 0.25 * np.ones_like(x), 1.0 - x, np.ones_like(x)], axis=-1).astype(np.float32)


def master_lines(geometry, pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Cable segments of one hand: anchors A_i (m, 3) and attachments q_t + R·B_i (m, 3), world m."""
    R = rotation_xyz(pose[3:6])
    return geometry.anchors, pose[:3] + geometry.attachments @ R.T


_GLFW_CHARS = {32: " ", 256: "\x1b", 258: "\t"}  # space, Escape, Tab (glfw key codes)


class MujocoView(_ThreadedView):
    """The MuJoCo window (see the module docstring): model: the follower's MjModel; geometries: the master's
    (left, right) CdprGeometry or None; size: window (W, H) px; screenshot_path: a PNG of the last frame written
    at close()."""

    kind = "mujoco"

    def __init__(self, model, geometries=None, keys: tuple = (), max_fps: float = 30.0,
                 size: tuple[int, int] = (1024, 576), screenshot_path=None) -> None:
        self.size, self.screenshot_path = size, screenshot_path
        self.feed = KeyFeed()
        self._shot: tuple[str, threading.Event, int] | None = None
        super().__init__(model, geometries, keys, max_fps)
        add_key_feed(self.feed)

    def _open(self) -> None:
        import glfw
        import mujoco

        self._mj = mujoco
        os.environ.setdefault("LP_NUM_THREADS", "1")  # a software GL (Mesa llvmpipe) rasterises on one core
        if not glfw.init():
            raise RuntimeError("glfw cannot initialise (no display?)")
        self._glfw = glfw
        self.window = glfw.create_window(*self.size, "cdpr — operator view", None, None)
        if not self.window:
            glfw.terminate()
            raise RuntimeError("glfw cannot create a window")
        glfw.make_context_current(self.window)
        glfw.swap_interval(0)
        m = self.model
        self.data = mujoco.MjData(m)
        self.ctx = mujoco.MjrContext(m, mujoco.mjtFontScale.mjFONTSCALE_100)
        self.scene = mujoco.MjvScene(m, maxgeom=4000)
        self.master_scene = mujoco.MjvScene(m, maxgeom=200)
        for scn in (self.scene, self.master_scene):  # the costliest passes, not needed to operate
            scn.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = scn.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
        self.opt, self.pert = mujoco.MjvOption(), mujoco.MjvPerturb()
        self.cam = mujoco.MjvCamera()
        self.cam.lookat[:], self.cam.distance, self.cam.azimuth, self.cam.elevation = (0.15, 0.0, 0.05), 1.5, 180, -35
        self.head = mujoco.MjvCamera()
        self.head.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self.head.fixedcamid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, "head")
        self.mcam = mujoco.MjvCamera()
        self.mcam.lookat[:], self.mcam.distance, self.mcam.azimuth, self.mcam.elevation = (0, 0, 0.4), 2.3, 90, -25
        self._mouse = {"button": None, "x": 0.0, "y": 0.0}
        glfw.set_key_callback(self.window, self._on_key)
        glfw.set_mouse_button_callback(self.window, self._on_button)
        glfw.set_cursor_pos_callback(self.window, self._on_move)
        glfw.set_scroll_callback(self.window, self._on_scroll)

    # window events (on the view's thread, from glfw.poll_events)
    def _on_key(self, window, key, scancode, action, mods) -> None:
        if action == self._glfw.RELEASE:
            return
        ch = _GLFW_CHARS.get(key) or (chr(key).lower() if 33 <= key < 127 else None)
        if ch is not None:
            self.feed.put(ch)

    def _on_button(self, window, button, action, mods) -> None:
        self._mouse["button"] = button if action == self._glfw.PRESS else None

    def _on_move(self, window, x, y) -> None:
        m, mj = self._mouse, self._mj
        dx, dy, m["x"], m["y"] = x - m["x"], y - m["y"], x, y
        if m["button"] is None:
            return
        action = mj.mjtMouse.mjMOUSE_ROTATE_V if m["button"] == 0 else mj.mjtMouse.mjMOUSE_MOVE_V
        h = self.size[1]
        mj.mjv_moveCamera(self.model, action, dx / h, dy / h, self.scene, self.cam)

    def _on_scroll(self, window, dx, dy) -> None:
        self._mj.mjv_moveCamera(self.model, self._mj.mjtMouse.mjMOUSE_ZOOM, 0, -0.05 * dy, self.scene, self.cam)

    def _idle(self) -> None:
        self._glfw.poll_events()
        if self._glfw.window_should_close(self.window):
            self.feed.put("\x1b")  # closing the window = stop
            self._glfw.set_window_should_close(self.window, False)

    def _add(self, scn, kind, size, pos, rgba, mat=None):
        if scn.ngeom >= scn.maxgeom:
            return None
        g = scn.geoms[scn.ngeom]
        mat = np.eye(3).ravel() if mat is None else mat
        self._mj.mjv_initGeom(g, kind, np.asarray(size, float), np.asarray(pos, float), mat,
                              np.asarray(rgba, np.float32))
        scn.ngeom += 1
        return g

    def _draw_master(self, s: Snapshot) -> None:
        mj, scn = self._mj, self.master_scene
        scn.ngeom = 0
        if self.geometries is None or s.hands is None:
            return
        G = mj.mjtGeom
        for g, h in zip(self.geometries, s.hands, strict=True):
            anchors, ends = master_lines(g, h.pose)
            for a, b, rgba in zip(anchors, ends, _tension_rgba(h.tensions, g.f_min, g.f_max), strict=True):
                geom = self._add(scn, G.mjGEOM_CAPSULE, (0, 0, 0), (0, 0, 0), rgba)
                if geom is not None:
                    mj.mjv_connector(geom, G.mjGEOM_CAPSULE, 0.004, a, b)
                self._add(scn, G.mjGEOM_SPHERE, (0.012, 0, 0), a, (0.6, 0.6, 0.6, 1))
            colour = (0.9, 0.8, 0.1, 1) if h.clutch else (0.2, 0.8, 0.2, 1) if h.inside else (0.9, 0.1, 0.1, 1)
            self._add(scn, G.mjGEOM_SPHERE, (0.03, 0, 0), h.pose[:3], colour)
            self._add(scn, G.mjGEOM_ELLIPSOID, g.fixture_radii, g.home_pose[:3], (0.3, 0.8, 0.3, 0.15))

    def _draw(self, s: Snapshot) -> None:
        mj, glfw = self._mj, self._glfw
        m, d = self.model, self.data
        d.qpos[:], d.mocap_pos[:], d.mocap_quat[:] = s.qpos, s.mocap_pos, s.mocap_quat
        mj.mj_kinematics(m, d)
        mj.mj_comPos(m, d)
        mj.mj_camlight(m, d)
        w, h = glfw.get_framebuffer_size(self.window)
        side_w = w * 3 // 8
        main = mj.MjrRect(0, 0, w - side_w, h)
        head = mj.MjrRect(w - side_w, 0, side_w, h // 2)
        master = mj.MjrRect(w - side_w, h // 2, side_w, h - h // 2)
        cat = mj.mjtCatBit.mjCAT_ALL
        mj.mjv_updateScene(m, d, self.opt, self.pert, self.cam, cat, self.scene)
        mj.mjr_render(main, self.scene, self.ctx)
        if s.image is not None:  # the env's own head image: no second render
            mj.mjr_drawPixels(np.ascontiguousarray(s.image[::-1]).ravel(),
                              None, mj.MjrRect(head.left, head.bottom, s.image.shape[1], s.image.shape[0]),
                              self.ctx)
        elif self.head.fixedcamid >= 0:
            mj.mjv_updateScene(m, d, self.opt, self.pert, self.head, cat, self.scene)
            mj.mjr_render(head, self.scene, self.ctx)
        mj.mjv_updateScene(m, d, self.opt, self.pert, self.mcam, mj.mjtCatBit.mjCAT_DECOR, self.master_scene)
        self._draw_master(s)
        mj.mjr_render(master, self.master_scene, self.ctx)
        font, grid = mj.mjtFont.mjFONT_NORMAL, mj.mjtGridPos
        lines = self.last_overlay
        status = lines[: len(lines) - len(self.keys)]
        mj.mjr_overlay(font, grid.mjGRID_TOPLEFT, main, "\n".join(a for a, _ in status),
                       "\n".join(b for _, b in status), self.ctx)
        mj.mjr_overlay(font, grid.mjGRID_BOTTOMLEFT, main, "\n".join(a for a, _ in self.keys),
                       "\n".join(b for _, b in self.keys), self.ctx)
        mj.mjr_overlay(font, grid.mjGRID_TOPLEFT, head, "head camera", None, self.ctx)
        mj.mjr_overlay(font, grid.mjGRID_TOPLEFT, master, "master (cables: blue f_min .. red f_max)", None,
                       self.ctx)
        shot = self._shot
        if shot is not None and s.frame >= shot[2]:  # a frame of the latest snapshot at the request
            rgb = np.zeros((h, w, 3), dtype=np.uint8)
            mj.mjr_readPixels(rgb, None, mj.MjrRect(0, 0, w, h), self.ctx)
            from PIL import Image

            Image.fromarray(rgb[::-1]).save(shot[0])
            self._shot = None
            shot[1].set()
        glfw.swap_buffers(self.window)

    def screenshot(self, path) -> None:
        """Write the operator's view (the window's next frame, after the last update) as a PNG at path."""
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        if not self._thread.is_alive():
            raise DeviceError("view mujoco: the window is closed; no screenshot")
        done = threading.Event()
        self._latest = dataclasses.replace(self._latest) if self._latest is not None else None  # redraw
        self._shot = (str(path), done, self._frame)
        if not done.wait(30.0):
            raise DeviceError(f"view mujoco: no frame drawn for the screenshot {path}")

    def _close(self) -> None:
        remove_key_feed(self.feed)
        self.ctx.free()
        self._glfw.destroy_window(self.window)
        self._glfw.terminate()


class RerunView(_ThreadedView):
    """The view as rerun streams (see the module docstring); save: write an .rrd file there instead of spawning
    (or connecting to) a rerun viewer. The head camera is the env's image, or rendered here at most 10 Hz."""

    kind = "rerun"

    def __init__(self, model, geometries=None, keys: tuple = (), max_fps: float = 30.0, save=None) -> None:
        self.save = save
        super().__init__(model, geometries, keys, max_fps)

    def _open(self) -> None:
        try:
            import rerun as rr
        except ImportError:
            raise RuntimeError("rerun-sdk is not installed (pip install 'cdpr-gym[viz]')") from None
        import mujoco

        self._rr, self._mj = rr, mujoco
        rr.init("cdpr_gym", spawn=False)
        if self.save:
            rr.save(str(self.save))
        else:
            rr.spawn()
        self.data = mujoco.MjData(self.model)
        self._renderer = None
        self._last_image = -1.0
        self._last_status = None

    def _head(self, s: Snapshot):
        if s.image is not None:
            return s.image
        if time.perf_counter() - self._last_image < 0.1:
            return None
        self._last_image = time.perf_counter()
        mj, m, d = self._mj, self.model, self.data
        if self._renderer is None:
            self._renderer = mj.Renderer(m, 240, 320)
        d.qpos[:], d.mocap_pos[:], d.mocap_quat[:] = s.qpos, s.mocap_pos, s.mocap_quat
        mj.mj_kinematics(m, d)
        mj.mj_camlight(m, d)
        self._renderer.update_scene(d, camera="head")
        return self._renderer.render()

    def _draw(self, s: Snapshot) -> None:
        rr = self._rr
        rr.set_time("frame", sequence=s.frame)
        rr.set_time("sim_time", duration=s.t)
        image = self._head(s)
        if image is not None:
            rr.log("cameras/head", rr.Image(image))
        if s.action is not None:
            for k, side in enumerate(SIDES):
                rr.log(f"follower/action/{side}", rr.Scalars(s.action[8 * k : 8 * k + 8]))
        if s.hands is not None and self.geometries is not None:
            for side, g, h in zip(SIDES, self.geometries, s.hands, strict=True):
                anchors, ends = master_lines(g, h.pose)
                rr.log(f"master/{side}/cables", rr.LineStrips3D(np.stack([anchors, ends], axis=1),
                                                                colors=_tension_rgba(h.tensions, g.f_min, g.f_max)))
                rr.log(f"master/{side}/pose", rr.Scalars(h.pose))
                rr.log(f"master/{side}/tensions", rr.BarChart(h.tensions))
                rr.log(f"master/{side}/flags", rr.Scalars([h.clutch, h.inside, h.halted]))
            rr.log("master/loop_rate_hz", rr.Scalars(s.rate_hz))
        rr.log("overlay", rr.TextDocument("\n".join(f"{a}: {b}" for a, b in self.last_overlay)))
        key = (s.status.get("episode"), s.status.get("state"), s.status.get("event"))
        if key != self._last_status:
            rr.log("events", rr.TextLog(f"episode {key[0]}: {key[1]}" + (f" ({key[2]})" if key[2] else "")))
            self._last_status = key

    def screenshot(self, path) -> None:
        raise ValidationError("screenshot: --view rerun streams to rerun; use --view mujoco for a PNG")

    def _close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
        self._rr.disconnect()


def make_view(kind: str, env, keys: tuple = (), rerun_save=None, screenshot=None, max_fps: float = 30.0):
    """The view `kind` (mujoco | rerun | none) of a teleop or follower env; keys: the key-map lines shown;
    screenshot: a PNG path written at close (mujoco); rerun_save: an .rrd path (rerun)."""
    if kind not in VIEWS:
        raise ValidationError(f"view: {kind!r} is not one of {', '.join(VIEWS)}")
    if kind == "none":
        return NoView()
    agent = _attr(env, "agent")
    geometries = None if agent is None else (agent.controller.left.geometry, agent.controller.right.geometry)
    model = env.unwrapped.model
    if kind == "mujoco":
        return MujocoView(model, geometries, keys, max_fps, screenshot_path=screenshot)
    return RerunView(model, geometries, keys, max_fps, save=rerun_save)
