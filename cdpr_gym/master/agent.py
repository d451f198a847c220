"""The dual master as the action source of a follower env.

Between two env steps the MasterAgent runs the master loop: for the simulated master, one env step's physics
substeps at 1 kHz (`env_dt / timestep`, or, when env_dt is no multiple of the timestep, alternately fewer and
more so the master's time stays on round(k · env_dt / timestep) steps; with `step_dt`, the follower's own next
step) with the shared core loop (DualController: FK → clutch/mapping → fixture → tensions) every
`control_every` substeps, in exact lockstep; for a device that is not a SimulatedDevice (the
real master), the same loop runs at a fixed period on its own thread (loop="thread":
cdpr_gym.master.loop.MasterLoop) or in its own process with shared memory (loop="process":
cdpr_gym.master.loop_process.ProcessLoop, which opens the device there), and act() takes the latest action at the
env's rate, raising the loop's fault (safe state applied) if it stopped. It yields the 16-D follower action
(left 8 ‖ right 8), optionally through a master→follower link delay (fixed + uniform jitter, s), and feeds
follower events back to the master for haptics.
"""

from __future__ import annotations

import collections
import contextlib
import time
from collections.abc import Callable

import numpy as np

from cdpr_gym.core.controller import FROM_GEOMETRY, DualController, DualOutput, HandController
from cdpr_gym.core.geometry import CdprGeometry
from cdpr_gym.core.mapping import HandMapping
from cdpr_gym.errors import ValidationError
from cdpr_gym.master.device import PEDAL_BUTTONS, HandCommand, MasterDevice, SimulatedDevice, add_buttons
from cdpr_gym.master.loop import CycleTrace, MasterLoop
from cdpr_gym.timing import StepClock

__all__ = ["MasterAgent", "make_controller", "core_cycle", "reset_controller", "Link", "R_MASTER_TO_FOLLOWER",
           "LOOP_MODES"]

#: where a real device's master loop runs (MasterAgent's `loop`)
LOOP_MODES = ("thread", "process")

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


class Link:
    """The master→follower link-delay model: each cycle's action arrives delay + U(0, jitter) s after the cycle, in
    order (seeded draws)."""

    def __init__(self, delay: float = 0.0, jitter: float = 0.0, seed: int | None = None) -> None:
        self.delay, self.jitter = float(delay), float(jitter)
        self.seed(seed)
        self.reset()

    def seed(self, seed: int | None) -> None:
        """Restart the jitter draws from `seed`."""
        self.rng = np.random.default_rng(seed)

    def reset(self) -> None:
        """Forget the last arrival."""
        self.last = -np.inf

    def arrival(self, t: float) -> float:
        """Arrival time (s) of the action of a cycle at `t`: never before the previous one's."""
        arrival = t + self.delay + (self.rng.uniform(0.0, self.jitter) if self.jitter > 0 else 0.0)
        self.last = max(arrival, self.last)
        return self.last


def core_cycle(device, controller: DualController, t: float, gimbal_current, press=None):
    """One master cycle on a device: read both hands, `press(readings)` (extra buttons) if given, the core's cycle
    at `t`, write the tensions and the gimbal currents ((2, 5) A); returns (readings, DualOutput)."""
    readings = device.read()
    if press is not None:
        press(readings)
    out = controller.cycle(readings, t)
    device.write(HandCommand(out.left.tensions, gimbal_current=gimbal_current[0]),
                 HandCommand(out.right.tensions, gimbal_current=gimbal_current[1]))
    return readings, out


def reset_controller(controller: DualController, follower_action=None) -> np.ndarray:
    """Disengage the core and align its mappings with the follower's current target (16,); returns the action held
    until the first one arrives (that target, else the mappings' follower poses)."""
    controller.reset()
    if follower_action is not None:
        controller.set_follower_targets(follower_action)
        return np.asarray(follower_action, dtype=float).copy()
    return np.concatenate([controller.left.mapping.X_s, controller.right.mapping.X_s])


class MasterAgent:
    """Runs a MasterDevice + the core DualController between env steps and yields follower actions.

    env_dt: s per env step (on average). step_dt: () -> s of the follower's next env step (FollowerEnv.next_step_dt),
    which the master then runs per act() instead of its own schedule from env_dt, so master and follower advance
    the same sim time every step. control_every: physics substeps per core cycle (1 → 1 kHz, 2 → 500 Hz).
    delay, jitter: link latency master→follower, s (each action arrives after delay + U(0, jitter), in order).
    grip_feedback: trigger-motor current per newton of follower pad force, A/N (0 = off).
    contact_feedback: render follower contact forces (2, 3) N given to `feedback` on the handles.
    loop_period, max_misses: a real device's loop period s and missed deadlines in a row before its fault
    (default: the device's `loop_period` / `loop_max_misses`, else control_every ms and 10).
    loop: a real device's loop on a thread of this process ("thread", `master` the open device) or in a process
    of its own ("process", `master` a picklable opener such as DynamixelOpener: the device opens there; its
    `loop_nice`, if any, changes the loop process's niceness).
    buttons: extra pedal buttons (poll(t) -> {name: pressed}, e.g. KeyboardButtons) OR-ed into the readings;
    polled by the loop (thread) or at each act() and sent to the loop process (process).
    trace: keep a CycleTrace of a real device's cycles in `trace` (process loop: filled at close()).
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
        loop: str = "thread",
        buttons=None,
        trace: bool = False,
        step_dt: Callable[[], float] | None = None,
    ) -> None:
        if control_every < 1:
            raise ValueError(f"control_every: must be >= 1, got {control_every}")
        if delay < 0 or jitter < 0:
            raise ValueError(f"delay/jitter: must be >= 0, got {delay}, {jitter}")
        self.master, self.controller = master, controller
        self.env_dt = float(env_dt)
        self.control_every = int(control_every)
        self.link = Link(delay, jitter)
        self.grip_feedback = float(grip_feedback)
        self.contact_feedback = bool(contact_feedback)
        if loop not in LOOP_MODES:
            raise ValidationError(f"loop: expected one of {', '.join(LOOP_MODES)}, got {loop!r}")
        self.buttons = buttons
        self._mask = None  # the buttons last sent to a loop process
        self.loop: MasterLoop | None = None
        self.simulated = isinstance(master, SimulatedDevice)
        self.loop_mode = None if self.simulated else loop
        self.seed(seed)
        self.trace = CycleTrace() if trace and not self.simulated and loop == "thread" else None
        dt = master.timestep if self.simulated else 1e-3
        self.physics_dt = float(dt)
        try:
            self.clock = StepClock(self.env_dt, self.physics_dt)
        except ValueError:
            raise ValueError(f"env_dt: must be a finite number of s >= the {self.physics_dt} s physics step, "
                             f"got {env_dt!r}") from None
        self.step_dt = step_dt
        self.substeps = round(self.clock.steps_per_control)  # physics steps of the last act() (sim master)
        self._t0 = 0  # the sim master's physics steps at reset: its own schedule counts from there
        self.output: DualOutput | None = None
        self.readings: tuple | None = None  # the (left, right) HandReading of the last core cycle
        self.halted = np.zeros(2, dtype=bool)
        self._gimbal_current = (np.zeros(5), np.zeros(5))
        if not self.simulated:
            period = loop_period or getattr(master, "loop_period", self.physics_dt * self.control_every)
            misses = max_misses or getattr(master, "loop_max_misses", 10)
            if loop == "process":
                from cdpr_gym.master.loop_process import ProcessLoop

                if not callable(master):
                    raise ValidationError("master: loop='process' takes an opener (e.g. DynamixelOpener(config)) "
                                          "that opens the device in the loop process, not an open device")
                self.loop = ProcessLoop(master, controller, period, misses, delay=self.link.delay,
                                        jitter=self.link.jitter, seed=self._seed, trace=trace,
                                        nice=getattr(master, "loop_nice", 0))
            else:
                self.loop = MasterLoop(self._cycle, master, period, misses)
        self._lock = self.loop.lock if self.loop is not None else contextlib.nullcontext()  # held by each cycle
        try:
            self.reset()
        except BaseException:
            if self.loop_mode == "process":
                self.loop.close()
            raise

    def seed(self, seed: int | None) -> None:
        """Restart the link-jitter draws from `seed`."""
        self._seed = seed
        self.link.seed(seed)
        if self.loop_mode == "process" and self.loop is not None:
            self.loop.send("seed", seed)

    def reset(self, follower_action: np.ndarray | None = None) -> None:
        """Disengage, forget the link queue; align the mappings with the follower's current target (16,)."""
        with self._lock:
            self._reset(follower_action)

    def _reset(self, follower_action: np.ndarray | None) -> None:
        if self.loop_mode == "process":
            self._held = self.loop.reset(follower_action)
            self.output = self.readings = None
            self._next = self.loop.now()
            return
        self._held = reset_controller(self.controller, follower_action)
        self._queue: collections.deque = collections.deque(maxlen=4096)  # (arrival s, action) not yet taken
        self.link.reset()
        self.output = self.readings = None
        self._next = self.loop.now() if self.loop is not None else 0.0  # the real device's env-step slot, s
        if self.simulated:
            self._t0 = round(self.master.time / self.physics_dt)

    def _step_substeps(self) -> int:
        """Physics steps of the sim master for this env step: the follower's next step (step_dt) or the own
        schedule since reset."""
        if self.step_dt is not None:
            return max(1, round(self.step_dt() / self.physics_dt))
        return self.clock.next_steps(round(self.master.time / self.physics_dt) - self._t0)

    def _env_step_dt(self) -> float:
        """Wall s of this env step for a real device: the follower's next step (step_dt) or env_dt."""
        return self.step_dt() if self.step_dt is not None else self.env_dt

    def _press(self, readings) -> None:
        for r in readings:
            add_buttons(r, self.buttons.poll(r.timestamp))

    def _cycle(self, t: float) -> None:
        self.readings, out = core_cycle(self.master, self.controller, t, self._gimbal_current,
                                        self._press if self.buttons is not None else None)
        self.output = out
        self._queue.append((self.link.arrival(t), out.action))
        if self.trace is not None:
            self.trace.add(time.perf_counter(), self.readings, out)

    def act(self) -> np.ndarray:
        """Run the master for one env step (its physics steps, see the class) and return the follower action (16,)
        float32 that has arrived over the link by then."""
        if self.simulated:
            self.substeps = n = self._step_substeps()
            for i in range(0, n, self.control_every):
                self._cycle(self.master.time)
                self.master.step(min(self.control_every, n - i))
            t_end = self.master.time
        elif self.loop_mode == "process":
            return self._act_process()
        else:
            return self._act_real()
        while self._queue and self._queue[0][0] <= t_end + 1e-12:
            self._held = self._queue.popleft()[1]
        return np.asarray(self._held, dtype=np.float32)

    def _wait_slot(self, take):
        """Start a real device's loop if needed and wait for this env step's slot (the step's duration after the
        last one; none when late) and for `take()` to give something (not None), which is returned. Raises the
        loop's fault."""
        loop = self.loop
        if not loop.running:
            loop.start()
        self._next += self._env_step_dt()
        while True:
            wait = self._next - loop.now()
            if wait <= 0:
                got = take()
                if got is not None:
                    break
            time.sleep(max(wait, 0.0) or loop.period)
            loop.check()
        self._next = max(self._next, loop.now() - self.env_dt)  # a late env step does not bunch the next ones
        return got

    def _act_real(self) -> np.ndarray:
        """The env side of a real device's loop thread: at this env step's slot, the action that has arrived over
        the link by now."""
        self.loop.check()
        self._wait_slot(lambda: self.output)
        with self.loop.lock:
            t_end = self.loop.now()
            while self._queue and self._queue[0][0] <= t_end:
                self._held = self._queue.popleft()[1]
        return np.asarray(self._held, dtype=np.float32)

    def _act_process(self) -> np.ndarray:
        """_act_real's env side for the loop process: the latest readings, output and arrived action from its
        shared memory; the buttons polled here go to it."""
        self.loop.check()
        self._send_buttons()
        self.readings, self.output, action = self._wait_slot(self.loop.take)
        if self._mask is not None and self._mask.any():
            for r, m in zip(self.readings, self._mask, strict=True):
                add_buttons(r, dict(zip(PEDAL_BUTTONS, m, strict=True)))
        if action is not None:
            self._held = action
        return np.asarray(self._held, dtype=np.float32)

    def _send_buttons(self) -> None:
        if self.buttons is None:
            return
        pressed = self.buttons.poll(time.time())
        mask = np.array([[pressed.get(b, False) for b in PEDAL_BUTTONS]] * 2, dtype=bool)
        if self._mask is None or not np.array_equal(mask, self._mask):
            self.loop.send("buttons", mask)
            self._mask = mask

    def close(self) -> None:
        """Stop the master loop (a real device), then close the device (safe state, torque off); a loop process
        closes it there and exits."""
        if self.loop_mode == "process":
            try:
                self.loop.close()
            finally:
                if self.loop.trace is not None:
                    self.trace = CycleTrace.from_arrays(self.loop.trace)
            return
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
            if self.loop_mode == "process":
                self.loop.send("gimbal", np.array(self._gimbal_current))
        elif f.shape == (2, 3) and self.contact_feedback:
            if self.loop_mode == "process":
                self.loop.send("contact", f)
                return
            with self._lock:
                self.controller.notify_follower(contact_force=f)
