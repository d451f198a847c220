"""One hand's Dynamixel bus (one U2D2): start-up, the cyclic state read and goal-current write, faults, safe state.

Per hand: 8 XL330-M077 spools in current mode (cable length from multi-turn encoders, tension as goal current)
and 5 XC330-M181 gimbal joints (current mode, or current-based position mode 5). Per cycle: one sync read of
Present Current/Velocity/Position (address 126, 10 bytes; fast sync read when the motors support it) and one sync
write of Goal Current (+ Goal Position for gimbal joints in position mode). Units: m, rad, N, A."""

from __future__ import annotations

import contextlib
import dataclasses
import struct
import termios
import threading
import time

import numpy as np
from dynamixel_sdk import COMM_SUCCESS, INST_READ, GroupSyncRead, GroupSyncWrite, PacketHandler

from cdpr_gym.core.tension import tensions_to_currents
from cdpr_gym.errors import DeviceError, ValidationError
from cdpr_gym.master.device import GIMBAL_JOINTS, HandCommand, HandReading
from cdpr_gym.master.dynamixel.config import DynamixelConfig, HandConfig
from cdpr_gym.master.dynamixel.guard import WatchdogGuard
from cdpr_gym.master.dynamixel.port import Port
from cdpr_gym.master.dynamixel.protocol import (
    GIMBAL_MODEL,
    ITEMS,
    MODE_CURRENT,
    MODE_POSITION,
    MODELS,
    PULSE_RAD,
    SPOOL_MODEL,
    STATE_ADDR,
    STATE_LEN,
    STATUS_ADDR,
    STATUS_LEN,
    UNITS_PER_AMP,
    VEL_RAD_S,
    decode_hw_error,
    decode_states,
)

__all__ = ["DynamixelError", "DynamixelFault", "DynamixelHand", "BUS_ERRORS"]

#: What pyserial / termios raise when the bus itself is gone (USB unplugged, the emulator process killed).
BUS_ERRORS = (OSError, termios.error)  # serial.SerialException is an OSError


class DynamixelError(DeviceError):
    """A start-up or configuration problem on the bus; the message names the motor."""


class DynamixelFault(DeviceError):
    """The bus failed at run time; the hand is in its safe state (or, the bus lost, its motors' Bus Watchdog
    stops them). `missing`: motor ids not answering ping."""

    def __init__(self, message: str, missing: list[int] | None = None, hardware_errors: dict | None = None):
        super().__init__(message)
        self.missing = missing or []
        self.hardware_errors = hardware_errors or {}


class DynamixelHand:
    """One hand's bus (one U2D2): start-up, cyclic read/write, faults, safe state, host watchdog. read() and
    write() may be called from one control thread; a lock serialises them with the watchdog."""

    def __init__(self, hand: HandConfig, config: DynamixelConfig, gimbal_offsets: np.ndarray | None = None):
        self.hand, self.config = hand, config
        self.geometry = hand.load_geometry()  # spool radius, torque constant agree with the config (validated)
        self.offsets = (np.array([j.offset for j in hand.joints]) if gimbal_offsets is None
                        else np.asarray(gimbal_offsets, dtype=float))
        self.ids = hand.ids
        self.n_spool = len(hand.spool_ids)
        self.directions = np.array(hand.directions)
        self.joint_signs = np.array([j.sign for j in hand.joints])
        self.joint_limits = np.array([j.current_limit for j in hand.joints])
        self.spool_limit = int(round(hand.current_limit * UNITS_PER_AMP))  # current units
        self.ph = PacketHandler(2.0)
        self.port: Port | None = None
        self.current_writer: GroupSyncWrite | None = None  # made during start(); None until then
        self.gimbal_mode = hand.gimbal_mode
        self.fast = False
        self.firmware: dict[int, int] = {}
        self.hardware_errors: dict[int, list[str]] = {}
        self.counters = {"cycles": 0, "read_ok": 0, "read_failures": 0, "retries": 0, "writes": 0, "stray_replies": 0,
                         "port_busy_cleared": 0, "watchdog_trips": 0, "bus_watchdog_rearmed": 0, "goals_refused": 0,
                         "watchdog_looks": 0, "watchdog_look_failures": 0, "mode_switches": 0}
        self.fault: DynamixelFault | None = None
        self.safe = False
        self._lock = threading.RLock()
        self._failures = 0
        self._last_write = self._safe_sent = time.monotonic()
        self._stop = threading.Event()
        self._watchdog: threading.Thread | None = None
        self._last: HandReading | None = None
        self.guard: WatchdogGuard | None = None  # the spools' Bus Watchdog, once armed (see guard.py)
        self._last_goal: tuple | None = None  # (goal currents, goal positions) last sent

    # ------------------------------------------------------------------ low level
    def _clear_busy(self) -> None:
        """Reset the SDK's is_using flag left True by an interrupted transaction ("Port is in use")."""
        if self.port.is_using:
            self.port.is_using = False
            self.counters["port_busy_cleared"] += 1

    @contextlib.contextmanager
    def _patience(self, attempt: int):
        """Retry `attempt` of a one-motor transaction outside the cycle waits longer (+20, +100 ms) for a late reply."""
        self.port.slack_ms = (0.0, 20.0, 100.0)[min(attempt, 2)]
        try:
            yield
        finally:
            self.port.slack_ms = 0.0

    def _write_item(self, dxl_id: int, name: str, value: int, tries: int = 3) -> None:
        """Write one control-table item with status; DynamixelError naming the motor on failure."""
        it = ITEMS[name]
        fn = {1: self.ph.write1ByteTxRx, 2: self.ph.write2ByteTxRx, 4: self.ph.write4ByteTxRx}[it.size]
        for attempt in range(tries):
            self._clear_busy()
            with self._patience(attempt):
                result, error = fn(self.port, dxl_id, it.addr, int(value) & ((1 << (8 * it.size)) - 1))
            if result == COMM_SUCCESS and not (error & 0x7F):
                return
            time.sleep(0.002 * (attempt + 1))
        why = self.ph.getTxRxResult(result) if result != COMM_SUCCESS else self.ph.getRxPacketError(error)
        raise DynamixelError(f"{self.hand.role(dxl_id)}: writing {name} = {value} failed: {why}")

    def _read_item(self, dxl_id: int, name: str, tries: int = 3) -> int:
        """Read one control-table item (signed per the table); DynamixelError naming the motor on failure.

        The reply's length is checked: a late reply to an earlier, timed-out read must not pass as this one."""
        it = ITEMS[name]
        why = "no valid reply"
        for attempt in range(tries):
            self._clear_busy()
            tx = [0] * 14
            tx[4], tx[5], tx[7] = dxl_id, 7, INST_READ
            tx[8:12] = [it.addr & 0xFF, it.addr >> 8, it.size, 0]
            with self._patience(attempt):
                rx, result, error = self.ph.txRxPacket(self.port, tx)
            if result == COMM_SUCCESS and (rx[5] | (rx[6] << 8)) == it.size + 4 and not (error & 0x7F):
                return int.from_bytes(bytes(rx[9 : 9 + it.size]), "little", signed=it.signed)
            why = (self.ph.getTxRxResult(result) if result != COMM_SUCCESS else self.ph.getRxPacketError(error)
                   or "a reply of the wrong length (a late reply to an earlier read)")
            time.sleep(0.002 * (attempt + 1))  # let a late reply arrive; the next transmit flushes it
        raise DynamixelError(f"{self.hand.role(dxl_id)}: reading {name} failed: {why}")

    def _ping(self, dxl_id: int, tries: int = 2) -> int | None:
        """Model number, or None when the motor does not answer."""
        for attempt in range(tries):
            self._clear_busy()
            with self._patience(attempt):
                model, result, _ = self.ph.ping(self.port, dxl_id)
            if result == COMM_SUCCESS:
                return model
        return None

    # ------------------------------------------------------------------ start-up
    def start(self) -> None:
        """Open the port and commission every motor; raises DynamixelError naming the first bad motor."""
        hand = self.hand
        with self._lock:
            if self.port is None:
                self.port = Port(hand.port, self.config.latency_timer_ms)
                try:
                    opened = self.port.openPort() and self.port.setBaudRate(self.config.baudrate)
                except Exception as exc:  # pyserial raises SerialException/OSError on a bad path
                    self.port = None
                    raise DynamixelError(f"{hand.side}: cannot open {hand.port}: {exc}") from None
                if not opened:
                    self._close_port()
                    raise DynamixelError(f"{hand.side}: cannot open {hand.port} at {self.config.baudrate} baud")
            self.fault, self.safe, self._failures, self.guard = None, False, 0, None
            for dxl_id in self.ids:
                model = self._ping(dxl_id, tries=3)
                want = SPOOL_MODEL if dxl_id in hand.spool_ids else GIMBAL_MODEL
                if model is None:
                    raise DynamixelError(f"{hand.role(dxl_id)}: no answer to ping on {hand.port}")
                if model != want:
                    got = MODELS[model].name if model in MODELS else "unknown"
                    raise DynamixelError(f"{hand.role(dxl_id)}: model {model} ({got}), expected {want} "
                                         f"({MODELS[want].name})")
                self.firmware[dxl_id] = self._read_item(dxl_id, "firmware_version")
            for dxl_id in self.ids:
                self._write_item(dxl_id, "torque_enable", 0)
            gimbal_mode = MODE_POSITION if self.gimbal_mode == "position" else MODE_CURRENT
            expect = {}
            for k, dxl_id in enumerate(self.ids):
                spool = k < self.n_spool
                limit = self.spool_limit if spool else int(round(self.joint_limits[k - self.n_spool] * UNITS_PER_AMP))
                eeprom = {"return_delay_time": 0, "operating_mode": MODE_CURRENT if spool else gimbal_mode,
                          "current_limit": limit, "drive_mode": 0}
                for name, value in eeprom.items():
                    self._write_item(dxl_id, name, value)
                self._write_item(dxl_id, "bus_watchdog", 0)  # clears a tripped (-1) watchdog
                expect[dxl_id] = {**eeprom, "bus_watchdog": 0}
            self._setup_groups()
            goal, pos = self._safe_goals(), None
            if self.gimbal_mode == "position":
                pos = [self._read_item(j.id, "present_position") for j in hand.joints]
                goal[self.n_spool:] = self._gimbal_position_current()
            self._send_goals(goal, pos)
            for dxl_id in self.ids:
                self._write_item(dxl_id, "torque_enable", 1)
                expect[dxl_id]["torque_enable"] = 1
            for dxl_id, items in expect.items():
                for name, value in items.items():
                    got = self._read_item(dxl_id, name)
                    if got != value:  # once more: a late reply to an earlier read of this motor has the same
                        time.sleep(0.05)  # length and id (1-byte items) and can pass as this one's on a busy host
                        got = self._read_item(dxl_id, name)
                    if got != value:
                        raise DynamixelError(f"{hand.role(dxl_id)}: {name} reads back {got}, wrote {value}")
            self._probe_fast()
            raw = None
            for _ in range(5):
                raw = self._read_raw()
                if raw is not None:
                    break
            if raw is None:
                raise DynamixelError(f"{hand.side}: no complete state read after start-up on {hand.port}")
            self._raw_last = raw[2][: self.n_spool].copy()
            self._turns = np.zeros(self.n_spool, dtype=np.int64)  # pulses turned since start-up (multi-turn)
            self._last = self._decode(raw)
            # Bus Watchdog last: it runs from torque-on, and the read-back above is long silence for a motor
            for dxl_id in hand.spool_ids if self.config.bus_watchdog else ():
                self._write_item(dxl_id, "bus_watchdog", self.config.bus_watchdog)
                if self._read_item(dxl_id, "bus_watchdog") != self.config.bus_watchdog:
                    raise DynamixelError(f"{hand.role(dxl_id)}: bus_watchdog does not read back")
            if self.config.bus_watchdog:  # suspect: the arming writes fed one spool at a time, look at the first goal
                self.guard = WatchdogGuard(self.port, self.ph, hand.spool_ids, self.config.bus_watchdog, suspect=True)
            self._last_write = time.monotonic()
        if self._watchdog is None:
            self._stop.clear()
            self._watchdog = threading.Thread(target=self._watch, name=f"dxl-watchdog-{hand.side}", daemon=True)
            self._watchdog.start()

    def _setup_groups(self) -> None:
        self.reader = GroupSyncRead(self.port, self.ph, STATE_ADDR, STATE_LEN)
        self.status_reader = GroupSyncRead(self.port, self.ph, STATUS_ADDR, STATUS_LEN)
        self.current_writer = GroupSyncWrite(self.port, self.ph, ITEMS["goal_current"].addr, 2)
        self.position_writer = GroupSyncWrite(self.port, self.ph, ITEMS["goal_position"].addr, 4)
        for dxl_id in self.ids:
            self.reader.addParam(dxl_id)
            self.status_reader.addParam(dxl_id)
            self.current_writer.addParam(dxl_id, [0, 0])
        for j in self.hand.joints:
            self.position_writer.addParam(j.id, [0, 0, 0, 0])

    def _probe_fast(self) -> None:
        """Use fast sync read if configured on, or if 'auto' and two probes succeed."""
        mode = self.config.fast_sync_read
        self.fast = False
        if mode == "off":
            return
        ok = 0
        for _ in range(3):
            ok += self._group_read(self.reader, STATE_LEN, fast=True) is not None
        self.fast = ok >= 2 or (mode == "on" and ok > 0)
        if mode == "on" and not self.fast:
            raise DynamixelError(f"{self.hand.side}: fast sync read configured on, but the motors do not answer it")

    # ------------------------------------------------------------------ cycle
    def _group_read(self, group, length: int, fast: bool = False) -> list[bytes] | None:
        """One group sync read: each motor's `length` bytes (self.ids order), or None on failure.

        A stray status packet (a late reply to an earlier, timed-out request) can pass the SDK's checks with the
        wrong length; the SDK then raises IndexError or returns short data. Both count as a failed read.
        """
        self._clear_busy()
        t0 = time.monotonic()
        try:
            result = group.fastSyncRead() if fast else group.txRxPacket()
        except IndexError:
            self.port.is_using = False
            self.counters["stray_replies"] += 1
            return None
        if result != COMM_SUCCESS:
            return None
        chunks = [bytes(group.data_dict[i]) for i in self.ids]
        if any(len(c) != length for c in chunks):
            self.counters["stray_replies"] += 1
            return None
        if self.guard is not None:  # every motor answered: the spools heard the host after t0
            self.guard.heard(t0, time.monotonic())
        return chunks

    def _read_raw(self) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """One state read: (current mA, velocity units, position pulses), or None on failure."""
        chunks = self._group_read(self.reader, STATE_LEN, self.fast)
        if chunks is None:
            return None
        return decode_states(b"".join(chunks))

    def _decode(self, raw) -> HandReading:
        cur, vel, pos = raw
        self.currents = cur / UNITS_PER_AMP  # A, signed Present Current of every motor (spools then gimbal)
        self.velocities = vel * VEL_RAD_S  # rad/s, signed Present Velocity
        n = self.n_spool
        step = (pos[:n] - self._raw_last + 2**31) % 2**32 - 2**31  # int32 wrap-safe increment
        self._turns += step
        self._raw_last = pos[:n].copy()
        counts = self.directions * self._turns
        delta_l = counts * (PULSE_RAD * self.hand.spool_radius)
        gimbal = self.joint_signs * pos[n:] * PULSE_RAD - self.offsets
        buttons = {b: bool(gimbal[GIMBAL_JOINTS.index(j)] > above) for b, (j, above) in self.hand.pedal.items()}
        return HandReading(time.time(), delta_l, counts, gimbal, buttons, ok=True)

    def read(self) -> HandReading:
        """Latest reading; on a failed bus read the last good one with ok=False. Raises DynamixelFault."""
        if self.fault is not None:
            raise self.fault
        if self.port is None:
            raise DynamixelError(f"{self.hand.side}: read() before start() (or after close())")
        t0 = time.perf_counter()
        budget = self.config.cycle_budget_ms / 1000.0
        with self._lock, self._bus():
            if self.fault is not None:  # the watchdog thread lost the bus meanwhile
                raise self.fault
            self.counters["cycles"] += 1
            raw = self._read_raw()
            tries = 0
            while raw is None and tries < self.config.retries and time.perf_counter() - t0 < budget:
                tries += 1
                self.counters["retries"] += 1
                raw = self._read_raw()
            if raw is None:
                self.counters["read_failures"] += 1
                self._failures += 1
                if self._failures >= self.config.max_failures:
                    self._fail(f"{self._failures} consecutive failed reads")
                return dataclasses.replace(self._last, ok=False, timestamp=time.time())
            self._failures = 0
            self.counters["read_ok"] += 1
            self._last = self._decode(raw)
            if self.counters["cycles"] % self.config.status_every == 0:
                self._check_status()
            return self._last

    def _check_status(self) -> None:
        """Read Hardware Error Status and Bus Watchdog of every motor; fault on a hardware error."""
        chunks = self._group_read(self.status_reader, STATUS_LEN)
        if chunks is None:
            return  # the state read already counts bus failures
        errors, tripped = {}, []
        for k, (dxl_id, data) in enumerate(zip(self.ids, chunks, strict=True)):
            if data[0]:
                errors[dxl_id] = decode_hw_error(data[0]) or [f"0x{data[0]:02x}"]
            if k < self.n_spool and self.config.bus_watchdog and struct.unpack("b", data[28:29])[0] == -1:
                tripped.append(dxl_id)
        if tripped and not errors:  # the last goal met a tripped watchdog: re-arm, send it again, look
            self.guard.rearm(self, tripped)
            if self._last_goal is not None:
                self._send_goals(*self._last_goal)
        self.hardware_errors = errors
        if errors:
            text = "; ".join(f"{self.hand.role(i)}: {', '.join(b)}" for i, b in errors.items())
            self._fail(f"hardware error ({text}); reboot the motor (DynamixelHand.recover) after fixing the cause")

    @contextlib.contextmanager
    def _bus(self):
        """Turn the bus itself failing (termios.error, OSError from pyserial) into a DynamixelFault naming the
        hand; the port is closed, the motors left to their Bus Watchdog."""
        try:
            yield
        except BUS_ERRORS as exc:
            raise self._lost(exc) from None

    def _lost(self, exc: BaseException) -> DynamixelFault:
        """The fault of a lost bus (kept as `fault`); closes the port without another transaction."""
        if self.fault is None:
            stop = (f"the spools' Bus Watchdog stops them after {self.config.bus_watchdog * 20} ms"
                    if self.config.bus_watchdog else "no Bus Watchdog is set: cut the motor power")
            self.fault = DynamixelFault(f"{self.hand.side} hand: bus lost on {self.hand.port} "
                                        f"({type(exc).__name__}: {exc}); {stop}", list(self.ids))
        self._close_port()
        return self.fault

    def _close_port(self) -> None:
        """Close the port, ignoring a bus that is already gone."""
        if self.port is None:
            return
        with contextlib.suppress(*BUS_ERRORS, AttributeError):  # AttributeError: never opened (no serial)
            self.port.clearPort()
        self.port.is_using = False
        with contextlib.suppress(*BUS_ERRORS, AttributeError):
            self.port.closePort()
        self.port = None

    def _fail(self, why: str) -> None:
        """Safe state, ping every motor to name the missing ones, raise DynamixelFault."""
        self._apply_safe(verify=False)
        missing = [i for i in self.ids if self._ping(i, tries=4) is None]  # a loaded host can miss one reply
        names = ", ".join(self.hand.role(i) for i in missing)
        where = f"; not answering ping: {names}" if missing else "; every motor answers ping"
        self.fault = DynamixelFault(f"{self.hand.side} hand: {why}; safe state ({self.config.safe_state}) "
                                    f"applied{where}", missing, dict(self.hardware_errors))
        raise self.fault

    def _spool_goals(self, tensions: np.ndarray) -> np.ndarray:
        """Spool goal currents (signed units, int64) for tensions (N) through the core's tensions_to_currents:
        magnitude truncated toward 0, never above the spool current limit; pulling = reeling in (−direction)."""
        amps = tensions_to_currents(tensions, self.geometry, self.hand.current_limit)
        return -self.directions * np.minimum(np.trunc(amps * UNITS_PER_AMP), self.spool_limit).astype(np.int64)

    def _safe_goals(self) -> np.ndarray:
        """Goal currents (signed units) of the safe state: spools at pretension (or 0), gimbal 0."""
        goal = np.zeros(len(self.ids), dtype=np.int64)
        if self.config.safe_state == "pretension":
            goal[: self.n_spool] = self._spool_goals(np.full(self.n_spool, self.config.pretension))
        return goal

    def _gimbal_position_current(self) -> np.ndarray:
        return np.floor(np.minimum(self.hand.position_current, self.joint_limits) * UNITS_PER_AMP).astype(np.int64)

    def _sync_write(self, goal_ma, goal_pos: list[int] | None = None) -> None:
        self._clear_busy()
        for dxl_id, v in zip(self.ids, goal_ma, strict=True):
            self.current_writer.changeParam(dxl_id, list(struct.pack("<h", int(v))))
        self.current_writer.txPacket()
        if goal_pos is not None:
            self._clear_busy()
            for j, p in zip(self.hand.joints, goal_pos, strict=True):
                self.position_writer.changeParam(j.id, list(struct.pack("<i", int(p))))
            self.position_writer.txPacket()

    def _send_goals(self, goal, goal_pos: list[int] | None = None, verify: bool = True) -> None:
        """Sync write the goals; when they may have met a tripped Bus Watchdog, WatchdogGuard.confirm looks,
        re-arms and sends them again (a refused goal never passes silently: guard.py)."""
        self._sync_write(goal, goal_pos)
        self._last_goal = (goal, goal_pos)
        if self.guard is not None:
            self.guard.sent(time.monotonic())
            if verify and self.fault is None:
                self.guard.confirm(self, goal, goal_pos)

    def _apply_safe(self, verify: bool = True) -> None:
        self._send_goals(self._safe_goals(), verify=verify)
        self.safe = True

    def command_currents(self, cmd: HandCommand) -> tuple[list[int], list[int] | None]:
        """The goal currents (signed units of 1 mA, spools then gimbal) and gimbal goal positions (pulses) for `cmd`.

        Spools: tensions_to_currents's rule (non-finite: NaN, −inf → f_min, +inf → f_max; never pushing, never
        above the limit). Position mode without gimbal_goal holds the last read joint angles; current mode without
        gimbal_current: 0.
        """
        n = self.n_spool
        tensions = np.asarray(cmd.tensions, dtype=float)
        if tensions.shape != (n,):
            raise ValidationError(f"{self.hand.side}: tensions: expected ({n},), got {tensions.shape}")
        goal = self._spool_goals(tensions).tolist() + [0] * len(self.hand.joints)
        if cmd.gimbal_mode == "position":
            goal[n:] = self._gimbal_position_current().tolist()
            target = self._last.gimbal if cmd.gimbal_goal is None else self._checked_goal(cmd.gimbal_goal)
            pulses = self.joint_signs * (target + self.offsets) / PULSE_RAD
            return goal, [int(round(p)) for p in pulses]
        gc = np.zeros(5) if cmd.gimbal_current is None else np.nan_to_num(np.asarray(cmd.gimbal_current, float))
        gc = np.clip(gc, -self.joint_limits, self.joint_limits)
        goal[n:] = (self.joint_signs * np.trunc(gc * UNITS_PER_AMP)).astype(int).tolist()
        return goal, None

    def _checked_goal(self, gimbal_goal) -> np.ndarray:
        """Position-mode joint goals (5,) rad, refused (ValidationError naming the joint) when not finite or
        outside the joint's configured range."""
        goal = np.asarray(gimbal_goal, dtype=float)
        if goal.shape != (len(self.hand.joints),):
            raise ValidationError(f"{self.hand.side}: gimbal_goal: expected ({len(self.hand.joints)},) rad, "
                                  f"got shape {goal.shape}")
        for j, q in zip(self.hand.joints, goal.tolist(), strict=True):
            lo, hi = j.range
            if not lo <= q <= hi:  # NaN fails too
                raise ValidationError(f"{self.hand.side} gimbal {j.name}: position goal {q} rad outside its "
                                      f"range [{lo}, {hi}] rad (hands.{self.hand.side}.gimbal.joints.{j.name}.range)")
        return goal

    def write(self, cmd: HandCommand) -> None:
        """Send `cmd`: tensions → spool goal currents (never negative pull, never above the limit)."""
        if self.fault is not None:
            raise self.fault
        if self.port is None:
            raise DynamixelError(f"{self.hand.side}: write() before start() (or after close())")
        if cmd.gimbal_mode not in ("current", "position"):
            raise ValidationError(f"{self.hand.side}: gimbal_mode: expected current or position, "
                                  f"got {cmd.gimbal_mode!r}")
        goal, pos = self.command_currents(cmd)
        with self._lock, self._bus():
            if self.fault is not None:  # the watchdog thread lost the bus meanwhile
                raise self.fault
            if cmd.gimbal_mode != self.gimbal_mode:
                self._switch_gimbal_mode(cmd.gimbal_mode)
            self._send_goals(goal, pos)
            self.counters["writes"] += 1
            self._last_write = time.monotonic()
            self.safe = False

    def _switch_gimbal_mode(self, mode: str) -> None:
        """Torque off → Operating Mode → re-write Goal Current (+ hold Goal Position) → torque on."""
        joints = self.hand.joints
        for j in joints:
            self._write_item(j.id, "torque_enable", 0)
        for k, j in enumerate(joints):
            self._write_item(j.id, "operating_mode", MODE_POSITION if mode == "position" else MODE_CURRENT)
            if mode == "position":
                self._write_item(j.id, "goal_current", int(self._gimbal_position_current()[k]))
                self._write_item(j.id, "goal_position", self._read_item(j.id, "present_position"))
            else:
                self._write_item(j.id, "goal_current", 0)
        for j in joints:
            self._write_item(j.id, "torque_enable", 1)
        self.gimbal_mode = mode
        self.counters["mode_switches"] += 1

    # ------------------------------------------------------------------ watchdog, shutdown
    def _watch(self) -> None:
        """Host watchdog: no write() for host_watchdog_ms → safe state, re-sent every half period while stalled.

        After a fault (write() refused) it keeps re-sending the safe state, which also feeds the bus watchdog.
        """
        period = self.config.host_watchdog_ms / 1000.0
        stalled = False
        while not self._stop.wait(min(0.01, period / 5)):
            if self.port is None:
                continue
            late = time.monotonic() - self._last_write > period
            if late and (not stalled or time.monotonic() - self._safe_sent > period / 2):
                with self._lock:
                    if self.port is None:
                        continue
                    if time.monotonic() - self._last_write > period:
                        try:
                            self._apply_safe()
                        except BUS_ERRORS as exc:  # the bus is gone: the fault is kept, the watchdog ends
                            self._lost(exc)
                            return
                        except DynamixelFault:  # kept in `fault` (write() raises it); the safe state goes on
                            pass
                        self._safe_sent = time.monotonic()
                        if not stalled:
                            self.counters["watchdog_trips"] += 1
                        stalled = True
            elif not late:
                stalled = False

    def recover(self) -> None:
        """Reboot every motor (clears hardware errors) and commission again; only after fixing the cause."""
        with self._lock:
            for dxl_id in self.ids:
                self._clear_busy()
                self.ph.reboot(self.port, dxl_id)
            time.sleep(0.1)
            self.start()

    def _torque_off(self, rounds: int) -> list[int]:
        """Torque Enable 0 on every motor, verified by reading it back, up to `rounds` times per motor; the ids
        that answered but still read enabled after that (a motor that never answers is off the bus: the fault
        names it)."""
        addr = ITEMS["torque_enable"].addr
        pending, answered = list(self.ids), set()
        for k in range(rounds):
            for dxl_id in list(pending):
                self._clear_busy()
                self.ph.write1ByteTxRx(self.port, dxl_id, addr, 0)
                with contextlib.suppress(DynamixelError):
                    enabled = self._read_item(dxl_id, "torque_enable", tries=2)
                    answered.add(dxl_id)
                    if enabled == 0:
                        pending.remove(dxl_id)
                if k >= 2 and dxl_id not in answered:  # silent for three rounds: not on the bus
                    pending.remove(dxl_id)
            if not pending:
                break
        return [i for i in pending if i in answered]

    def close(self, rounds: int = 10) -> None:
        """Safe state, torque off on every motor (retried and verified by reading Torque Enable back, `rounds`
        tries per motor), stop the watchdog, close the port. Raises DynamixelError naming the motors still
        enabled; a lost bus closes quietly (its fault stays in `fault`)."""
        self._stop.set()
        if self._watchdog is not None:
            self._watchdog.join(timeout=1.0)
            self._watchdog = None
        if self.port is None:
            return
        enabled: list[int] = []
        with self._lock:
            try:
                if self.current_writer is not None:  # start() got far enough to have goal writers
                    self._apply_safe(verify=False)
                enabled = self._torque_off(rounds)
            except BUS_ERRORS as exc:
                self._lost(exc)
            finally:
                self._close_port()
        if enabled:
            names = ", ".join(self.hand.role(i) for i in enabled)
            raise DynamixelError(f"{names}: torque still enabled after {rounds} tries to switch it off; cut the "
                                 "motor power")
