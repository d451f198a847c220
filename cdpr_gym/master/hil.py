"""Hardware-in-the-loop: the emulated Dynamixel buses bound to the simulated master's MuJoCo physics.

Each hand's bus is an `Emulator` whose `SimPlant` takes the spool and gimbal motor angles from the SimMaster's
cables and gimbal joints and turns the goal currents into cable tensions and gimbal torques, so the real driver
(`DynamixelMaster`: dynamixel-sdk + pyserial on the pty) runs against simulated hardware. `HilRig` starts both
hands' buses on one SimMaster with an operator model on each handle and gives the driver config on their ptys.

The physics (`HilPhysics`, the SimMaster's 1 kHz step) follows the wall clock, optionally slowed by a time scale:
whichever bus serves next steps it up to now. On a loaded machine the driver loop's period and latency reach
several ms, which destabilises the light platform's rotation (see HilPhysics); a time scale < 1 lets the
physics see the loop that much faster, while the bus timing (timeouts, watchdogs) stays real.

The physics is held, the platforms at their calibration (home) pose as if the operator held them while the
motors power up, until every bus is commissioned (all motors torque on, then a goal-current sync write): the
driver counts cable length changes from its start-up, and without a calibration file the core takes l0 at home.

`cdpr hw hil` serves both buses (pty paths on stdout, optionally a driver YAML on them) for
`cdpr record --master dynamixel`, or with --bench measures the core loop over the driver against them.
"""

from __future__ import annotations

import collections
import dataclasses
import os
import threading
import time
from pathlib import Path

import numpy as np
import yaml

from cdpr_gym.config import SIDES, load_yaml, shipped
from cdpr_gym.errors import ConfigError, ValidationError
from cdpr_gym.master.agent import MasterAgent, make_controller
from cdpr_gym.master.device import HandCommand
from cdpr_gym.master.dynamixel import DynamixelConfig, DynamixelMaster, HandConfig
from cdpr_gym.master.emulator import Emulator, EmulatorConfig
from cdpr_gym.master.loop import MasterLoop
from cdpr_gym.master.operator import Operator, WaypointTrajectory, hand_target_at
from cdpr_gym.master.protocol import GIMBAL_MODEL, POSITION_MODES, PULSE_RAD, SPOOL_MODEL
from cdpr_gym.master.sim import SimMaster

__all__ = ["HilPhysics", "SimPlant", "HilRig", "hil_agent", "hil_rig", "hil_bench", "track", "square_motion",
           "write_config"]


class HilPhysics:
    """A SimMaster stepped to the wall clock under `lock`, shared by the hands' plants.

    time_scale: simulated s per wall-clock s (1 = real time). The core loop keeps the platform's rotation stable
    only with a short latency (reading → applied tensions): in the pure sim 3 ms period + 3 ms latency and 8 ms +
    1 ms are stable, 4 ms + 4 ms and 1 ms + 8 ms tip the platform over. Below real time the physics sees the
    driver's period and latency scaled by time_scale.
    max_steps: physics steps one call may run (bounds a bus's reply delay); time the CPU cannot keep up with is
    skipped and counted in `skipped_steps`. Held until every registered plant is `ready`.
    """

    def __init__(self, sim: SimMaster, time_scale: float = 1.0, max_steps: int = 5):
        if not time_scale > 0:
            raise ValidationError(f"time_scale: must be > 0, got {time_scale}")
        self.sim = sim
        self.time_scale = float(time_scale)
        self.max_steps = int(max_steps)
        self.lock = threading.RLock()
        self.plants: list[SimPlant] = []
        self.steps = 0  # physics steps run since the release
        self.skipped_steps = 0
        self.started_at: float | None = None  # perf_counter s at the release

    @property
    def running(self) -> bool:
        """Whether the physics has been released."""
        return self.started_at is not None

    def advance(self) -> None:
        """Step the physics up to the wall clock (the caller holds `lock`)."""
        if self.started_at is None:
            if not self.plants or not all(p.ready for p in self.plants):
                return
            self.started_at = time.perf_counter()
        elapsed = (time.perf_counter() - self.started_at) * self.time_scale
        due = int(elapsed / self.sim.timestep) - self.steps - self.skipped_steps
        if due > self.max_steps:
            self.skipped_steps += due - self.max_steps
            due = self.max_steps
        if due > 0:
            self.sim.step(due)
            self.steps += due

    def real_time_factor(self) -> float:
        """Simulated time per wall-clock time since the release (time_scale when the CPU keeps up)."""
        if self.started_at is None:
            return 0.0
        return self.steps * self.sim.timestep / max(time.perf_counter() - self.started_at, 1e-9)


class SimPlant:
    """One hand's bus (an emulator Plant) on the shared HilPhysics, motors in ascending id order (the emulator's).

    Spool i: motor angle θ_i = θ0_i + d_i·(l_i − l_ref_i)/r rad (multi-turn; l_ref the cable lengths at
    construction, θ0 the encoder's power-on reading, whole pulses), velocity d_i·(dl_i/dt)/r rad/s (dl/dt one
    step old); in current mode with torque on the winch pulls with T_i = max(0, −d_i·I_i)·kt/r N (I_i the goal
    current A; MuJoCo saturates it at geometry.f_max), else 0. Present current = goal current (ideal current loop).
    Gimbal joint j: motor angle sign_j·(q_j + offset_j) rad; current mode applies the joint current sign_j·I_j A;
    position modes a current-based PD with the sim's GimbalSpec gains, bounded by the current bound; else 0.
    `bus` (the Emulator, set after it exists) lets the plant see sync writes for `ready`.
    """

    def __init__(self, physics: HilPhysics, side: str, hand: HandConfig, theta0: np.ndarray | None = None):
        sim = physics.sim
        g = sim.geometry[side]
        if len(hand.spool_ids) != g.m:
            raise ConfigError(f"dynamixel.hands.{side}.spools.ids: {len(hand.spool_ids)} spools, the simulated "
                              f"master has {g.m} cables")
        self.physics, self.sim, self.side = physics, sim, side
        self._to_bus = np.argsort(hand.ids)  # bus order[k] = hand order[_to_bus[k]]
        self._to_hand = np.argsort(self._to_bus)
        self.n = g.m
        self.directions = np.array(hand.directions, dtype=float)
        self.signs = np.array([j.sign for j in hand.joints], dtype=float)
        self.offsets = np.array([j.offset for j in hand.joints])
        self.radius, self.kt = hand.spool_radius, hand.torque_constant
        self.theta0 = np.zeros(g.m) if theta0 is None else np.rint(np.asarray(theta0, float) / PULSE_RAD) * PULSE_RAD
        self.l_ref = sim.true_lengths(side)
        self.pulses_ref = np.rint(self.theta0 / PULSE_RAD)
        self.bus: Emulator | None = None
        self.ready = False  # commissioned: all motors torque on, then a sync write
        self._mark: int | None = None
        self._truth: collections.OrderedDict = collections.OrderedDict()
        physics.plants.append(self)

    def step(self, dt, goal_current, mode, goal_position, torque_on):
        gc, mode = np.asarray(goal_current, float)[self._to_hand], np.asarray(mode)[self._to_hand]
        gp, on = np.asarray(goal_position, float)[self._to_hand], np.asarray(torque_on, bool)[self._to_hand]
        n, sim, h = self.n, self.sim, self.sim.hand(self.side)
        spool_on = on[:n] & (mode[:n] == 0)
        tensions = np.where(spool_on, np.maximum(0.0, -self.directions * gc[:n]), 0.0) * self.kt / self.radius
        with self.physics.lock:
            self._check_ready(bool(on.all()))
            q, qd = sim.data.qpos[h.gimbal_qpos], sim.data.qvel[h.gimbal_dof]
            spec = sim.gimbal_spec
            goal_q = self.signs * gp[n:] - self.offsets
            pd = (spec.kp * (goal_q - q) - spec.kv * qd) / spec.torque_constant
            joint_i = np.where(np.isin(mode[n:], POSITION_MODES), np.clip(pd, -gc[n:], gc[n:]),
                               np.where(mode[n:] == 0, self.signs * gc[n:], 0.0))
            joint_i = np.where(on[n:], joint_i, 0.0)
            sim.data.ctrl[h.winches] = tensions
            sim.data.ctrl[h.motors] = joint_i
            self.physics.advance()
            dl = sim.data.ten_length[h.tendons] - self.l_ref
            theta = self.theta0 + self.directions * dl / self.radius
            velocity = np.concatenate([self.directions * sim.data.ten_velocity[h.tendons] / self.radius,
                                       self.signs * sim.data.qvel[h.gimbal_dof]])
            position = np.concatenate([theta, self.signs * (sim.data.qpos[h.gimbal_qpos] + self.offsets)])
            if self.physics.running:
                self._record(theta)
        current = np.concatenate([np.where(spool_on, gc[:n], 0.0), self.signs * joint_i])
        return position[self._to_bus], velocity[self._to_bus], current[self._to_bus]

    def _check_ready(self, all_on: bool) -> None:
        if self.ready or self.bus is None:
            return
        writes = self.bus.stats["sync_writes"]
        if not all_on:
            self._mark = None
        elif self._mark is None:
            self._mark = writes
        elif writes > self._mark:
            self.ready = True

    def _record(self, theta: np.ndarray) -> None:
        """Remember the true handle position for the spool counts (since θ0) the bus reports now."""
        counts = (self.directions * (np.rint(theta / PULSE_RAD) - self.pulses_ref)).astype(np.int64)
        key = counts.tobytes()
        self._truth[key] = self.sim.handle_pose(self.side)[0]
        self._truth.move_to_end(key)
        if len(self._truth) > 4096:
            self._truth.popitem(last=False)

    def truth(self, spool_counts: np.ndarray) -> np.ndarray | None:
        """The true handle position (3,) m at the latest physics step whose spool counts since θ0 were
        `spool_counts` (a HandReading's, when the driver started at θ0), or None if not among the recent ones."""
        with self.physics.lock:
            return self._truth.get(np.asarray(spool_counts, dtype=np.int64).tobytes())


class HilRig:
    """Both hands' emulated buses on one SimMaster (default: a fresh one) with an operator model on each handle.

    config: the driver config whose motor ids, directions, spool and gimbal values the buses use (default: the
    shipped one); sources: {side: hand target source} for the operators (default: hold the handle still);
    seed: the spool encoders' random power-on angles (within ±3 turns); time_scale: see HilPhysics.
    Attributes: `ports` {side: pty path}, `config` (the driver config on them), `physics`, `plants`, `emulators`,
    `operators`. close() stops the buses.
    """

    def __init__(self, sim: SimMaster | None = None, config: DynamixelConfig | None = None,
                 sources: dict | None = None, seed: int = 0, time_scale: float = 1.0):
        self.sim = sim if sim is not None else SimMaster()
        base = config if config is not None else DynamixelConfig.default()
        rng = np.random.default_rng(seed)
        self.physics = HilPhysics(self.sim, time_scale)
        self.operators = {s: Operator(self.sim, s, (sources or {}).get(s)) for s in SIDES}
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

    def close(self) -> None:
        """Stop both buses and close their ptys."""
        for emu in self.emulators.values():
            emu.stop()

    def __enter__(self) -> HilRig:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def hil_agent(rig: HilRig, follower_home: np.ndarray | None = None, **agent_kwargs) -> MasterAgent:
    """A MasterAgent whose core loop reads the rig through the real driver (DynamixelMaster on its ptys);
    follower_home (16,) defaults to zeros; agent_kwargs go to MasterAgent. Close its `.master` when done."""
    home = np.zeros(16) if follower_home is None else follower_home
    controller = make_controller((rig.sim.geometry["left"], rig.sim.geometry["right"]), home)
    return MasterAgent(DynamixelMaster(rig.config), controller, **agent_kwargs)


class _Tracking:
    """One core cycle over the driver (read → DualController.cycle → write) with its measurement against the
    rig's truth; `track` runs it in the caller's thread, `hil_bench` on the master loop's."""

    def __init__(self, rig: HilRig, master: DynamixelMaster, controller) -> None:
        self.rig, self.master, self.controller = rig, master, controller
        self.errors, self.lag = {s: [] for s in SIDES}, {s: [] for s in SIDES}
        self.travel = dict.fromkeys(SIDES, 0.0)
        self.tilt = dict.fromkeys(SIDES, 0.0)
        self.cycles = self.unmatched = 0

    def cycle(self, t: float | None = None) -> None:
        rig, sim = self.rig, self.rig.sim
        readings = self.master.read()
        out = self.controller.cycle(readings)
        self.master.write(HandCommand(out.left.tensions), HandCommand(out.right.tensions))
        self.cycles += 1
        for side, reading, hand_out in zip(SIDES, readings, (out.left, out.right), strict=True):
            truth = rig.plants[side].truth(reading.spool_counts)
            with rig.physics.lock:
                self.lag[side].append(np.abs(hand_out.pose[:3] - sim.handle_pose(side)[0]).max())
                self.tilt[side] = max(self.tilt[side], sim.tilt(side))
            if truth is None:
                self.unmatched += 1
                continue
            self.errors[side].append(np.abs(hand_out.pose[:3] - truth).max())
            self.travel[side] = max(self.travel[side], float(np.linalg.norm(truth - sim.geometry[side].home_pose[:3])))

    def result(self, wall: float) -> dict:
        """The measurement over `wall` s (see track)."""
        rig = self.rig
        readings = self.master.read()
        with rig.physics.lock:
            gimbal = {s: rig.sim.true_gimbal(s) for s in SIDES}
        result = {"cycles": self.cycles, "wall_s": wall, "rate_hz": self.cycles / wall, "sim_s": rig.sim.time,
                  "real_time_factor": rig.physics.real_time_factor(), "unmatched": self.unmatched}
        for side, reading in zip(SIDES, readings, strict=True):
            e = np.array(self.errors[side] or [np.inf])
            result[side] = {"rate_hz": self.cycles / wall, "error_max_m": float(e.max()),
                            "error_p99_m": float(np.percentile(e, 99)),
                            "lag_error_max_m": float(max(self.lag[side], default=np.inf)),
                            "tilt_max_deg": float(np.degrees(self.tilt[side])), "travel_m": self.travel[side],
                            "last": reading, "gimbal": gimbal[side]}
        return result


def track(rig: HilRig, master: DynamixelMaster, controller, until: float, timeout: float = 60.0) -> dict:
    """Run the core loop (controller: a DualController) over the driver until the sim time reaches `until` s (or
    `timeout` wall s) and measure it: cycles, wall_s, rate_hz (cycles per wall s), sim_s, real_time_factor,
    unmatched (readings whose sample instant left the plants' memory) and per side: rate_hz, error_max_m,
    error_p99_m (FK position vs the true handle position at the reading's sample instant), lag_error_max_m (vs the
    true position once the cycle is done: adds the loop's latency), tilt_max_deg (the platform's largest true
    rotation), travel_m (farthest true distance from home), last (the last HandReading), gimbal (true joint angles
    at the end)."""
    tracking = _Tracking(rig, master, controller)
    t0 = time.perf_counter()
    while rig.sim.time < until and time.perf_counter() - t0 < timeout:
        tracking.cycle()
    return tracking.result(time.perf_counter() - t0)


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
    """Write the driver YAML `base_yaml` (default: the shipped one) with the hands' ports, latency_timer_ms and
    loop_rate_hz replaced by `config`'s."""
    data = load_yaml(shipped("dynamixel.yaml") if base_yaml is None else base_yaml)
    data["latency_timer_ms"] = config.latency_timer_ms
    data["loop_rate_hz"] = config.loop_rate_hz
    for side, hand in config.hands.items():
        data["hands"][side]["port"] = hand.port
    Path(path).write_text(yaml.safe_dump(data, sort_keys=False))


def hil_rig(config: str | Path | None = None, motion: float = 0.0, time_scale: float = 1.0,
            latency_ms: float = 3.0, loop_rate: float | None = None) -> HilRig:
    """A HilRig on a fresh SimMaster for the driver YAML `config` (default: the shipped one) with its
    latency_timer_ms set to `latency_ms` (packet-timeout slack: the emulated buses answer from Python threads,
    late on a loaded CPU); motion > 0: the operators move both handles around a square of that half-side (m),
    repeatedly; time_scale: see HilPhysics; loop_rate: the master loop's Hz (default: the config's loop_rate_hz)."""
    base = DynamixelConfig.from_yaml(config) if config is not None else DynamixelConfig.default()
    if loop_rate is not None:
        if not loop_rate > 0:
            raise ValidationError(f"loop_rate: must be > 0 Hz, got {loop_rate}")
        base = dataclasses.replace(base, loop_rate_hz=float(loop_rate))
    sim = SimMaster()
    sources = {s: square_motion(sim, s, motion, repeats=100) for s in SIDES} if motion > 0 else None
    return HilRig(sim, dataclasses.replace(base, latency_timer_ms=latency_ms), sources, time_scale=time_scale)


def hil_bench(rig: HilRig, seconds: float, timeout: float | None = None) -> dict:
    """The core loop over the real driver on the master loop's thread (cdpr_gym.master.loop, at the config's
    loop_rate_hz) against the rig for `seconds` of simulated time (or `timeout` wall s, default 3 × seconds /
    time_scale + 10): `track`'s measurement (JSON-safe: without the last readings and gimbal angles) with the rig's
    time_scale, the loop's deadline statistics (`loop`), its fault if it stopped on one, and the load average."""
    if not seconds > 0:
        raise ValidationError(f"seconds: simulated seconds must be > 0, got {seconds}")
    timeout = 3 * seconds / rig.physics.time_scale + 10 if timeout is None else timeout
    master = DynamixelMaster(rig.config)
    try:
        controller = make_controller((rig.sim.geometry["left"], rig.sim.geometry["right"]), np.zeros(16))
        tracking = _Tracking(rig, master, controller)
        loop = MasterLoop(tracking.cycle, master, master.loop_period, master.loop_max_misses)
        until = rig.sim.time + seconds
        t0 = time.perf_counter()
        loop.start()
        try:
            while rig.sim.time < until and time.perf_counter() - t0 < timeout and loop.running:
                time.sleep(0.01)
        finally:
            loop.stop()
        wall = time.perf_counter() - t0
        result = tracking.result(wall)
    finally:
        master.close()
    for side in SIDES:
        del result[side]["last"], result[side]["gimbal"]
    return {"time_scale": rig.physics.time_scale, **result, "loop": loop.stats(),
            "fault": None if loop.fault is None else str(loop.fault), "load_avg": list(os.getloadavg())}
