"""The master side between env steps: runners of the master loop behind one interface (`MasterRunner`).

Each env step a runner runs the master — read → the shared core cycle (DualController: FK → clutch/mapping →
fixture → tensions) → write — and yields the 16-D follower action (left 8 ‖ right 8) that has arrived by then over
a master → follower link (delay + U(0, jitter) s per cycle, in order); it feeds follower events back to the master
for haptics. Three runners, chosen by `make_runner` from the device:

- `LockstepRunner`, a SimulatedDevice (the sim master): one env step's physics substeps (the follower's next step,
  `step_dt`, or its own schedule from env_dt, see cdpr_gym.timing.StepClock) with a core cycle every
  `control_every` substeps, in exact lockstep (deterministic datasets);
- `ThreadRunner`, a real device: the loop runs at a fixed period on a thread of this process
  (cdpr_gym.teleop.loop.MasterLoop) and act() takes the latest action at the env's rate;
- `ProcessRunner`, a real device whose loop runs in a process of its own with shared memory
  (cdpr_gym.teleop.loop_process.ProcessLoop, which opens the device there from a picklable opener).

A real runner raises its loop's fault (safe state applied) from act() once the loop stopped on one.
"""

from __future__ import annotations

import collections
import time
from collections.abc import Callable

import numpy as np

from cdpr_gym.core.controller import DualController, DualOutput
from cdpr_gym.errors import ValidationError
from cdpr_gym.master.device import PEDAL_BUTTONS, MasterDevice, SimulatedDevice, add_buttons
from cdpr_gym.teleop.cycle import CONTROL_EVERY, Link, core_cycle, reset_controller
from cdpr_gym.teleop.loop import CycleTrace, MasterLoop
from cdpr_gym.teleop.loop_process import ProcessLoop
from cdpr_gym.timing import StepClock

__all__ = ["LOOP_MODES", "MasterRunner", "LockstepRunner", "ThreadRunner", "ProcessRunner", "make_runner"]

#: where a real device's master loop runs
LOOP_MODES = ("thread", "process")


class MasterRunner:
    """The interface and the shared part of every runner.

    controller: the core DualController. env_dt: s per env step (on average). step_dt: () -> s of the follower's
    next env step (FollowerEnv.next_step_dt), used instead of env_dt so master and follower advance the same time
    every step. delay, jitter: link latency master → follower, s. grip_feedback: trigger-motor current per newton
    of follower pad force, A/N (0 = off). contact_feedback: render follower contact forces (2, 3) N on the handles.
    seed: the link jitter draws. control_every: physics substeps (1 ms) per core cycle (a real device's loop period
    when the device names none). After act(): `output` (the last core cycle's DualOutput), `readings` (its (left,
    right) HandReading), `halted` (2,) the follower's halts last fed back; `cycles` counts core cycles run.
    """

    def __init__(self, controller: DualController, env_dt: float = 0.02, step_dt: Callable[[], float] | None = None,
                 delay: float = 0.0, jitter: float = 0.0, grip_feedback: float = 0.0, contact_feedback: bool = False,
                 seed: int | None = None) -> None:
        if delay < 0 or jitter < 0:
            raise ValueError(f"delay/jitter: must be >= 0, got {delay}, {jitter}")
        self.controller = controller
        self.env_dt, self.step_dt = float(env_dt), step_dt
        self.link = Link(delay, jitter)
        self.grip_feedback, self.contact_feedback = float(grip_feedback), bool(contact_feedback)
        self.output: DualOutput | None = None
        self.readings: tuple | None = None
        self.halted = np.zeros(2, dtype=bool)
        self.gimbal_current = (np.zeros(5), np.zeros(5))
        self._seed = seed
        self.link.seed(seed)

    @property
    def cycles(self) -> int:
        """Core cycles run so far."""
        raise NotImplementedError

    def seed(self, seed: int | None) -> None:
        """Restart the link-jitter draws from `seed`."""
        self._seed = seed
        self.link.seed(seed)

    def reset(self, follower_action: np.ndarray | None = None) -> None:
        """Disengage, forget the link queue; align the mappings with the follower's current target (16,)."""
        raise NotImplementedError

    def act(self) -> np.ndarray:
        """Run the master for one env step and return the follower action (16,) float32 that has arrived by then."""
        raise NotImplementedError

    def close(self) -> None:
        """Stop the master loop, then close the device (safe state, torque off)."""
        raise NotImplementedError

    def feedback(self, info: dict) -> None:
        """Follower events from the env's info: `follower_halted` (2,), `contact_force` (2,) pad force N (grip
        force feedback on the trigger) or (2, 3) contact force N (rendered on the handles)."""
        if "follower_halted" in info:
            self.halted = np.asarray(info["follower_halted"], dtype=bool).reshape(2)
        if "reach_offset" in info:  # a target out of the follower's reach: the hand feels it as its virtual wall
            self._notify_reach(np.asarray(info["reach_offset"], dtype=float).reshape(2, 3))
        f = info.get("contact_force")
        if f is None:
            return
        f = np.asarray(f, dtype=float)
        if f.shape == (2,):  # pad normal force: resist the trigger (grip force feedback)
            self._set_gimbal_current(tuple(np.array([0, 0, 0, -self.grip_feedback * fk, 0]) for fk in f))
        elif f.shape == (2, 3) and self.contact_feedback:
            self._notify_contact(f)

    def _set_gimbal_current(self, currents: tuple) -> None:
        self.gimbal_current = currents

    def _notify_contact(self, force: np.ndarray) -> None:
        self.controller.notify_follower(contact_force=force)

    def _notify_reach(self, offset: np.ndarray) -> None:
        self.controller.notify_follower(reach_offset=offset)


class _QueuedRunner(MasterRunner):
    """A runner whose cycles run in this process: each cycle's action joins the link queue."""

    def _reset_queue(self, follower_action) -> None:
        self._held = reset_controller(self.controller, follower_action)
        self._queue: collections.deque = collections.deque(maxlen=4096)  # (arrival s, action) not yet taken
        self.link.reset()
        self.output = self.readings = None

    def _cycle(self, device, t: float, press=None) -> None:
        self.readings, self.output = core_cycle(device, self.controller, t, self.gimbal_current, press)
        self._queue.append((self.link.arrival(t), self.output.action))

    def _arrived(self, t: float) -> np.ndarray:
        """The latest action that has arrived over the link by t s."""
        while self._queue and self._queue[0][0] <= t + 1e-12:
            self._held = self._queue.popleft()[1]
        return np.asarray(self._held, dtype=np.float32)


class LockstepRunner(_QueuedRunner):
    """A simulated master in exact lockstep with the follower: each act() runs the env step's physics substeps
    with a core cycle every `control_every` substeps (1 → 1 kHz, 2 → 500 Hz on the 1 ms physics). buttons: extra
    pedal buttons (poll(t) -> {name: pressed}) OR-ed into the readings."""

    def __init__(self, master: SimulatedDevice, controller: DualController, control_every: int = CONTROL_EVERY,
                 buttons=None, **kwargs) -> None:
        super().__init__(controller, **kwargs)
        if control_every < 1:
            raise ValueError(f"control_every: must be >= 1, got {control_every}")
        self.master, self.control_every, self.buttons = master, int(control_every), buttons
        self.physics_dt = float(master.timestep)
        try:
            self.clock = StepClock(self.env_dt, self.physics_dt)
        except ValueError:
            raise ValueError(f"env_dt: must be a finite number of s >= the {self.physics_dt} s physics step, "
                             f"got {self.env_dt!r}") from None
        self.substeps = round(self.clock.steps_per_control)  # physics steps of the last act()
        self._cycles = 0
        self.reset()

    @property
    def cycles(self) -> int:
        return self._cycles

    def reset(self, follower_action: np.ndarray | None = None) -> None:
        self._reset_queue(follower_action)
        self._t0 = round(self.master.time / self.physics_dt)  # the own schedule counts from here

    def _substeps(self) -> int:
        """Physics steps for this env step: the follower's next step (step_dt) or the own schedule since reset."""
        if self.step_dt is not None:
            return max(1, round(self.step_dt() / self.physics_dt))
        return self.clock.next_steps(round(self.master.time / self.physics_dt) - self._t0)

    def _press(self, readings) -> None:
        for r in readings:
            add_buttons(r, self.buttons.poll(r.timestamp))

    def act(self) -> np.ndarray:
        self.substeps = n = self._substeps()
        press = self._press if self.buttons is not None else None
        for i in range(0, n, self.control_every):
            self._cycle(self.master, self.master.time, press)
            self._cycles += 1
            self.master.step(min(self.control_every, n - i))
        return self._arrived(self.master.time)

    def close(self) -> None:
        self.master.close()


class _RealRunner(MasterRunner):
    """A real device's runner: the loop keeps its own period; each act() waits for the env step's slot (the step's
    duration after the last one; none when late), so the env side runs at the follower's rate."""

    loop: MasterLoop | ProcessLoop

    def _start_slots(self) -> None:
        self._next = self.loop.now()

    def _env_step_dt(self) -> float:
        return self.step_dt() if self.step_dt is not None else self.env_dt

    def _wait_slot(self, take):
        """Start the loop if needed and wait for this env step's slot and for `take()` to give something (not
        None), which is returned. Raises the loop's fault."""
        loop = self.loop
        loop.check()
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

    @property
    def cycles(self) -> int:
        return self.loop.cycles


def _loop_settings(device, control_every: int, loop_period: float | None, max_misses: int | None):
    """A real device's loop period s and missed deadlines in a row before its fault: given, else the device's
    (RealDevice.loop_period / loop_max_misses), else control_every ms and 10."""
    return (loop_period or getattr(device, "loop_period", 1e-3 * control_every),
            max_misses or getattr(device, "loop_max_misses", 10))


class ThreadRunner(_RealRunner, _QueuedRunner):
    """A real device (open) whose master loop runs on a thread of this process (MasterLoop). buttons: extra pedal
    buttons OR-ed into the readings, polled by the loop. trace: keep a CycleTrace of the cycles in `trace`.
    loop_period, max_misses: see `_loop_settings`."""

    def __init__(self, master: MasterDevice, controller: DualController, control_every: int = CONTROL_EVERY,
                 loop_period: float | None = None, max_misses: int | None = None, buttons=None,
                 trace: bool = False, **kwargs) -> None:
        super().__init__(controller, **kwargs)
        self.master, self.buttons, self.control_every = master, buttons, int(control_every)
        self.trace = CycleTrace() if trace else None
        period, misses = _loop_settings(master, control_every, loop_period, max_misses)
        self.loop = MasterLoop(self._loop_cycle, master, period, misses)
        self.reset()

    def _press(self, readings) -> None:
        for r in readings:
            add_buttons(r, self.buttons.poll(r.timestamp))

    def _loop_cycle(self, t: float) -> None:
        self._cycle(self.master, t, self._press if self.buttons is not None else None)
        if self.trace is not None:
            self.trace.add(time.perf_counter(), self.readings, self.output)

    def reset(self, follower_action: np.ndarray | None = None) -> None:
        with self.loop.lock:
            self._reset_queue(follower_action)
            self._start_slots()

    def act(self) -> np.ndarray:
        self._wait_slot(lambda: self.output)
        with self.loop.lock:
            return self._arrived(self.loop.now())

    def _notify_contact(self, force: np.ndarray) -> None:
        with self.loop.lock:
            super()._notify_contact(force)

    def _notify_reach(self, offset: np.ndarray) -> None:
        with self.loop.lock:
            super()._notify_reach(offset)

    def close(self) -> None:
        self.loop.stop()
        self.master.close()


class ProcessRunner(_RealRunner):
    """A real device whose master loop runs in a process of its own (ProcessLoop). opener: a picklable callable
    that opens the device there (DynamixelOpener); its `loop_nice`, if any, changes the loop process's niceness.
    buttons: extra pedal buttons, polled at each act() and sent to the loop process. trace: keep a CycleTrace
    there, given as `trace` after close()."""

    def __init__(self, opener, controller: DualController, control_every: int = CONTROL_EVERY,
                 loop_period: float | None = None, max_misses: int | None = None, buttons=None,
                 trace: bool = False, **kwargs) -> None:
        super().__init__(controller, **kwargs)
        if not callable(opener):
            raise ValidationError("master: loop='process' takes an opener (e.g. DynamixelOpener(config)) that opens "
                                  "the device in the loop process, not an open device")
        self.buttons, self.trace, self.control_every = buttons, None, int(control_every)
        self._mask = None  # the buttons last sent to the loop process
        period, misses = _loop_settings(opener, control_every, loop_period, max_misses)
        self.loop = ProcessLoop(opener, controller, period, misses, delay=self.link.delay, jitter=self.link.jitter,
                                seed=self._seed, trace=trace, nice=getattr(opener, "loop_nice", 0))
        try:
            self.reset()
        except BaseException:
            self.loop.close()
            raise

    def seed(self, seed: int | None) -> None:
        super().seed(seed)
        self.loop.send("seed", seed)

    def reset(self, follower_action: np.ndarray | None = None) -> None:
        self._held = self.loop.reset(follower_action)
        self.output = self.readings = None
        self._start_slots()

    def act(self) -> np.ndarray:
        """The latest readings, output and arrived action from the loop process's shared memory; the buttons polled
        here go to it."""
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

    def _set_gimbal_current(self, currents: tuple) -> None:
        super()._set_gimbal_current(currents)
        self.loop.send("gimbal", np.array(currents))

    def _notify_contact(self, force: np.ndarray) -> None:
        self.loop.send("contact", force)

    def _notify_reach(self, offset: np.ndarray) -> None:
        if getattr(self, "_reach", None) is None or not np.array_equal(offset, self._reach):  # only on change
            self._reach = offset.copy()
            self.loop.send("reach", offset)

    def close(self) -> None:
        """Stop the loop process; it closes the device there (safe state, torque off) and exits."""
        try:
            self.loop.close()
        finally:
            if self.loop.trace is not None:
                self.trace = CycleTrace.from_arrays(self.loop.trace)


def make_runner(master, controller: DualController, loop: str = "thread", **kwargs) -> MasterRunner:
    """The runner for a device: a SimulatedDevice in lockstep; else a real device's loop on a thread (`master` the
    open device) or in a process of its own (`master` a picklable opener); kwargs go to the runner (see each)."""
    if loop not in LOOP_MODES:
        raise ValidationError(f"loop: expected one of {', '.join(LOOP_MODES)}, got {loop!r}")
    if isinstance(master, SimulatedDevice):
        kwargs.pop("trace", None)
        return LockstepRunner(master, controller, **kwargs)
    if loop == "process":
        return ProcessRunner(master, controller, **kwargs)
    return ThreadRunner(master, controller, **kwargs)
