"""The operator's view on a busy machine, `cdpr bench view`: `cdpr teleop` with the MuJoCo view beside CPU hogs.

Runs `cdpr teleop --view mujoco` and `--view none` (the anchor for the step rate) as child processes for `seconds`
each, beside `hogs` CPU-bound processes started here at the caller's niceness, on the caller's display or on a
fresh Xvfb. Cases: the first frame's delay after the first env step and the longest gap between frames after it
(vs a 1 s target), the frames drawn per wall second, and the env steps per wall second with the view vs without
it (ratio > 1 = better than the anchor; a ratio near 1 on the step rate: the view does not slow the step).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from cdpr_gym.errors import ValidationError

__all__ = ["run"]

TARGET_FIRST_FRAME_S = 1.0
TARGET_MAX_GAP_S = 1.0


def _teleop(view: str, seconds: float, env: dict, out: Path) -> dict:
    path = out / f"teleop_{view}.json"
    cmd = [sys.executable, "-m", "cdpr_gym.cli", "teleop", "--view", view, "--seconds", str(seconds),
           "--json", str(path)]
    done = subprocess.run(cmd, stdin=subprocess.DEVNULL, capture_output=True, text=True, env=env,
                          timeout=120 + 4 * seconds)
    if done.returncode != 0:
        raise ValidationError(f"bench view: cdpr teleop --view {view} failed: {done.stderr.strip()[-300:]}")
    return json.loads(path.read_text())


def run(seconds: float = 8.0, hogs: int = 2, repeats: int = 1) -> dict:
    """The cases (see the module docstring) and each run's summary; `repeats` runs of each view."""
    env = {**os.environ, "MUJOCO_GL": "egl", "HF_HUB_OFFLINE": "1"}
    env.pop("WAYLAND_DISPLAY", None)
    xvfb = None
    if not env.get("DISPLAY"):
        binary = shutil.which("Xvfb")
        if binary is None:
            raise ValidationError("bench view: no DISPLAY and no Xvfb binary (apt-get install xvfb)")
        r, w = os.pipe()
        xvfb = subprocess.Popen([binary, "-displayfd", str(w), "-screen", "0", "1280x800x24", "-nolisten", "tcp"],
                                pass_fds=(w,), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        os.close(w)
        with os.fdopen(r) as f:
            env["DISPLAY"] = ":" + f.readline().strip()
    burners = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(hogs)]
    try:
        with tempfile.TemporaryDirectory() as tmp:
            runs = [(_teleop("mujoco", seconds, env, Path(tmp)), _teleop("none", seconds, env, Path(tmp)))
                    for _ in range(repeats)]
    finally:
        for p in burners + ([xvfb] if xvfb is not None else []):
            p.terminate()
            p.wait(10)
    cases = []
    where = f"({hogs} CPU hogs)"
    for k, (view, none) in enumerate(runs):
        tag = f"{where}" if repeats == 1 else f"{where} #{k + 1}"
        # no frame at all counts as the whole run; one frame only: its gap is the rest of the run
        first = view["view_first_frame_s"] if view["view_first_frame_s"] is not None else float(seconds)
        gap = view["view_max_gap_s"] if view["view_frames"] > 1 else float(seconds)
        load = view["load_average"][0]
        cases += [
            {"case": f"view first frame after the first step {tag}", "ours": first, "anchor": TARGET_FIRST_FRAME_S,
             "unit": "s", "ratio": TARGET_FIRST_FRAME_S / first if first else None, "load_average": load},
            {"case": f"view longest gap between frames {tag}", "ours": gap, "anchor": TARGET_MAX_GAP_S, "unit": "s",
             "ratio": TARGET_MAX_GAP_S / gap if gap else None, "load_average": load},
            {"case": f"view frames per wall s {tag}", "ours": view["view_fps"], "anchor": None, "unit": "fps",
             "ratio": None, "load_average": load},
            {"case": f"env steps/s with the view vs without {tag}", "ours": view["fps"], "anchor": none["fps"],
             "unit": "steps/s", "ratio": view["fps"] / none["fps"] if none["fps"] else None, "load_average": load},
        ]
    return {"cases": cases, "runs": [{"mujoco": v, "none": n} for v, n in runs]}
