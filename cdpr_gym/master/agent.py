"""The dual master as the action source of a follower env.

Between two env steps the MasterAgent runs the master loop: for the simulated master, `env_dt / timestep`
physics substeps at 1 kHz with the shared core loop (DualController: FK → clutch/mapping → fixture →
tensions) every `control_every` substeps, in exact lockstep; for a device that is not a SimulatedDevice (the
real master), the same loop runs on its own thread at a fixed period (cdpr_gym.master.loop.MasterLoop) and act()
takes the latest action at the env's rate, raising the loop's fault (safe state applied) if it stopped. It
yields the 16-D follower action (left 8 ‖ right 8), optionally through a master→follower link delay (fixed +
uniform jitter, s), and feeds follower events back to the master for haptics.
"""

from __future__ import annotations

import collections
import contextlib
import time

import numpy as np

from cdpr_gym.core.controller import FROM_GEOMETRY, DualController, DualOutput, HandController
from cdpr_gym.core.geometry import CdprGeometry
from cdpr_gym.core.mapping import HandMapping
from cdpr_gym.master.device import HandCommand, MasterDevice, SimulatedDevice
from cdpr_gym.master.loop import MasterLoop

__all__ = ["MasterAgent", "make_controller", "R_MASTER_TO_FOLLOWER"]

#: Master → follower frame rotation: the operator faces the master's +y; master −x (left) → follower +y (left),
#: master +y (away from the operator) → follower +x (forward), z up in both.
R_MASTER_TO_FOLLOWER = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])


def make_controller(
    geometries: tuple[CdprGeometry, CdprGeometry],
    follower_home: np.ndarray,
    scale: float = 1.0,
    frame: np.ndarray | None = None,
    l0: tuple[np.ndarray, np.ndarray] | None = None,
    orientation_hold: tuple[float, float] | None | str = FROM_GEOMETRY,
    tension_mode: str | None = None,
    pretension: float | None = None,
    **mapping_kwargs,
) -> DualController:
    """The core DualController for two geometries and a follower home action (16,); scale: follower m per
    master m; frame: R_mf, the master→follower frame rotation (default R_MASTER_TO_FOLLOWER); l0: per-hand
    cable lengths at calibration (default: the home pose); orientation_hold: (k N·m/rad, d N·m·s/rad) of the core's
    platform orientation hold, None for a passive orientation; tension_mode, pretension: HandController's (how
    the tensions are solved, the preferred tension N); by default the mode and hold each geometry names
    (CdprGeometry.tension_mode / orientation_hold); mapping_kwargs go to both HandMappings (trigger angles, rail
    gain / offset / range)."""
    home = np.asarray(follower_home, dtype=float)
    if home.shape != (16,):
        raise ValueError(f"follower_home: expected shape (16,), got {home.shape}")
    R = R_MASTER_TO_FOLLOWER if frame is None else frame
    hands = []
    for k, g in enumerate(geometries):
        mapping = HandMapping(home[8 * k : 8 * k + 8], scale=scale, frame=R, **mapping_kwargs)
        hands.append(HandController(g, mapping, l0=None if l0 is None else l0[k], orientation_hold=orientation_hold,
                                    tension_mode=tension_mode, pretension=pretension))
    return DualController(*hands)


class MasterAgent:
    """Runs a MasterDevice + the core DualController between env steps and yields follower actions.

    env_dt: s per env step. control_every: physics substeps per core cycle (1 → 1 kHz, 2 → 500 Hz).
    delay, jitter: link latency master→follower, s (each action arrives after delay + U(0, jitter), in order).
    grip_feedback: trigger-motor current per newton of follower pad force, A/N (0 = off).
    contact_feedback: render follower contact forces (2, 3) N given to `feedback` on the handles.
    loop_period, max_misses: a real device's loop period s and missed deadlines in a row before its fault
    (default: the device's `loop_period` / `loop_max_misses`, else control_every ms and 10).
    """

    def __init__(
        self,
        master: MasterDevice,
        controller: DualController,
        env_dt: float = 0.02,
        control_every: int = 1,
        delay: float = 0.0,
        jitter: float = 0.0,
        grip_feedback: float = 0.0,
        contact_feedback: bool = False,
        seed: int | None = None,
        loop_period: float | None = None,
        max_misses: int | None = None,
    ) -> None:
        if control_every < 1:
            raise ValueError(f"control_every: must be >= 1, got {control_every}")
        if delay < 0 or jitter < 0:
            raise ValueError(f"delay/jitter: must be >= 0, got {delay}, {jitter}")
        self.master, self.controller = master, controller
        self.env_dt = float(env_dt)
        self.control_every = int(control_every)
        self.delay, self.jitter = float(delay), float(jitter)
        self.grip_feedback = float(grip_feedback)
        self.contact_feedback = bool(contact_feedback)
        self.seed(seed)
        self.simulated = isinstance(master, SimulatedDevice)
        dt = master.timestep if self.simulated else 1e-3
        self.physics_dt = float(dt)
        self.substeps = max(1, round(self.env_dt / dt))
        self.output: DualOutput | None = None
        self.readings: tuple | None = None  # the (left, right) HandReading of the last core cycle
        self.halted = np.zeros(2, dtype=bool)
        self._gimbal_current = (np.zeros(5), np.zeros(5))
        self.loop: MasterLoop | None = None
        if not self.simulated:
            period = loop_period or getattr(master, "loop_period", self.physics_dt * self.control_every)
            self.loop = MasterLoop(self._cycle, master, period,
                                   max_misses or getattr(master, "loop_max_misses", 10))
        self._lock = self.loop.lock if self.loop is not None else contextlib.nullcontext()  # held by each cycle
        self.reset()

    def seed(self, seed: int | None) -> None:
        """Restart the link-jitter draws from `seed`."""
        self._rng = np.random.default_rng(seed)

    def reset(self, follower_action: np.ndarray | None = None) -> None:
        """Disengage, forget the link queue; align the mappings with the follower's current target (16,)."""
        with self._lock:
            self._reset(follower_action)

    def _reset(self, follower_action: np.ndarray | None) -> None:
        self.controller.reset()
        if follower_action is not None:
            self.controller.set_follower_targets(follower_action)
            self._held = np.asarray(follower_action, dtype=float).copy()
        else:
            self._held = np.concatenate([self.controller.left.mapping.X_s, self.controller.right.mapping.X_s])
        self._queue: collections.deque = collections.deque(maxlen=4096)  # (arrival s, action) not yet taken
        self._last_arrival = -np.inf
        self.output = self.readings = None
        self._next = self.loop.now() if self.loop is not None else 0.0  # the real device's env-step slot, s

    def _cycle(self, t: float) -> None:
        self.readings = self.master.read()
        out = self.controller.cycle(self.readings, t)
        self.output = out
        self.master.write(
            HandCommand(out.left.tensions, gimbal_current=self._gimbal_current[0]),
            HandCommand(out.right.tensions, gimbal_current=self._gimbal_current[1]),
        )
        arrival = t + self.delay + (self._rng.uniform(0.0, self.jitter) if self.jitter > 0 else 0.0)
        self._last_arrival = max(arrival, self._last_arrival)  # the link keeps the order
        self._queue.append((self._last_arrival, out.action))

    def act(self) -> np.ndarray:
        """Run the master for one env step (env_dt s) and return the follower action (16,) float32 that has
        arrived over the link by then."""
        if self.simulated:
            for i in range(0, self.substeps, self.control_every):
                self._cycle(self.master.time)
                self.master.step(min(self.control_every, self.substeps - i))
            t_end = self.master.time
        else:
            return self._act_real()
        while self._queue and self._queue[0][0] <= t_end + 1e-12:
            self._held = self._queue.popleft()[1]
        return np.asarray(self._held, dtype=np.float32)

    def _act_real(self) -> np.ndarray:
        """The env side of a real device: wait for this env step's slot (env_dt after the last one; none when
        late), then take the action that has arrived over the link by now. Raises the loop's fault."""
        loop = self.loop
        loop.check()
        if not loop.running:
            loop.start()
        self._next += self.env_dt
        while True:
            wait = self._next - loop.now()
            if wait <= 0 and self.output is not None:
                break
            time.sleep(max(wait, 0.0) or loop.period)
            loop.check()
        self._next = max(self._next, loop.now() - self.env_dt)  # a late env step does not bunch the next ones
        with loop.lock:
            t_end = loop.now()
            while self._queue and self._queue[0][0] <= t_end:
                self._held = self._queue.popleft()[1]
        return np.asarray(self._held, dtype=np.float32)

    def close(self) -> None:
        """Stop the master loop (a real device), then close the device (safe state, torque off)."""
        if self.loop is not None:
            self.loop.stop()
        self.master.close()

    def feedback(self, info: dict) -> None:
        """Follower events from the env's info: `follower_halted` (2,), `contact_force` (2,) pad force N or
        (2, 3) contact force N."""
        if "follower_halted" in info:
            self.halted = np.asarray(info["follower_halted"], dtype=bool).reshape(2)
        f = info.get("contact_force")
        if f is None:
            return
        f = np.asarray(f, dtype=float)
        if f.shape == (2,):  # pad normal force: resist the trigger (grip force feedback)
            self._gimbal_current = tuple(np.array([0, 0, 0, -self.grip_feedback * fk, 0]) for fk in f)
        elif f.shape == (2, 3) and self.contact_feedback:
            with self._lock:
                self.controller.notify_follower(contact_force=f)
