"""Hardware-in-the-loop physics: the simulated master's MuJoCo physics stepped to the wall clock (`HilPhysics`)
and, per hand, the emulated bus's motor plant bound to its cables and gimbal joints (`SimPlant`).

The physics follows the wall clock, optionally slowed by a time scale: whichever bus serves next steps it up to
now. On a loaded machine the driver loop's period and latency reach several ms, which the default layout rides
out but which destabilises the crossed layout's actively held rotation (see HilPhysics); a time scale < 1 lets
the physics see the loop that much faster, while the bus timing (timeouts, watchdogs) stays real. The physics is
held, the platforms at their calibration (home) pose as if the operator held them while the motors power up,
until every bus is commissioned (all motors torque on, then a goal-current sync write): the driver counts cable
length changes from its start-up, and without a calibration file the core takes l0 at home.
"""

from __future__ import annotations

import collections
import threading
import time

import numpy as np

from cdpr_gym.config import SIDES
from cdpr_gym.errors import ConfigError, ValidationError
from cdpr_gym.master.dynamixel.config import HandConfig
from cdpr_gym.master.dynamixel.protocol import POSITION_MODES, PULSE_RAD
from cdpr_gym.master.sim.device import SimMaster
from cdpr_gym.testbench.emulator import Emulator

__all__ = ["HilPhysics", "SimPlant"]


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
