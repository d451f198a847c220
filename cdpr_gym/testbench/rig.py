"""The HIL rig: both hands' emulated Dynamixel buses (`Emulator` + `SimPlant`) on one SimMaster with a virtual
hand on each handle, so the real driver (`DynamixelMaster`: dynamixel-sdk + pyserial on the ptys) runs against
simulated hardware; `hil_rig` builds one from a driver YAML, `write_config` writes the driver YAML on its ptys
(`cdpr hw hil --write-config`, for `cdpr record --master dynamixel`).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import yaml

from cdpr_gym.config import SIDES, geometry_variant, load_yaml, shipped
from cdpr_gym.errors import ConfigError, ValidationError
from cdpr_gym.master.dynamixel.config import DynamixelConfig
from cdpr_gym.master.dynamixel.protocol import GIMBAL_MODEL, SPOOL_MODEL
from cdpr_gym.master.sim.device import SimMaster
from cdpr_gym.master.sim.hand import VirtualHand, hand_target_at
from cdpr_gym.teleop.targets import WaypointTrajectory
from cdpr_gym.testbench.emulator import Emulator, EmulatorConfig
from cdpr_gym.testbench.hil_physics import HilPhysics, SimPlant

__all__ = ["HilRig", "square_motion", "write_config", "hil_rig"]


class HilRig:
    """Both hands' emulated buses on one SimMaster (default: a fresh one) with an operator model on each handle.

    config: the driver config whose motor ids, directions, spool and gimbal values the buses use (default: the
    shipped one); sources: {side: hand target source} for the operators (default: hold the handle still);
    seed: the spool encoders' random power-on angles (within ±3 turns); time_scale: see HilPhysics.
    Attributes: `ports` {side: pty path}, `config` (the driver config on them), `geometry` {side: CdprGeometry},
    `time_scale`, `physics`, `plants`, `emulators`, `hands`. The measurement (`sim_time`, `evaluate`,
    `summary`) is RigProcess's too. close() stops the buses.
    """

    def __init__(self, sim: SimMaster | None = None, config: DynamixelConfig | None = None,
                 sources: dict | None = None, seed: int = 0, time_scale: float = 1.0):
        self.sim = sim if sim is not None else SimMaster()
        base = DynamixelConfig.load(config)
        rng = np.random.default_rng(seed)
        self.physics = HilPhysics(self.sim, time_scale)
        self.hands = {s: VirtualHand(self.sim, s, (sources or {}).get(s)) for s in SIDES}
        self.plants, self.emulators = {}, {}
        try:
            for side in SIDES:
                if side not in base.hands:
                    raise ConfigError(f"dynamixel.hands.{side}: missing (the rig serves both hands)")
                hand = base.hands[side]
                plant = SimPlant(self.physics, side, hand, rng.uniform(-3, 3, len(hand.spool_ids)) * 2 * np.pi)
                motors = {**dict.fromkeys(hand.spool_ids, SPOOL_MODEL), **{j.id: GIMBAL_MODEL for j in hand.joints}}
                emu = Emulator(EmulatorConfig(motors=motors), plant=plant)
                plant.bus = emu
                self.plants[side], self.emulators[side] = plant, emu
            self.ports = {s: e.start_thread() for s, e in self.emulators.items()}
        except Exception:
            self.close()
            raise
        self.config = base.with_ports(**self.ports)
        self.geometry = dict(self.sim.geometry)
        self.time_scale = self.physics.time_scale

    def sim_time(self) -> float:
        """The physics' time, s."""
        return self.sim.time

    def evaluate(self, trace: dict) -> dict:
        """A driver loop's CycleTrace arrays against the truth: unmatched (readings whose sample instant left the
        plants' memory) and per side: errors (N,) m (FK position vs the true handle position at the reading's
        sample instant, max over x, y, z), lag (N,) m (vs the true position when the cycle ended: adds the loop's
        latency), travel (farthest true distance from home, m)."""
        lag = self.physics.handle_at(trace["t"])
        out = {"unmatched": 0}
        for side in SIDES:
            plant, home = self.plants[side], self.sim.geometry[side].home_pose[:3]
            counts, pos = np.asarray(trace[side]["counts"], dtype=np.int64), np.asarray(trace[side]["pos"], float)
            with self.physics.lock:
                truths = [plant._truth.get(np.ascontiguousarray(c).tobytes()) for c in counts]
            found = np.array([t is not None for t in truths], dtype=bool)
            out["unmatched"] += int((~found).sum())
            true = np.array([t for t in truths if t is not None]).reshape(-1, 3)
            errors = np.abs(pos[found] - true).max(axis=1) if len(true) else np.zeros(0)
            travel = float(np.linalg.norm(true - home, axis=1).max()) if len(true) else 0.0
            lag_err = np.abs(pos - lag[side]).max(axis=1) if len(pos) else np.zeros(0)
            out[side] = {"errors": errors, "lag": lag_err[np.isfinite(lag_err)], "travel": travel}
        return out

    def summary(self) -> dict:
        """sim_s, real_time_factor, skipped_steps, and per side tilt_max_deg (the platform's largest true rotation
        since the release) and gimbal (the true joint angles (5,) rad now)."""
        with self.physics.lock:
            return {"sim_s": self.sim.time, "real_time_factor": self.physics.real_time_factor(),
                    "skipped_steps": self.physics.skipped_steps,
                    **{s: {"tilt_max_deg": float(np.degrees(self.physics.tilt_max[s])),
                           "gimbal": self.sim.true_gimbal(s)} for s in SIDES}}

    def close(self) -> None:
        """Stop both buses and close their ptys."""
        for emu in self.emulators.values():
            emu.stop()

    def __enter__(self) -> HilRig:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def square_motion(sim: SimMaster, side: str, amplitude: float = 0.03, speed: float = 0.1, repeats: int = 1,
                  t0: float = 0.0) -> WaypointTrajectory:
    """A scripted hand target: from where the handle is now around a square of half-side `amplitude` m (one corner
    raised by `amplitude`, the trigger pulled 0.4 rad at every other corner), `repeats` times at ≤ `speed` m/s,
    then back; it starts at sim time t0 s."""
    x0 = hand_target_at(sim, side)
    a = amplitude
    corners = [[a, a, 0], [-a, a, 0], [-a, -a, a], [a, -a, 0]]
    wp = [x0] + [x0 + np.r_[c, 0, 0, 0, 0.4 * (k % 2), 0] for _ in range(repeats) for k, c in enumerate(corners)]
    return WaypointTrajectory(np.array(wp + [x0]), max_speed=speed, t0=t0)


def write_config(config: DynamixelConfig, base_yaml: str | Path | None, path: str | Path) -> None:
    """Write the driver YAML `base_yaml` (default: the shipped one) with the hands' ports and geometries,
    latency_timer_ms, loop_rate_hz, loop_mode and loop_nice replaced by `config`'s."""
    data = load_yaml(shipped("dynamixel.yaml") if base_yaml is None else base_yaml)
    data["latency_timer_ms"] = config.latency_timer_ms
    data["loop_rate_hz"] = config.loop_rate_hz
    data["loop_mode"] = config.loop_mode
    data["loop_nice"] = config.loop_nice
    for side, hand in config.hands.items():
        data["hands"][side]["port"] = hand.port
        data["hands"][side]["geometry"] = hand.geometry
    Path(path).write_text(yaml.safe_dump(data, sort_keys=False))


def hil_rig(config: str | Path | None = None, motion: float = 0.0, time_scale: float = 1.0,
            latency_ms: float = 3.0, loop_rate: float | None = None, geometry: str | None = None,
            loop_nice: int | None = None) -> HilRig:
    """A HilRig on a fresh SimMaster for the driver YAML `config` (default: the shipped one) with its
    latency_timer_ms set to `latency_ms` (packet-timeout slack: the emulated buses answer from Python threads,
    late on a loaded CPU); motion > 0: the operators move both handles around a square of that half-side (m),
    repeatedly; time_scale: see HilPhysics; loop_rate: the master loop's Hz (default: the config's loop_rate_hz);
    geometry: a shipped geometry variant (e.g. crossed, or 'default' for cdpr_<side>.yaml) for the sim master and
    the driver's hands (default: the config's); loop_nice: the driver config's loop_nice for a loop process."""
    base = DynamixelConfig.load(config)
    if loop_rate is not None:
        if not loop_rate > 0:
            raise ValidationError(f"loop_rate: must be > 0 Hz, got {loop_rate}")
        base = dataclasses.replace(base, loop_rate_hz=float(loop_rate))
    if loop_nice is not None:
        base = dataclasses.replace(base, loop_nice=int(loop_nice))
    geometries = None
    if geometry is not None:
        paths = dict(zip(SIDES, geometry_variant(geometry), strict=True))
        base = dataclasses.replace(base, hands={s: dataclasses.replace(h, geometry=str(paths[s]))
                                                for s, h in base.hands.items()})
        geometries = tuple(base.hands[s].load_geometry() for s in SIDES)
    sim = SimMaster(geometries)
    sources = {s: square_motion(sim, s, motion, repeats=100) for s in SIDES} if motion > 0 else None
    return HilRig(sim, dataclasses.replace(base, latency_timer_ms=latency_ms), sources, time_scale=time_scale)
