"""The operator's view as rerun streams (rerun-sdk, `pip install 'cdpr-gym[viz]'`; see cdpr_gym.view).
"""

from __future__ import annotations

import time

import numpy as np

from cdpr_gym.config import SIDES
from cdpr_gym.errors import ValidationError
from cdpr_gym.view.base import Snapshot, ThreadedView, master_lines, tension_rgba

__all__ = ["RerunView"]


class RerunView(ThreadedView):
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
                                                                colors=tension_rgba(h.tensions, g.f_min, g.f_max)))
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
