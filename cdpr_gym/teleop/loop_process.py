"""The master loop in a process of its own, for a real device: no GIL shared with the env, the renderer or the
encoder.

`ProcessLoop` starts a loop process (multiprocessing, forkserver) that opens the device (`opener()`, e.g. a
`DynamixelOpener`: the device is opened there, never in the caller) and owns it and the core controller (a pickled
copy of the caller's). There a `MasterLoop` runs the runners' cycle (cdpr_gym.teleop.cycle) — read → core cycle →
write — at a fixed period
with the same deadline accounting and fault rule as the thread (cdpr_gym.teleop.loop), and each cycle publishes
into shared memory, under a sequence lock (the writer never waits for a reader):

- the readings and the core's output of the latest cycle (what the recorder records: cable lengths, gimbal,
  pose, flags, tensions) and its follower action;
- a ring of (arrival s, action) for the link-delay model (arrival = cycle time + delay + U(0, jitter), in order),
  from which the env side takes the latest action that has arrived by its own clock (perf_counter is one clock
  for every process of the machine);
- the loop's counters and its periods and cycle times, from which `stats()` computes the statistics here.

The caller's commands (reset, seed, gimbal currents, contact feedback, buttons, stop) go over a pipe; the loop
process looks at it only when a counter in the shared memory says a message is waiting, and every 50 cycles for
a caller that died (then it stops and closes the device). A fault in the loop process (a `DynamixelFault` naming
the hand, or a `MasterLoopFault`) leaves the device safe there and reaches the caller as the same exception on its
next `check()`; a loop process that died is a MasterLoopFault. `close()` stops the loop, closes the device (safe
state, torque off, verified) and waits for the process to exit; a close that left a motor enabled raises its
DynamixelError here. The loop process ignores SIGINT (the caller decides when to close) and closes the device on
SIGTERM.
"""

from __future__ import annotations

import math
import multiprocessing as mp
import signal
import threading
import time
from multiprocessing.shared_memory import SharedMemory

import numpy as np

from cdpr_gym.core.controller import DualOutput, HandOutput
from cdpr_gym.errors import ValidationError
from cdpr_gym.master.device import PEDAL_BUTTONS, HandReading, add_buttons
from cdpr_gym.processes import end_process, portable_exception, renice, restore_exception
from cdpr_gym.teleop.cycle import Link, core_cycle, reset_controller
from cdpr_gym.teleop.loop import CycleTrace, MasterLoop, MasterLoopFault, loop_stats

__all__ = ["ProcessLoop"]


# header slots (float64)
SEQ, STATE, CYCLES, OVERRUNS, MAX_MISSES, RESET_ACK, VALID, RING_COUNT, RING_START, N_PERIODS, N_WORK, LAST_T, \
    INBOX, NICE = range(14)


HEADER = 16


WAITING, RUNNING, FAULTED, STOPPED = 1.0, 2.0, 3.0, 4.0


_PARENT_CHECK_EVERY = 50  # cycles between looks for a caller that died


class _Layout:
    """Where everything lies in the shared float64 array; the part before `snapshot_end` is seqlocked."""

    def __init__(self, m: tuple[int, int], ring: int, history: int) -> None:
        self.m, self.ring_n, self.history = m, ring, history
        self.hands = []
        off = HEADER
        for mk in m:
            # reading: timestamp, ok, delta_l, counts, gimbal 5, buttons 5; output: pose 6, fk_converged,
            # fk_residual, X_m 8, X_s 8, inside, engaged, halted, wrench 6, tensions, tension_feasible
            n = 2 + 2 * mk + 10 + 6 + 2 + 16 + 3 + 6 + mk + 1
            self.hands.append(slice(off, off + n))
            off += n
        self.action = slice(off, off + 16)
        self.held = slice(off + 16, off + 32)
        off += 32
        self.ring = slice(off, off + 17 * ring)
        off += 17 * ring
        self.snapshot_end = off
        self.periods = slice(off, off + history)
        self.work = slice(off + history, off + 2 * history)
        self.size = off + 2 * history


class _ShmRing:
    """A MasterLoop's period / cycle-time store in the shared memory (append, clear, len)."""

    def __init__(self, buf: np.ndarray, data: slice, count: int) -> None:
        self.buf, self.data, self.count = buf, buf[data], count
        self.n = len(self.data)

    def append(self, value: float) -> None:
        c = int(self.buf[self.count])
        self.data[c % self.n] = value
        self.buf[self.count] = c + 1

    def clear(self) -> None:
        self.buf[self.count] = 0

    def __len__(self) -> int:
        return min(int(self.buf[self.count]), self.n)


class _Runner:
    """The loop process's side: the device, the controller, the MasterLoop, the publishing."""

    def __init__(self, conn, buf: np.ndarray, layout: _Layout, spec: dict, device) -> None:
        self.conn, self.buf, self.layout, self.device = conn, buf, layout, device
        self.controller = spec["controller"]
        self.link = Link(spec["delay"], spec["jitter"], spec["seed"])
        self.gimbal_current = (np.zeros(5), np.zeros(5))
        self.mask = np.zeros((2, len(PEDAL_BUTTONS)), dtype=bool)
        self.trace = CycleTrace() if spec["trace"] else None
        self.run_requested = self.stopping = False
        self.inbox_seen = 0.0
        self.n = 0
        self.loop = MasterLoop(self.cycle, device, spec["period"], spec["max_misses"], spec["warmup"], history=1,
                               name="master-loop", t0=spec["t0"])
        self.loop._periods = _ShmRing(buf, layout.periods, N_PERIODS)
        self.loop._work = _ShmRing(buf, layout.work, N_WORK)
        self.ring = buf[layout.ring].reshape(layout.ring_n, 17)

    # ---------------------------------------------------------------- commands from the caller
    def _poll(self, timeout: float = 0.0) -> None:
        """Handle the caller's pending messages (waiting up to `timeout` s for one); a caller gone → stop."""
        try:
            if timeout > 0:
                self.conn.poll(timeout)
            self.inbox_seen = self.buf[INBOX]
            while self.conn.poll():
                self._handle(self.conn.recv())
        except (EOFError, OSError):
            self._stop()

    def _stop(self) -> None:
        self.stopping = True
        self.loop._stop.set()

    def _handle(self, msg: tuple) -> None:
        kind = msg[0]
        if kind == "run":
            self.run_requested = True
        elif kind == "stop":
            self._stop()
        elif kind == "reset":
            self._reset(msg[1], msg[2])
        elif kind == "seed":
            self.link.seed(msg[1])
        elif kind == "gimbal":
            self.gimbal_current = (np.asarray(msg[1][0], float), np.asarray(msg[1][1], float))
        elif kind == "contact":
            self.controller.notify_follower(contact_force=msg[1])
        elif kind == "reach":
            self.controller.notify_follower(reach_offset=msg[1])
        elif kind == "buttons":
            self.mask = np.asarray(msg[1], dtype=bool).reshape(2, len(PEDAL_BUTTONS))
        elif kind == "reset_stats":
            self.loop.reset_stats()
            self._publish_counters()

    def _reset(self, reset_id: int, action) -> None:
        held = reset_controller(self.controller, action)
        self.link.reset()
        b = self.buf
        b[SEQ] += 1
        b[self.layout.held] = held
        b[RING_START] = b[RING_COUNT]
        b[VALID] = 0.0
        b[RESET_ACK] = reset_id
        b[SEQ] += 1

    # ---------------------------------------------------------------- the cycle
    def cycle(self, t: float) -> None:
        """One cycle, then the caller's messages (a stop ends the loop before the next one)."""
        readings, out = core_cycle(self.device, self.controller, t, self.gimbal_current,
                                   self._press if self.mask.any() else None)
        self._publish(readings, out, self.link.arrival(t), t)
        if self.trace is not None:
            self.trace.add(time.perf_counter(), readings, out)
        self.n += 1
        if self.buf[INBOX] != self.inbox_seen or self.n % _PARENT_CHECK_EVERY == 0:
            self._poll()

    def _press(self, readings) -> None:
        for r, m in zip(readings, self.mask, strict=True):
            add_buttons(r, dict(zip(PEDAL_BUTTONS, m, strict=True)))

    def _publish(self, readings, out: DualOutput, arrival: float, t: float) -> None:
        b, lay, loop = self.buf, self.layout, self.loop
        b[SEQ] += 1
        for sl, r, o in zip(lay.hands, readings, (out.left, out.right), strict=True):
            b[sl] = np.concatenate((
                (r.timestamp, r.ok), r.delta_l, r.spool_counts, r.gimbal,
                [r.buttons.get(name, False) for name in PEDAL_BUTTONS], o.pose, (o.fk_converged, o.fk_residual),
                o.X_m, o.X_s, (o.inside, o.engaged, o.halted), o.wrench, o.tensions, (o.tension_feasible,)))
        count = int(b[RING_COUNT])
        row = self.ring[count % lay.ring_n]
        row[0] = arrival
        row[1:] = out.action
        b[RING_COUNT] = count + 1
        b[lay.action] = out.action
        b[CYCLES], b[OVERRUNS], b[MAX_MISSES] = loop.cycles, loop.overruns, loop.max_misses_in_row
        b[VALID], b[LAST_T] = 1.0, t
        b[SEQ] += 1

    def _publish_counters(self) -> None:
        b, loop = self.buf, self.loop
        b[CYCLES], b[OVERRUNS], b[MAX_MISSES] = loop.cycles, loop.overruns, loop.max_misses_in_row

    # ---------------------------------------------------------------- the process's life
    def serve(self) -> None:
        """Handle commands until `run`, run the loop until stop or a fault; after a fault, hold the safe state
        (the driver's watchdog re-sends it) until the caller closes."""
        b = self.buf
        b[STATE] = WAITING
        while not self.run_requested and not self.stopping:
            self._poll(0.05)
        if self.stopping:
            return
        b[STATE] = RUNNING
        self.loop.run()
        self._publish_counters()
        if self.loop.fault is not None and not self.stopping:
            b[STATE] = FAULTED
            self.conn.send(("fault", portable_exception(self.loop.fault, MasterLoopFault)))
            while not self.stopping:
                self._poll(0.05)


def _child_main(conn, shm_name: str, spec: dict) -> None:
    """The loop process: open the device, serve, close the device (torque off), report, exit."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C reaches the caller, which closes us
    shm = SharedMemory(name=shm_name)
    layout = _Layout(spec["m"], spec["ring"], spec["history"])
    buf = np.ndarray((layout.size,), dtype=np.float64, buffer=shm.buf)
    buf[NICE] = renice(spec["nice"])
    device = runner = None
    try:
        try:
            device = spec["opener"]()
        except BaseException as exc:  # a missing port, a motor that does not answer: the caller raises it
            conn.send(("error", portable_exception(exc, MasterLoopFault)))
            return
        runner = _Runner(conn, buf, layout, spec, device)
        signal.signal(signal.SIGTERM, lambda *_: runner._stop())
        conn.send(("started", None))
        try:
            runner.serve()
        except BaseException as exc:  # a bug here: the device still ends safe and closed
            device_safe = getattr(device, "safe", None)
            if device_safe is not None:
                try:
                    device_safe()
                except Exception:
                    pass
            conn.send(("fault", portable_exception(MasterLoopFault(
                f"master loop process: {type(exc).__name__}: {exc}; safe state applied"))))
    finally:
        close_error = None
        if device is not None:
            try:
                device.close()
            except BaseException as exc:
                close_error = exc
        buf[STATE] = STOPPED
        trace = runner.trace.arrays() if runner is not None and runner.trace is not None else None
        try:
            if device is not None:
                conn.send(("closed", portable_exception(close_error, MasterLoopFault), trace))
        except (OSError, ValueError):  # the caller is gone
            pass
        del buf
        try:
            shm.close()
        except BufferError:  # views still held by the runner: the mapping goes with the process
            pass


class ProcessLoop:
    """The master loop in its own process (see the module docstring), with MasterLoop's interface for the env side
    (now, start, running, check, stats, reset_stats, period, cycles, overruns, fault, lock) plus `reset`, `take`,
    `send` and `close`.

    opener: a picklable callable that opens the device in the loop process (DynamixelOpener). controller: the core
    DualController (a copy runs there; this one keeps the geometry and l0 for the caller). period, max_misses,
    warmup: MasterLoop's. delay, jitter, seed: the link-delay model (s) and its draws. trace: keep a CycleTrace
    there, given here as `trace` (its arrays) after close(). history: periods kept for the statistics.
    start_timeout: s to wait for the device to open. nice: added to the loop process's niceness (e.g. -10: the
    scheduler gives it the CPU ahead of the renderer and encoder; needs CAP_SYS_NICE, else ignored); stats()
    reports the niceness it got.
    """

    def __init__(self, opener, controller, period: float, max_misses: int = 10, warmup: int = 5,
                 delay: float = 0.0, jitter: float = 0.0, seed: int | None = None, trace: bool = False,
                 history: int = 1 << 18, start_timeout: float = 120.0, name: str = "master-loop-process",
                 nice: int = 0):
        if not period > 0:
            raise ValidationError(f"period: must be > 0 s, got {period}")
        if max_misses < 1:
            raise ValidationError(f"max_misses: must be >= 1, got {max_misses}")
        self.period, self.max_misses, self.warmup = float(period), int(max_misses), int(warmup)
        self.controller = controller
        self.lock = threading.RLock()
        self.fault: BaseException | None = None
        self.trace: dict | None = None
        self.t0 = time.perf_counter()
        ring = 1 << math.ceil(math.log2((delay + jitter) / self.period + 64))
        self.layout = _Layout((controller.left.geometry.m, controller.right.geometry.m), ring, int(history))
        self._reset_id = 0
        self._started = self._done = False
        self._closed_msg = None
        self._final_stats: dict | None = None
        self._shm = SharedMemory(create=True, size=self.layout.size * 8)
        self._buf = np.ndarray((self.layout.size,), dtype=np.float64, buffer=self._shm.buf)
        self._buf[:] = 0.0
        ctx = mp.get_context("forkserver")
        self._conn, child = ctx.Pipe()
        spec = {"opener": opener, "controller": controller, "period": self.period, "max_misses": self.max_misses,
                "warmup": self.warmup, "delay": float(delay), "jitter": float(jitter), "seed": seed,
                "trace": bool(trace), "t0": self.t0, "m": self.layout.m, "ring": ring, "history": int(history),
                "nice": int(nice)}
        self.proc = ctx.Process(target=_child_main, args=(child, self._shm.name, spec), name=name, daemon=True)
        try:
            self.proc.start()
            child.close()
            msg = self._conn.recv() if self._conn.poll(start_timeout) else None
            if msg is None:
                raise MasterLoopFault(f"master loop process: the device did not open within {start_timeout:.0f} s")
            if msg[0] == "error":
                raise restore_exception(msg[1], MasterLoopFault)
        except BaseException:
            self._shutdown()
            raise

    # ---------------------------------------------------------------- MasterLoop's interface
    def now(self) -> float:
        """s since the loop's start (the `t` its cycles get)."""
        return time.perf_counter() - self.t0

    def start(self) -> None:
        """Start cycling (the process and its device are up since construction)."""
        if not self._started:
            self.send("run")
            self._started = True

    @property
    def running(self) -> bool:
        """Whether the loop process is cycling (started, no fault, not closed)."""
        self._poll()
        return (self._started and not self._done and self.fault is None and self._closed_msg is None
                and self.proc.is_alive())

    def check(self) -> None:
        """Raise the loop's fault: the loop process's (the same exception, safe state applied there), or a
        MasterLoopFault when the process died."""
        self._poll()
        if self.fault is None and not self._done and self._closed_msg is None and not self.proc.is_alive():
            self.fault = MasterLoopFault(
                f"master loop process exited (code {self.proc.exitcode}) without closing the device; the spools' "
                "Bus Watchdog stops the motors")
        if self.fault is not None:
            raise self.fault

    @property
    def cycles(self) -> int:
        return self._final_stats["cycles"] if self._final_stats else int(self._buf[CYCLES])

    @property
    def overruns(self) -> int:
        return self._final_stats["overruns"] if self._final_stats else int(self._buf[OVERRUNS])

    def stats(self) -> dict:
        """MasterLoop.stats() of the loop process's loop (kept from its end after close()), with the loop process's
    niceness (`nice`)."""
        if self._final_stats is not None:
            return self._final_stats
        b, lay = self._buf, self.layout
        periods = b[lay.periods][: min(int(b[N_PERIODS]), lay.history)].copy()
        work = b[lay.work][: min(int(b[N_WORK]), lay.history)].copy()
        return {**loop_stats(self.period, int(b[CYCLES]), int(b[OVERRUNS]), int(b[MAX_MISSES]), periods, work),
                "nice": int(b[NICE])}

    def reset_stats(self) -> None:
        """Forget the periods and counters measured so far."""
        self.send("reset_stats")

    # ---------------------------------------------------------------- the env side
    def send(self, kind: str, *args) -> None:
        """A command to the loop process: run, stop, seed, gimbal ((2, 5) A), contact ((2, 3) N), buttons
        ((2, 5) bool OR-ed into the readings, PEDAL_BUTTONS order), reset_stats. Ignored once closed."""
        if self._done:
            return
        self._conn.send((kind, *args))
        self._buf[INBOX] += 1

    def reset(self, action: np.ndarray | None = None, timeout: float = 10.0) -> np.ndarray:
        """Reset the controller there (aligned with the follower action (16,) if given) and forget the link queue;
        waits for the loop process to do it and returns the action held until a new one arrives."""
        self._reset_id += 1
        self.send("reset", self._reset_id, None if action is None else np.asarray(action, dtype=float))
        t_end = time.perf_counter() + timeout
        while self._buf[RESET_ACK] != self._reset_id:
            self.check()
            if time.perf_counter() > t_end:
                raise MasterLoopFault(f"master loop process: no answer to a reset within {timeout:.0f} s")
            time.sleep(0.0005)
        return self._snapshot()[self.layout.held].copy()

    def _snapshot(self) -> np.ndarray:
        """A consistent copy of the seqlocked part."""
        b, end = self._buf, self.layout.snapshot_end
        while True:
            seq = b[SEQ]
            if seq % 2 == 0:
                copy = b[:end].copy()
                if b[SEQ] == seq and copy[SEQ] == seq:
                    return copy
            time.sleep(0)

    def take(self):
        """(readings, output, action) of the latest cycle since the last reset, with the latest action that has
        arrived over the link by now (None if none has yet); None before the first such cycle."""
        s = self._snapshot()
        if s[RESET_ACK] != self._reset_id or s[VALID] == 0:
            return None
        lay = self.layout
        readings, outputs = [], []
        for sl, mk, hc in zip(lay.hands, lay.m, (self.controller.left, self.controller.right), strict=True):
            v = s[sl]
            i = 2 + 2 * mk
            delta_l, counts, gimbal = v[2 : 2 + mk].copy(), v[2 + mk : i].astype(np.int64), v[i : i + 5].copy()
            buttons = {name: bool(x) for name, x in zip(PEDAL_BUTTONS, v[i + 5 : i + 10], strict=True)}
            readings.append(HandReading(float(v[0]), delta_l, counts, gimbal, buttons, ok=bool(v[1])))
            o = i + 10
            outputs.append(HandOutput(
                pose=v[o : o + 6].copy(), fk_converged=bool(v[o + 6]), fk_residual=float(v[o + 7]),
                X_m=v[o + 8 : o + 16].copy(), X_s=v[o + 16 : o + 24].copy(), inside=bool(v[o + 24]),
                engaged=bool(v[o + 25]), halted=bool(v[o + 26]), wrench=v[o + 27 : o + 33].copy(),
                tensions=v[o + 33 : o + 33 + mk].copy(), tension_feasible=bool(v[o + 33 + mk]), geometry=hc.geometry))
        output = DualOutput(s[lay.action].copy(), outputs[0], outputs[1])
        count, start = int(s[RING_COUNT]), int(s[RING_START])
        start = max(start, count - lay.ring_n)
        ring = s[lay.ring].reshape(lay.ring_n, 17)
        now, action = self.now(), None
        for k in range(count - 1, start - 1, -1):  # the latest that has arrived (arrivals are in order)
            row = ring[k % lay.ring_n]
            if row[0] <= now:
                action = row[1:].copy()
                break
        return tuple(readings), output, action

    # ---------------------------------------------------------------- the end
    def _poll(self) -> None:
        try:
            while not self._conn.closed and self._conn.poll():
                msg = self._conn.recv()
                if msg[0] == "fault":
                    self.fault = self.fault or restore_exception(msg[1], MasterLoopFault)
                elif msg[0] == "closed":
                    self._closed_msg = msg
        except (EOFError, OSError):
            pass

    def close(self, timeout: float = 20.0) -> None:
        """Stop the loop, close the device there (safe state, torque off) and wait for the process to exit;
        raises the device's close error (a motor left enabled), if any."""
        if self._done:
            return
        try:
            self.send("stop")
        except (OSError, ValueError):
            pass
        t_end = time.perf_counter() + timeout
        while self._closed_msg is None and self.proc.is_alive() and time.perf_counter() < t_end:
            self._poll()
            if self._closed_msg is None:
                try:
                    self._conn.poll(0.05)
                except (OSError, ValueError):
                    break
        self._poll()
        error = None
        if self._closed_msg is not None:
            error = restore_exception(self._closed_msg[1], MasterLoopFault)
            self.trace = self._closed_msg[2]
        self._shutdown()
        if error is not None:
            raise error

    stop = close

    def _shutdown(self) -> None:
        """Join (or end) the process, keep the final statistics, release the shared memory and the pipe."""
        end_process(self.proc)
        if not self._done:
            self._final_stats = self.stats()
            self._done = True
            del self._buf
            self._shm.close()
            self._shm.unlink()
            self._conn.close()

    def __del__(self) -> None:
        if not getattr(self, "_done", True):
            try:
                self.close()
            except Exception:
                pass
