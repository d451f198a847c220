"""The operator's live view while teleoperating and recording (`cdpr teleop` / `cdpr record --view ...`).

A view (the View protocol) has `update(env, info, status, obs)`, called once per env step on the loop's thread: it
copies what it shows (the follower's qpos, the master's last core cycle: FK pose, tensions, clutch / wall / halted
flags, faults) into a snapshot and returns at once. Its own thread draws the latest snapshot at most `max_fps` (30)
times a second, so drawing never blocks the env step and never runs on the master loop.

- MujocoView (mujoco_view): one window drawn with MuJoCo's renderer: the follower scene (mouse: left drag rotates,
  right drag moves, scroll zooms), the follower's head camera inset, the master (both CDPRs from the core geometry
  and the FK pose, cables coloured by tension, blue f_min → red f_max, the virtual-wall ellipsoid), and a text
  overlay (episode, time, recording state, per hand clutch / wall / halted, faults, master loop rate, the key map).
  Keys typed with the window focused reach the keyboard inputs (a KeyFeed); closing the window is `stop`.
  `screenshot(path)` writes the window's last frame as a PNG.
- RerunView (rerun_view): the same as rerun streams (rerun-sdk, from lerobot's `viz` extra: `pip install
  'cdpr-gym[viz]'`): head camera, follower action, master pose / tensions / cables / flags per hand, the overlay
  text and events.
- NoView: nothing.

status (from the loop): episode (int), state ("teleop", "recording", "saving", "reset"), event (the last one).
"""

from __future__ import annotations

from cdpr_gym.errors import ValidationError
from cdpr_gym.view.base import VIEWS, NoView, View, default_view, describe, runner_of

__all__ = ["VIEWS", "View", "NoView", "default_view", "describe", "make_view"]


def make_view(kind: str, env, keys: tuple = (), rerun_save=None, screenshot=None, max_fps: float = 30.0) -> View:
    """The view `kind` (mujoco | rerun | none) of a teleop or follower env; keys: the key-map lines shown;
    screenshot: a PNG path written at close (mujoco); rerun_save: an .rrd path (rerun)."""
    if kind not in VIEWS:
        raise ValidationError(f"view: {kind!r} is not one of {', '.join(VIEWS)}")
    if kind == "none":
        return NoView()
    runner = runner_of(env)
    geometries = None if runner is None else (runner.controller.left.geometry, runner.controller.right.geometry)
    model = env.unwrapped.model
    if kind == "mujoco":
        from cdpr_gym.view.mujoco_view import MujocoView

        return MujocoView(model, geometries, keys, max_fps, screenshot_path=screenshot)
    from cdpr_gym.view.rerun_view import RerunView

    return RerunView(model, geometries, keys, max_fps, save=rerun_save)
