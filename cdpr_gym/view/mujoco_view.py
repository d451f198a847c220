"""The operator's view as one MuJoCo window: the follower scene, the head camera inset, both CDPRs of the master
with their cables coloured by tension and the virtual wall, and the text overlay (see cdpr_gym.view).
"""

from __future__ import annotations

import dataclasses
import os
import threading
from pathlib import Path

import numpy as np

from cdpr_gym.errors import DeviceError
from cdpr_gym.inputs.keyboard import KeyFeed, add_key_feed, remove_key_feed
from cdpr_gym.view.base import Snapshot, ThreadedView, master_lines, tension_rgba

__all__ = ["MujocoView"]


_GLFW_CHARS = {32: " ", 256: "\x1b", 258: "\t"}  # space, Escape, Tab (glfw key codes)


class MujocoView(ThreadedView):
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

    def _warm(self) -> None:
        """Draw the model at its reference pose once: the GL (a software one above all) compiles its shaders here,
        before the first step, not on the operator's first frame."""
        d = self.data
        self._draw(Snapshot(frame=0, t=0.0, qpos=self.model.qpos0.copy(), mocap_pos=d.mocap_pos.copy(),
                            mocap_quat=d.mocap_quat.copy(), hands=None, follower_halted=np.zeros(2, bool),
                            rate_hz=0.0, status={}, active_hand=None, action=None, image=None))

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
            for a, b, rgba in zip(anchors, ends, tension_rgba(h.tensions, g.f_min, g.f_max), strict=True):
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
