"""The Dynamixel Protocol 2.0 bus emulator: XL330-M077 / XC330-M181 control tables served on a pty.

Each motor's control table is an EmulatedMotor (cdpr_gym.testbench.control_table). Only the far end of the tty is
emulated: a client opens `Emulator.port` with the real dynamixel-sdk/pyserial.
Served: PING (incl. broadcast), READ, WRITE, SYNC_READ, SYNC_WRITE, FAST_SYNC_READ, BULK_READ, FAST_BULK_READ,
BULK_WRITE, REBOOT, CLEAR; status return level, return delay time, EEPROM lock while torque is
on, error bits (alert on hardware error), bus watchdog (judged by when bytes arrive), mode-switch side effects,
fault injection.

The motors' physics is a pluggable `Plant` (cdpr_gym.testbench.motor; default `MotorPlant`). Run the bus in-process
on a thread (`Emulator(config).start_thread()` → pty path) or as a process (`cdpr hw emulate --config PATH`, or
`EmulatorProcess(config)`): the process prints the pty path on its first stdout line, then serves until killed;
it takes JSON control commands one per stdin line and answers each with one JSON stdout line (see
`Emulator.control`).
"""

from __future__ import annotations

import dataclasses
import json
import os
import random
import select
import struct
import subprocess
import sys
import tempfile
import threading
import time
import tty
from pathlib import Path

import numpy as np
import yaml

from cdpr_gym.config import load_yaml
from cdpr_gym.errors import ConfigError, DeviceError
from cdpr_gym.master.dynamixel.protocol import (
    ALERT_BIT,
    BROADCAST_ID,
    GIMBAL_MODEL,
    ITEMS,
    MODE_CURRENT,
    MODE_POSITION,
    MODELS,
    PULSE_RAD,
    SPOOL_MODEL,
    TABLE_SIZE,
    UNITS_PER_AMP,
    VEL_RAD_S,
    Err,
    Inst,
    Packet,
    PacketParser,
    build_fast_status,
    build_status,
)
from cdpr_gym.testbench.control_table import NAME_BY_ADDR, PRESENT, TICK, EmulatedMotor
from cdpr_gym.testbench.motor import MotorPlant, Plant

__all__ = ["EmulatorConfig", "Emulator", "EmulatorProcess", "serve_process"]


# ------------------------------------------------------------------------------------------------- config
@dataclasses.dataclass
class EmulatorConfig:
    """Emulated bus: motors {id: model number}, fast sync read support, physics step (s), faults, RNG seed.

    Faults: drop_rate (an instruction packet is lost: no effect, no reply), corrupt_rate (a reply's CRC is damaged),
    latency_ms (added before each reply), missing (ids that never answer), hardware_error {id: status bits}.
    """

    motors: dict[int, int]
    fast_sync_read: bool = True
    physics_dt: float = 0.001
    seed: int = 0
    drop_rate: float = 0.0
    corrupt_rate: float = 0.0
    latency_ms: float = 0.0
    missing: set[int] = dataclasses.field(default_factory=set)
    hardware_error: dict[int, int] = dataclasses.field(default_factory=dict)

    @classmethod
    def from_dict(cls, data: dict) -> EmulatorConfig:
        """Build from a plain dict (YAML); errors name the field."""
        if not isinstance(data, dict):
            raise ConfigError(f"emulator: expected a mapping, got {type(data).__name__}")
        known = {"motors", "fast_sync_read", "physics_dt", "seed", "faults"}
        for key in data:
            if key not in known:
                raise ConfigError(f"emulator.{key}: unknown field (known: {', '.join(sorted(known))})")
        motors: dict[int, int] = {}
        entries = data.get("motors")
        if not isinstance(entries, list) or not entries:
            raise ConfigError("emulator.motors: expected a non-empty list of {id, model}")
        names = {m.name: n for n, m in MODELS.items()}
        for k, entry in enumerate(entries):
            f = f"emulator.motors[{k}]"
            if not isinstance(entry, dict) or "id" not in entry or "model" not in entry:
                raise ConfigError(f"{f}: expected {{id, model}}, got {entry!r}")
            dxl_id, model = entry["id"], entry["model"]
            if not isinstance(dxl_id, int) or not 0 <= dxl_id <= 252 or dxl_id in motors:
                raise ConfigError(f"{f}.id: expected a unique integer 0..252, got {dxl_id!r}")
            model = names.get(model, model)
            if model not in MODELS:
                raise ConfigError(f"{f}.model: unknown model {entry['model']!r} (known: {sorted(names)})")
            motors[dxl_id] = model
        faults = data.get("faults") or {}
        if not isinstance(faults, dict):
            raise ConfigError("emulator.faults: expected a mapping")
        cfg = cls(motors=motors, fast_sync_read=bool(data.get("fast_sync_read", True)),
                  physics_dt=float(data.get("physics_dt", 0.001)), seed=int(data.get("seed", 0)))
        for key, value in faults.items():
            f = f"emulator.faults.{key}"
            if key in ("drop_rate", "corrupt_rate"):
                if not isinstance(value, (int, float)) or not 0 <= value <= 1:
                    raise ConfigError(f"{f}: expected a rate in [0, 1], got {value!r}")
                setattr(cfg, key, float(value))
            elif key == "latency_ms":
                if not isinstance(value, (int, float)) or value < 0:
                    raise ConfigError(f"{f}: expected ms >= 0, got {value!r}")
                cfg.latency_ms = float(value)
            elif key == "missing":
                cfg.missing = {int(i) for i in value}
            elif key == "hardware_error":
                cfg.hardware_error = {int(i): int(bits) for i, bits in dict(value).items()}
            else:
                raise ConfigError(f"{f}: unknown fault (known: corrupt_rate, drop_rate, hardware_error, "
                                  "latency_ms, missing)")
        return cfg

    @classmethod
    def from_yaml(cls, path: str | Path) -> EmulatorConfig:
        """Load an emulator YAML file."""
        return cls.from_dict(load_yaml(path))

    @classmethod
    def default(cls) -> EmulatorConfig:
        """One hand of the shipped device: 8 XL330-M077 spools (ids 1..8), 5 XC330-M181 gimbal (ids 9..13)."""
        return cls(motors={**dict.fromkeys(range(1, 9), SPOOL_MODEL), **dict.fromkeys(range(9, 14), GIMBAL_MODEL)})


# ----------------------------------------------------------------------------------------------- emulator
class Emulator:
    """The emulated bus on a pty: motors by id, a plant, fault injection, counters."""

    def __init__(self, config: EmulatorConfig | dict | None = None, plant: Plant | None = None):
        if config is None:
            config = EmulatorConfig.default()
        elif isinstance(config, dict):
            config = EmulatorConfig.from_dict(config)
        self.config = config
        self.motors = {i: EmulatedMotor(i, m) for i, m in sorted(config.motors.items())}
        self.ids = list(self.motors)  # plant order (initial ids)
        self.plant = plant if plant is not None else MotorPlant([config.motors[i] for i in self.ids])
        self.rng = random.Random(config.seed)
        self.parser = PacketParser()
        self.stats = {"packets": 0, "replies": 0, "dropped": 0, "corrupted": 0, "sync_writes": 0,
                      "rejected_writes": 0, "overflow": 0}
        self.max_goal_current = {i: 0 for i in self.ids}  # largest |Goal Current| accepted, mA
        self.log: list[list] = []  # unicast/bulk writes: [id, item name, value, error]
        self.prepend = b""  # bytes sent just before the next reply (garbage, a stray packet)
        for i, bits in config.hardware_error.items():
            self._hardware_error(i, bits)
        self.master_fd, self.slave_fd = os.openpty()
        tty.setraw(self.slave_fd)
        os.set_blocking(self.master_fd, False)  # a reply to a client that stopped reading must not block
        self.port = os.ttyname(self.slave_fd)
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        # _heard: the instant by which the bytes being served had arrived
        self._last = self._heard = self._tripped_check = time.perf_counter()
        for m in self.motors.values():
            m.heard_at = self._heard
        self._inputs: list = []  # per plant motor: its goals as last read from its table (see _step_physics)
        self._step_physics()

    # ------------------------------------------------------------------ physics
    def _step_physics(self) -> None:
        """Advance the plant by the wall time since the last step: the motors' goals in, present values out.

        A motor's goals are read from its table only when it changed (`version`); the outputs are written in two
        packs per motor (this runs at every wake-up of the bus, ~1 kHz)."""
        now = time.perf_counter()
        dt, self._last = min(now - self._last, 0.05), now
        ms = [self.motors.get(i) for i in self.ids]
        n = len(ms)
        cache = self._inputs
        if len(cache) != n:
            cache[:] = [None] * n
        goal_current, goal_pos = np.zeros(n), np.zeros(n)
        mode, torque = np.zeros(n, dtype=int), np.zeros(n, dtype=bool)
        for k, m in enumerate(ms):
            if m is None:
                continue
            c = cache[k]
            if c is None or c[0] is not m or c[1] != m.version:
                mk = m.get("operating_mode")
                tripped = m.get("bus_watchdog") == -1
                if mk == MODE_CURRENT:
                    gc = 0.0 if tripped else m.get("goal_current") / UNITS_PER_AMP
                else:
                    bound = abs(m.get("goal_current")) if mk == MODE_POSITION else m.get("current_limit")
                    gc = bound / UNITS_PER_AMP
                offset = m.get("homing_offset") + m.turn_offset
                gp = ((m.get("present_position") if tripped and mk != MODE_CURRENT else m.get("goal_position"))
                      - offset) * PULSE_RAD
                c = cache[k] = (m, m.version, mk, bool(m.get("torque_enable")), gc, gp, offset,
                                m.get("bus_watchdog"), tripped and mk != MODE_CURRENT)
                if c[8]:  # holds the present position, which the step changes: read again next time
                    cache[k] = None
            _, _, mode[k], torque[k], goal_current[k], goal_pos[k], m.offset, _, _ = c
        pos, vel, cur = self.plant.step(dt, goal_current, mode, goal_pos, torque)
        tick = int(now * 1000) % 32768
        offsets = np.array([0 if m is None else m.offset for m in ms], dtype=np.int64)
        pulses = (np.rint(np.asarray(pos, float) / PULSE_RAD).astype(np.int64) + offsets) & 0xFFFFFFFF
        velocity = np.rint(np.asarray(vel, float) / VEL_RAD_S).astype(np.int64)
        current = np.clip(np.rint(np.asarray(cur, float) * UNITS_PER_AMP), -32768, 32767).astype(np.int64) & 0xFFFF
        (tick_addr, tick_pack), (present_addr, present_pack) = TICK, PRESENT
        for m, p, v, c in zip(ms, pulses.tolist(), velocity.tolist(), current.tolist(), strict=True):
            if m is None:
                continue
            tick_pack.pack_into(m.table, tick_addr, tick, int(abs(v) > m.get("moving_threshold")))
            present_pack.pack_into(m.table, present_addr, c, v & 0xFFFFFFFF, p)

    def _trip_silent(self, quiet: float) -> None:
        """Bus Watchdog, judged by when bytes arrive: at `quiet` (perf_counter s) the pty held no unread byte, so
        a motor last heard at `heard_at` had been silent at least quiet − heard_at; past Bus Watchdog × 20 ms with
        torque on, its watchdog trips (−1: goals refused until it is written 0). The serving thread's own
        scheduling never counts as silence: bytes that waited while it was starved were sent before it looked.
        Looked at every 5 ms at most (the firmware's watchdog counts in 20 ms units)."""
        if quiet - self._tripped_check < 0.005:
            return
        self._tripped_check = quiet
        for m in self.motors.values():
            wd = m.get("bus_watchdog")
            if wd > 0 and quiet - m.heard_at > wd * 0.020 and m.get("torque_enable"):
                m.set("bus_watchdog", -1)

    def _drain(self) -> tuple[bytes, float]:
        """Every byte waiting on the pty, and the instant (perf_counter s) just before the read that found it
        empty: every byte that arrived before then has been read."""
        chunks = []
        while True:
            quiet = time.perf_counter()
            try:
                chunk = os.read(self.master_fd, 65536)
            except OSError:  # BlockingIOError (nothing more) or EIO (no client has the pty open)
                chunk = b""
            if not chunk:
                return b"".join(chunks), quiet
            chunks.append(chunk)

    def _hardware_error(self, dxl_id: int, bits: int) -> None:
        m = self.motors[dxl_id]
        m.set("hardware_error_status", bits)
        if bits & m.get("shutdown"):
            m.set("torque_enable", 0)

    # ------------------------------------------------------------------ packets
    def _alive(self, dxl_id: int) -> EmulatedMotor | None:
        """The motor if it is on the bus (present, not missing); it heard the packet."""
        m = self.motors.get(dxl_id)
        if m is None or dxl_id in self.config.missing:
            return None
        m.heard_at = self._heard
        return m

    def _status(self, m: EmulatedMotor, error: int, params: bytes = b"") -> bytes:
        if m.get("hardware_error_status"):
            error |= ALERT_BIT
        pkt = build_status(m.id, error, params)
        return self._maybe_corrupt(pkt)

    def _maybe_corrupt(self, pkt: bytes) -> bytes:
        if self.config.corrupt_rate and self.rng.random() < self.config.corrupt_rate:
            self.stats["corrupted"] += 1
            pkt = pkt[:-1] + bytes([pkt[-1] ^ 0x5A])
        return pkt

    def _send(self, m: EmulatedMotor | None, pkt: bytes) -> None:
        delay = (m.get("return_delay_time") * 2e-6 if m is not None else 0.0) + self.config.latency_ms / 1000.0
        if delay > 0:
            time.sleep(delay)
        pkt, self.prepend = self.prepend + pkt, b""
        try:
            sent = os.write(self.master_fd, pkt)
        except BlockingIOError:  # nobody reads the pty and its buffer is full: the reply is lost
            sent = 0
        if sent < len(pkt):
            self.stats["overflow"] += 1
        self.stats["replies"] += 1

    def _reply_level(self, m: EmulatedMotor, inst: int) -> bool:
        level = m.get("status_return_level")
        return inst == Inst.PING or level == 2 or (level == 1 and inst in (Inst.READ, Inst.SYNC_READ, Inst.BULK_READ))

    def _write(self, m: EmulatedMotor, addr: int, data: bytes, logged: bool = True) -> int:
        error = m.write(addr, data)
        if error:
            self.stats["rejected_writes"] += 1
        elif addr <= ITEMS["goal_current"].addr < addr + len(data):
            self.max_goal_current[m.id] = max(self.max_goal_current.get(m.id, 0), abs(m.get("goal_current")))
        if logged and len(self.log) < 20000:
            name = NAME_BY_ADDR.get(addr, str(addr))
            self.log.append([m.id, name, int.from_bytes(data, "little", signed=True), error])
        return error

    def _read(self, m: EmulatedMotor, addr: int, length: int) -> tuple[int, bytes]:
        if length == 0 or addr + length > TABLE_SIZE:
            return Err.ACCESS, b""
        return 0, bytes(m.table[addr : addr + length])

    def handle(self, pkt: Packet) -> None:
        """Serve one instruction packet (lost on the wire at drop_rate: no motor hears it)."""
        self.stats["packets"] += 1
        if self.config.drop_rate and self.rng.random() < self.config.drop_rate:
            self.stats["dropped"] += 1
            return
        inst, p = pkt.inst, pkt.params
        if inst in (Inst.SYNC_READ, Inst.FAST_SYNC_READ):
            addr, length = struct.unpack_from("<HH", p)
            self._group_read(inst == Inst.FAST_SYNC_READ, [(i, addr, length) for i in p[4:]])
        elif inst in (Inst.BULK_READ, Inst.FAST_BULK_READ):
            req = [struct.unpack_from("<BHH", p, k) for k in range(0, len(p) - 4, 5)]
            self._group_read(inst == Inst.FAST_BULK_READ, req)
        elif inst == Inst.SYNC_WRITE:
            addr, length = struct.unpack_from("<HH", p)
            self.stats["sync_writes"] += 1
            for k in range(4, len(p) - length, length + 1):
                m = self._alive(p[k])
                if m is not None:
                    self._write(m, addr, p[k + 1 : k + 1 + length], logged=False)
        elif inst == Inst.BULK_WRITE:
            k = 0
            while k + 5 <= len(p):
                dxl_id, addr, length = struct.unpack_from("<BHH", p, k)
                m = self._alive(dxl_id)
                if m is not None:
                    self._write(m, addr, p[k + 5 : k + 5 + length])
                k += 5 + length
        elif pkt.id == BROADCAST_ID:
            for dxl_id in list(self.motors):
                m = self._alive(dxl_id)
                if m is not None:
                    reply = self._unicast(m, inst, p)
                    if inst == Inst.PING and reply is not None:
                        self._send(m, reply)
        else:
            m = self._alive(pkt.id)
            if m is not None:
                reply = self._unicast(m, inst, p)
                if reply is not None and self._reply_level(m, inst):
                    self._send(m, reply)

    def _unicast(self, m: EmulatedMotor, inst: int, p: bytes) -> bytes | None:
        """Execute a single-motor instruction; its status packet."""
        if inst == Inst.PING:
            return self._status(m, 0, struct.pack("<HB", m.get("model_number"), m.get("firmware_version")))
        if inst == Inst.READ:
            if len(p) != 4:
                return self._status(m, Err.DATA_LENGTH)
            error, data = self._read(m, *struct.unpack("<HH", p))
            return self._status(m, error, data)
        if inst == Inst.WRITE:
            if len(p) < 3:
                return self._status(m, Err.DATA_LENGTH)
            old_id = m.id
            error = self._write(m, p[0] | (p[1] << 8), p[2:])
            if m.id != old_id:
                self.motors[m.id] = self.motors.pop(old_id)
            return self._status(m, error)
        if inst == Inst.REBOOT:
            reply = self._status(m, 0)
            m.reset_ram()
            self._step_physics()
            m.one_turn_reset()
            self._step_physics()
            return reply
        if inst == Inst.CLEAR:
            if p != bytes([0x01, 0x44, 0x58, 0x4C, 0x22]) or m.get("moving"):
                return self._status(m, Err.RESULT_FAIL)
            m.one_turn_reset()
            return self._status(m, 0)
        return self._status(m, Err.INSTRUCTION)

    def _group_read(self, fast: bool, requests: list[tuple[int, int, int]]) -> None:
        """Sync/bulk read: one status per motor in order; fast: one 0xFE packet, cut at the first silent motor."""
        if fast and not self.config.fast_sync_read:
            return
        blocks = []
        for dxl_id, addr, length in requests:
            m = self._alive(dxl_id)
            if m is None or not self._reply_level(m, Inst.SYNC_READ):
                if fast:
                    break
                continue
            error, data = self._read(m, addr, length)
            if m.get("hardware_error_status"):
                error |= ALERT_BIT
            if fast:
                blocks.append((error, m.id, data))
            else:
                self._send(m, self._status(m, error, data))
        if fast and blocks:
            pkt = build_fast_status(blocks, sum(length + 4 for _, _, length in requests))
            self._send(self.motors[blocks[0][1]], self._maybe_corrupt(pkt))

    # ------------------------------------------------------------------ control side channel
    def control(self, cmd: str, **kw) -> dict:
        """Run a control command `cmd` with keyword arguments; a JSON-safe answer.

        state: per-motor items + stats + max_goal_current. log: the write log (and clear=True empties it).
        set_position {id, position}: put a motor's Present Position (pulses) there, at rest.
        fault {id?, missing?, hardware_error?, drop_rate?, corrupt_rate?, latency_ms?, prepend?}: change faults
        live; prepend (hex) is sent once, just before the next reply (garbage, a stray status packet).
        """
        with self._lock:
            name = cmd
            if name == "state":
                items = ("torque_enable", "operating_mode", "drive_mode", "return_delay_time", "current_limit",
                         "goal_current", "goal_position", "present_current", "present_velocity", "present_position",
                         "bus_watchdog", "hardware_error_status", "status_return_level")
                motors = {str(i): {n: m.get(n) for n in items} for i, m in self.motors.items()}
                return {"motors": motors, "stats": dict(self.stats),
                        "max_goal_current": {str(k): v for k, v in self.max_goal_current.items()},
                        "crc_errors": self.parser.crc_errors}
            if name == "log":
                out = {"log": list(self.log)}
                if kw.get("clear"):
                    self.log.clear()
                return out
            if name == "set_position":
                m = self.motors[int(kw["id"])]
                offset = m.get("homing_offset") + m.turn_offset
                self.plant.set_position(self.ids.index(int(kw["id"])), (int(kw["position"]) - offset) * PULSE_RAD)
                self._step_physics()
                return {"ok": True}
            if name == "fault":
                dxl_id = kw.get("id")
                if "missing" in kw:
                    (self.config.missing.add if kw["missing"] else self.config.missing.discard)(int(dxl_id))
                if "hardware_error" in kw:
                    self._hardware_error(int(dxl_id), int(kw["hardware_error"]))
                for key in ("drop_rate", "corrupt_rate", "latency_ms"):
                    if key in kw:
                        setattr(self.config, key, float(kw[key]))
                if "prepend" in kw:
                    self.prepend = bytes.fromhex(kw["prepend"])
                return {"ok": True}
            return {"error": f"unknown command {name!r}"}

    # ------------------------------------------------------------------ serving
    def serve(self, control_fd: int | None = None) -> None:
        """Serve until stop(); with control_fd, also read JSON control lines there and answer on stdout."""
        fds = [self.master_fd] + ([control_fd] if control_fd is not None else [])
        line = b""
        while not self._stop.is_set():
            ready, _, _ = select.select(fds, [], [], self.config.physics_dt)
            with self._lock:
                data, quiet = self._drain()
                self._step_physics()
                self._heard = time.perf_counter()  # these bytes arrived by now (and after the last quiet instant)
                for pkt in self.parser.feed(data):
                    self.handle(pkt)
                self._trip_silent(quiet)
            if control_fd is not None and control_fd in ready:
                chunk = os.read(control_fd, 65536)
                if not chunk:
                    fds.remove(control_fd)
                    control_fd = None
                    continue
                line += chunk
                while b"\n" in line:
                    text, line = line.split(b"\n", 1)
                    if text.strip():
                        try:
                            answer = self.control(**json.loads(text))
                        except Exception as exc:  # a bad command must not stop the bus
                            answer = {"error": f"{type(exc).__name__}: {exc}"}
                        sys.stdout.write(json.dumps(answer) + "\n")
                        sys.stdout.flush()

    def start_thread(self) -> str:
        """Serve on a daemon thread; the pty path to open."""
        self._thread = threading.Thread(target=self.serve, name="dxl-emulator", daemon=True)
        self._thread.start()
        return self.port

    def stop(self) -> None:
        """Stop serving and close the pty."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        for fd in (self.master_fd, self.slave_fd):
            try:
                os.close(fd)
            except OSError:
                pass


class EmulatorProcess:
    """The emulator in a child process: `.port` is its pty, `.control(cmd)` talks to it, `.close()` ends it."""

    def __init__(self, config: EmulatorConfig | dict | None = None, config_path: str | Path | None = None):
        args = [sys.executable, "-m", "cdpr_gym.cli", "hw", "emulate"]
        self._tmp = None
        if config_path is None and config is not None:
            data = config if isinstance(config, dict) else _config_to_dict(config)
            self._tmp = tempfile.NamedTemporaryFile("w", suffix=".yaml", delete=False)
            yaml.safe_dump(data, self._tmp)
            self._tmp.close()
            config_path = self._tmp.name
        if config_path is not None:
            args += ["--config", str(config_path)]
        self.proc = subprocess.Popen(args, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, bufsize=1)
        self.port = self.proc.stdout.readline().strip()
        if not self.port:
            self.proc.wait(timeout=5)
            raise DeviceError(f"emulator process exited ({self.proc.returncode}) without a pty path")

    def control(self, cmd: str, **kw) -> dict:
        """Send one control command, e.g. control("fault", id=3, missing=True); its answer (see Emulator.control)."""
        self.proc.stdin.write(json.dumps({"cmd": cmd, **kw}) + "\n")
        self.proc.stdin.flush()
        return json.loads(self.proc.stdout.readline())

    def close(self) -> None:
        """Terminate the process."""
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        if self._tmp is not None:
            os.unlink(self._tmp.name)

    def __enter__(self) -> EmulatorProcess:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _config_to_dict(cfg: EmulatorConfig) -> dict:
    return {
        "motors": [{"id": i, "model": m} for i, m in cfg.motors.items()],
        "fast_sync_read": cfg.fast_sync_read,
        "physics_dt": cfg.physics_dt,
        "seed": cfg.seed,
        "faults": {"drop_rate": cfg.drop_rate, "corrupt_rate": cfg.corrupt_rate, "latency_ms": cfg.latency_ms,
                   "missing": sorted(cfg.missing), "hardware_error": dict(cfg.hardware_error)},
    }


def serve_process(cfg: EmulatorConfig) -> int:
    """Print the pty path, then serve (stdin JSON control) until killed."""
    emu = Emulator(cfg)
    print(emu.port, flush=True)
    try:
        emu.serve(control_fd=sys.stdin.fileno())
    except KeyboardInterrupt:
        pass
    finally:
        emu.stop()
    return 0
