"""Hardware-in-the-loop: the emulated Dynamixel buses bound to the simulated master's MuJoCo physics.

Each hand's bus is an `Emulator` whose `SimPlant` takes the spool and gimbal motor angles from the SimMaster's
cables and gimbal joints and turns the goal currents into cable tensions and gimbal torques, so the real driver
(`DynamixelMaster`: dynamixel-sdk + pyserial on the pty) runs against simulated hardware. `HilRig` starts both
hands' buses on one SimMaster with an operator model on each handle and gives the driver config on their ptys.

The physics (`HilPhysics`, the SimMaster's 1 kHz step) follows the wall clock, optionally slowed by a time scale:
whichever bus serves next steps it up to now. On a loaded machine the driver loop's period and latency reach
several ms, which the default layout rides out but which destabilises the crossed layout's actively held rotation
(see HilPhysics); a time scale < 1 lets the physics see the loop that much faster, while the bus timing
(timeouts, watchdogs) stays real.

The physics is held, the platforms at their calibration (home) pose as if the operator held them while the
motors power up, until every bus is commissioned (all motors torque on, then a goal-current sync write): the
driver counts cable length changes from its start-up, and without a calibration file the core takes l0 at home.

`cdpr hw hil` serves both buses (pty paths on stdout, optionally a driver YAML on them) for
`cdpr record --master dynamixel`, or with --bench measures the core loop over the driver against them.
"""

from __future__ import annotations

import collections
import dataclasses
import math
import os
import threading
import time
from pathlib import Path

import numpy as np
import yaml

from cdpr_gym.config import SIDES, geometry_variant, load_yaml, shipped
from cdpr_gym.errors import ConfigError, DeviceError, ValidationError
from cdpr_gym.master.agent import MasterAgent, make_controller
from cdpr_gym.master.device import HandCommand
from cdpr_gym.master.dynamixel import DynamixelConfig, DynamixelMaster, DynamixelOpener, HandConfig
from cdpr_gym.master.emulator import Emulator, EmulatorConfig
from cdpr_gym.master.loop import CycleTrace
from cdpr_gym.master.operator import Operator, WaypointTrajectory, hand_target_at
from cdpr_gym.master.protocol import GIMBAL_MODEL, POSITION_MODES, PULSE_RAD, SPOOL_MODEL
from cdpr_gym.master.sim import SimMaster

__all__ = ["HilPhysics", "SimPlant", "HilRig", "RigProcess", "hil_agent", "hil_rig", "hil_bench", "track",
           "square_motion", "write_config"]


_POSITION_MODES = np.array(POSITION_MODES)


class HilPhysics:
    """A SimMaster stepped to the wall clock under `lock`, shared by the hands' plants.

    time_scale: simulated s per wall-clock s (1 = real time). Below real time the physics sees the driver's
    period and latency scaled by time_scale. The default layout (alternating, nominal mode, no orientation hold)
    holds its orientation passively, so the loop's latency cannot tip it (pick_place through the master stays
    upright at a 100 Hz loop with up to 100 ms reading → applied tensions); the crossed layout
    (cdpr_<side>_crossed.yaml: measured mode with the orientation hold) needs ~1 ms (at 500 Hz: upright at 1 ms,
    2/3 at 2 ms, tips at 5 ms), so on a loaded machine run it with a time scale < 1.
    max_steps: physics steps one call may run (bounds a bus's reply delay); time the CPU cannot keep up with is
    skipped and counted in `skipped_steps`. Held until every registered plant is `ready`.
    After each advance it keeps the platforms' largest tilt (`tilt_max`, rad per side) and, for the last `history`
    advances, (perf_counter s, both handle positions) for `handle_at`.
    """

    def __init__(self, sim: SimMaster, time_scale: float = 1.0, max_steps: int = 5, history: int = 1 << 18):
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
        self.tilt_max = dict.fromkeys(SIDES, 0.0)
        self._history: collections.deque = collections.deque(maxlen=history)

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
            sim = self.sim
            sim.step(due)
            self.steps += due
            for side in SIDES:
                self.tilt_max[side] = max(self.tilt_max[side], sim.tilt(side))
            self._history.append((time.perf_counter(), sim.handle_pose("left")[0], sim.handle_pose("right")[0]))

    def handle_at(self, t: np.ndarray) -> dict[str, np.ndarray]:
        """Per side the true handle positions (N, 3) m after the last advance at or before each perf_counter
        time t (N,) (NaN where the history does not reach back)."""
        with self.lock:
            hist = list(self._history)
        t = np.asarray(t, dtype=float)
        if not hist:
            return {s: np.full((len(t), 3), np.nan) for s in SIDES}
        times = np.array([h[0] for h in hist])
        k = np.searchsorted(times, t, side="right") - 1
        out = {}
        for j, side in enumerate(SIDES):
            pos = np.array([h[1 + j] for h in hist])
            out[side] = np.where((k >= 0)[:, None], pos[np.maximum(k, 0)], np.nan)
        return out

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
    `bus` (the Emulator, set after it exists) lets the plant see sync writes for `ready`. memory: distinct spool
    counts whose true handle position `truth` remembers.
    """

    def __init__(self, physics: HilPhysics, side: str, hand: HandConfig, theta0: np.ndarray | None = None,
                 memory: int = 1 << 18):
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
        self.memory = int(memory)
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
            position_mode = (mode[n:, None] == _POSITION_MODES).any(axis=1)  # np.isin is ~20x slower here
            joint_i = np.where(position_mode, np.clip(pd, -gc[n:], gc[n:]),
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
        if len(self._truth) > self.memory:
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
    Attributes: `ports` {side: pty path}, `config` (the driver config on them), `geometry` {side: CdprGeometry},
    `time_scale`, `physics`, `plants`, `emulators`, `operators`. The measurement (`sim_time`, `evaluate`,
    `summary`) is RigProcess's too. close() stops the buses.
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


class RigProcess:
    """`hil_rig(**rig_kwargs)` served by a process of its own (multiprocessing, forkserver), so the emulated buses
    and the MuJoCo physics share no GIL with the driver and the core loop of the caller, as the real master's
    buses and motors do not. Its attributes and measurement are HilRig's: `ports`, `config`, `geometry`,
    `time_scale`, `sim_time()`, `evaluate(trace)`, `summary()`; `proc` is the process (kill it to pull both
    buses). nice: added to its niceness (negative: the emulated hardware keeps its share of a loaded CPU, as real
    motors have their own processors; needs CAP_SYS_NICE, else ignored). close() stops it."""

    def __init__(self, start_timeout: float = 120.0, nice: int = 0, **rig_kwargs):
        import multiprocessing as mp

        ctx = mp.get_context("forkserver")
        self._conn, child = ctx.Pipe()
        self.proc = ctx.Process(target=_serve_rig, args=(child, rig_kwargs, nice), name="hil-rig", daemon=True)
        self.proc.start()
        child.close()
        try:
            status, value = self._recv(start_timeout)
            if status == "error":
                raise value
        except BaseException:
            self.close()
            raise
        self.ports, self.config, self.geometry, self.time_scale = (
            value["ports"], value["config"], value["geometry"], value["time_scale"])

    def _recv(self, timeout: float):
        from cdpr_gym.master.loop_process import _restore

        if not self._conn.poll(timeout):
            raise DeviceError(f"HIL rig process: no answer within {timeout:.0f} s")
        try:
            status, value = self._conn.recv()
        except EOFError:
            raise DeviceError(f"HIL rig process exited (code {self.proc.exitcode})") from None
        return status, _restore(value) if status == "error" else value

    def _call(self, kind: str, *args, timeout: float = 60.0):
        self._conn.send((kind, *args))
        status, value = self._recv(timeout)
        if status == "error":
            raise value
        return value

    def sim_time(self) -> float:
        return self._call("sim_time")

    def evaluate(self, trace: dict) -> dict:
        return self._call("evaluate", trace, timeout=300.0)

    def summary(self) -> dict:
        return self._call("summary")

    def close(self) -> None:
        """Stop the buses and end the process."""
        from cdpr_gym.master.loop_process import end_process

        if self.proc.is_alive():
            try:
                self._conn.send(("stop",))
            except (OSError, ValueError):
                pass
        end_process(self.proc)
        self._conn.close()

    def __enter__(self) -> RigProcess:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _serve_rig(conn, rig_kwargs: dict, nice: int = 0) -> None:
    """The rig process: build the rig, answer the measurement calls until stop (or the caller is gone)."""
    import signal

    from cdpr_gym.master.loop_process import _portable, renice

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the caller ends the rig
    renice(nice)
    try:
        rig = hil_rig(**rig_kwargs)
    except BaseException as exc:
        conn.send(("error", _portable(exc)))
        return
    try:
        conn.send(("ready", {"ports": rig.ports, "config": rig.config, "geometry": rig.geometry,
                             "time_scale": rig.time_scale}))
        calls = {"sim_time": rig.sim_time, "evaluate": rig.evaluate, "summary": rig.summary}
        while True:
            try:
                kind, *args = conn.recv()
            except (EOFError, OSError):
                break
            if kind == "stop":
                break
            try:
                conn.send(("ok", calls[kind](*args)))
            except Exception as exc:
                conn.send(("error", _portable(exc)))
    finally:
        rig.close()


def hil_agent(rig: HilRig, follower_home: np.ndarray | None = None, **agent_kwargs) -> MasterAgent:
    """A MasterAgent whose core loop reads the rig through the real driver (DynamixelMaster on its ptys; with
    loop="process" a DynamixelOpener: the driver opens in the loop process); follower_home (16,) defaults to
    zeros; agent_kwargs go to MasterAgent. close() it when done."""
    home = np.zeros(16) if follower_home is None else follower_home
    controller = make_controller((rig.geometry["left"], rig.geometry["right"]), home)
    opener = DynamixelOpener(rig.config)
    return MasterAgent(opener if agent_kwargs.get("loop") == "process" else opener(), controller, **agent_kwargs)


def _measurement(rig, trace: dict, wall: float) -> dict:
    """track's / hil_bench's figures from a CycleTrace's arrays over `wall` s."""
    ev, sm = rig.evaluate(trace), rig.summary()
    cycles = len(trace["t"])
    result = {"cycles": cycles, "wall_s": wall, "rate_hz": cycles / wall, "sim_s": sm["sim_s"],
              "real_time_factor": sm["real_time_factor"], "skipped_steps": sm["skipped_steps"],
              "unmatched": ev["unmatched"]}
    for side in SIDES:
        e, lag = ev[side]["errors"], ev[side]["lag"]
        result[side] = {"rate_hz": cycles / wall,
                        "error_max_m": float(e.max()) if len(e) else math.inf,
                        "error_p99_m": float(np.percentile(e, 99)) if len(e) else math.inf,
                        "lag_error_max_m": float(lag.max()) if len(lag) else math.inf,
                        "tilt_max_deg": sm[side]["tilt_max_deg"], "travel_m": ev[side]["travel"],
                        "gimbal": sm[side]["gimbal"]}
    return result


def track(rig: HilRig, master: DynamixelMaster, controller, until: float, timeout: float = 60.0) -> dict:
    """Run the core loop (controller: a DualController) over the driver in the caller's thread until the sim time
    reaches `until` s (or `timeout` wall s) and measure it: cycles, wall_s, rate_hz (cycles per wall s), sim_s,
    real_time_factor, skipped_steps, unmatched (readings whose sample instant left the plants' memory) and per
    side: rate_hz, error_max_m, error_p99_m (FK position vs the true handle position at the reading's sample
    instant), lag_error_max_m (vs the true position once the cycle is done: adds the loop's latency),
    tilt_max_deg (the platform's largest true rotation), travel_m (farthest true distance from home), last (the
    last HandReading), gimbal (true joint angles at the end)."""
    trace = CycleTrace()
    t0 = time.perf_counter()
    while rig.sim_time() < until and time.perf_counter() - t0 < timeout:
        readings = master.read()
        out = controller.cycle(readings)
        master.write(HandCommand(out.left.tensions), HandCommand(out.right.tensions))
        trace.add(time.perf_counter(), readings, out)
    result = _measurement(rig, trace.arrays(), time.perf_counter() - t0)
    for side, reading in zip(SIDES, master.read(), strict=True):
        result[side]["last"] = reading
    return result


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
    base = DynamixelConfig.from_yaml(config) if config is not None else DynamixelConfig.default()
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


def hil_bench(rig: HilRig | RigProcess, seconds: float, timeout: float | None = None, loop: str = "thread",
              tension_mode: str | None = None) -> dict:
    """The master loop (MasterAgent's, on a thread of this process or in a loop process: `loop`) over the real
    driver at the config's loop_rate_hz against the rig (a HilRig in this process, or a RigProcess) for
    `seconds` of simulated time (or `timeout` wall s, default 3 × seconds / time_scale + 10); tension_mode: the
    core's (default: the geometry's; 'nominal': the passive mode, no orientation hold). `track`'s measurement
    (JSON-safe: without the gimbal angles) with the rig's time_scale, where the rig and the loop ran, the loop's
    deadline statistics (`loop`), its fault if it stopped on one, and the load average (os.getloadavg) before and
    after."""
    if not seconds > 0:
        raise ValidationError(f"seconds: simulated seconds must be > 0, got {seconds}")
    load_before = list(os.getloadavg())
    timeout = 3 * seconds / rig.time_scale + 10 if timeout is None else timeout
    controller = make_controller((rig.geometry["left"], rig.geometry["right"]), np.zeros(16),
                                 tension_mode=tension_mode)
    tension_mode = controller.left.tension_mode
    opener = DynamixelOpener(rig.config)
    agent = MasterAgent(opener if loop == "process" else opener(), controller, loop=loop, trace=True)
    fault = None
    try:
        until = rig.sim_time() + seconds
        t0 = time.perf_counter()
        agent.loop.start()
        while rig.sim_time() < until and time.perf_counter() - t0 < timeout and agent.loop.running:
            time.sleep(0.01)
        wall = time.perf_counter() - t0
        try:
            agent.loop.check()
        except Exception as exc:  # the loop's fault is the measurement
            fault = exc
    finally:
        agent.close()
    result = _measurement(rig, agent.trace.arrays(), wall)
    for side in SIDES:
        del result[side]["gimbal"]
    return {"time_scale": rig.time_scale, "rig": "process" if isinstance(rig, RigProcess) else "inline",
            "loop_mode": loop, "tension_mode": tension_mode, **result, "loop": agent.loop.stats(),
            "fault": None if fault is None else str(fault), "load_avg": list(os.getloadavg()),
            "load_avg_before": load_before}
