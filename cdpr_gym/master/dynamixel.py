"""The real master on Dynamixel motors (Protocol 2.0, dynamixel-sdk 4.x): one U2D2 bus per hand.

Per hand: 8 XL330-M077 spools in current mode (cable length from multi-turn encoders, tension as goal current)
and 5 XC330-M181 gimbal joints (current mode, or current-based position mode 5). Per cycle and bus: one sync
read of Present Current/Velocity/Position (address 126, 10 bytes; fast sync read when the motors support it)
and one sync write of Goal Current (+ Goal Position for gimbal joints in position mode).

`DynamixelMaster(config)` implements `MasterDevice`; `DynamixelHand` is one bus. Units: m, rad, N, A.
"""

from __future__ import annotations

import dataclasses
import math
import select
import struct
import threading
import time
import warnings
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import yaml
from dynamixel_sdk import (
    COMM_SUCCESS,
    INST_READ,
    GroupSyncRead,
    GroupSyncWrite,
    PacketHandler,
    PortHandler,
)

from cdpr_gym.core.geometry import CdprGeometry, ConfigError
from cdpr_gym.core.tension import tensions_to_currents
from cdpr_gym.master.device import GIMBAL_JOINTS, PEDAL_BUTTONS, HandCommand, HandReading
from cdpr_gym.master.protocol import ITEMS, MODELS, STATE_ADDR, STATE_LEN, decode_hw_error

__all__ = [
    "DynamixelConfig",
    "HandConfig",
    "JointConfig",
    "HandCalibration",
    "DynamixelError",
    "DynamixelFault",
    "DynamixelHand",
    "DynamixelMaster",
    "load_calibration",
    "save_calibration",
]

SPOOL_MODEL = 1190  # XL330-M077
GIMBAL_MODEL = 1230  # XC330-M181
PULSES_PER_REV = 4096
MODE_CURRENT = 0
MODE_POSITION = 5  # current-based position: multi-turn, Goal Current bounds the effort
_VEL_RAD_S = 0.229 * 2.0 * math.pi / 60.0  # rad/s per Present Velocity unit
_STATUS_ADDR, _STATUS_LEN = 70, 29  # Hardware Error Status (70) .. Bus Watchdog (98)
_STATE = np.dtype([("current", "<i2"), ("velocity", "<i4"), ("position", "<i4")])  # the 10-byte block at 126


# ================================================================================================ config
@dataclasses.dataclass(frozen=True)
class JointConfig:
    """A gimbal joint: motor id, sign (+1/-1), zero offset rad, current limit A."""

    name: str
    id: int
    sign: int
    offset: float
    current_limit: float


@dataclasses.dataclass(frozen=True)
class HandConfig:
    """One hand's bus: port, geometry (side name or YAML path), spools, gimbal joints, pedal mapping.

    directions (8,): +1 when positive motor rotation pays the cable out. spool_radius m, torque_constant N·m/A,
    current_limit A (spools). gimbal_mode: start-up 'current' | 'position'; position_current A: the current bound
    in position mode. pedal: button -> (joint name, threshold rad): pressed while that joint's angle is above it.
    """

    side: str
    port: str
    geometry: str
    spool_ids: tuple[int, ...]
    directions: tuple[int, ...]
    spool_radius: float
    torque_constant: float
    current_limit: float
    gimbal_mode: str
    position_current: float
    joints: tuple[JointConfig, ...]
    pedal: dict

    @property
    def ids(self) -> list[int]:
        """All motor ids: spools then gimbal joints."""
        return list(self.spool_ids) + [j.id for j in self.joints]

    def role(self, dxl_id: int) -> str:
        """A motor's name for messages, e.g. 'left spool 3 (id 3)'."""
        if dxl_id in self.spool_ids:
            return f"{self.side} spool {self.spool_ids.index(dxl_id) + 1} (id {dxl_id})"
        name = next(j.name for j in self.joints if j.id == dxl_id)
        return f"{self.side} gimbal {name} (id {dxl_id})"

    def load_geometry(self) -> CdprGeometry:
        """The hand's CdprGeometry."""
        return _geometry(self.geometry)


@dataclasses.dataclass(frozen=True)
class DynamixelConfig:
    """The whole real master (see cdpr_gym/config/dynamixel.yaml for every field and its unit)."""

    baudrate: int
    latency_timer_ms: float
    fast_sync_read: str  # 'auto' | 'on' | 'off'
    retries: int
    cycle_budget_ms: float
    max_failures: int
    safe_state: str
    pretension: float
    host_watchdog_ms: float
    bus_watchdog: int
    status_every: int
    calibration: str | None
    hands: dict[str, HandConfig]

    @classmethod
    def from_dict(cls, data: dict, prefix: str = "dynamixel") -> DynamixelConfig:
        """Validate a plain dict (YAML); errors name the field, e.g. 'dynamixel.hands.left.spools.ids'."""
        v = _Fields(data, prefix)
        fast = v.get("fast_sync_read", "auto")
        if fast not in ("auto", True, False):
            raise ConfigError(f"{prefix}.fast_sync_read: expected auto, true or false, got {fast!r}")
        hands_data = v.get("hands")
        if not isinstance(hands_data, dict) or not hands_data:
            raise ConfigError(f"{prefix}.hands: expected a mapping side -> hand")
        hands = {}
        for side, hd in hands_data.items():
            if side not in ("left", "right"):
                raise ConfigError(f"{prefix}.hands.{side}: unknown side (left, right)")
            hands[side] = _hand_from_dict(side, hd, f"{prefix}.hands.{side}")
        cfg = cls(
            baudrate=v.number("baudrate", 4_000_000, integer=True),
            latency_timer_ms=v.number("latency_timer_ms", 1.0, low=0),
            fast_sync_read={"auto": "auto", True: "on", False: "off"}[fast],
            retries=v.number("retries", 1, integer=True, low=0),
            cycle_budget_ms=v.number("cycle_budget_ms", 10.0, low=0),
            max_failures=v.number("max_failures", 10, integer=True, low=1),
            safe_state=v.choice("safe_state", ("pretension", "zero"), "pretension"),
            pretension=v.number("pretension", 1.0, low=0),
            host_watchdog_ms=v.number("host_watchdog_ms", 50.0, low=1),
            bus_watchdog=v.number("bus_watchdog", 5, integer=True, low=0, high=127),
            status_every=v.number("status_every", 100, integer=True, low=1),
            calibration=v.get("calibration"),
            hands=hands,
        )
        v.done()
        if cfg.baudrate not in (57600, 115200, 1_000_000, 2_000_000, 3_000_000, 4_000_000):
            raise ConfigError(f"{prefix}.baudrate: unsupported by X330 ({cfg.baudrate})")
        for side, hand in hands.items():
            if cfg.pretension * hand.spool_radius / hand.torque_constant > hand.current_limit:
                raise ConfigError(f"{prefix}.pretension: {cfg.pretension} N needs more than the {side} spool "
                                  f"current_limit {hand.current_limit} A")
        return cfg

    @classmethod
    def from_yaml(cls, path: str | Path) -> DynamixelConfig:
        """Load a driver YAML file."""
        path = Path(path)
        try:
            data = yaml.safe_load(path.read_text())
        except (OSError, yaml.YAMLError) as exc:
            raise ConfigError(f"{path}: cannot read ({exc})") from None
        return cls.from_dict(data)

    @classmethod
    def default(cls) -> DynamixelConfig:
        """The shipped cdpr_gym/config/dynamixel.yaml."""
        return cls.from_yaml(Path(__file__).resolve().parent.parent / "config" / "dynamixel.yaml")

    def with_ports(self, **ports: str) -> DynamixelConfig:
        """A copy with some hands' ports replaced, e.g. with_ports(left='/dev/pts/3')."""
        hands = {s: dataclasses.replace(h, port=ports.get(s, h.port)) for s, h in self.hands.items()}
        return dataclasses.replace(self, hands=hands)


class _Fields:
    """Reads fields of one mapping, naming `prefix.field` in errors and rejecting unknown fields."""

    def __init__(self, data, prefix: str):
        if not isinstance(data, dict):
            raise ConfigError(f"{prefix}: expected a mapping, got {type(data).__name__}")
        self.data, self.prefix, self.seen = data, prefix, set()

    def get(self, key: str, default=None, required: bool = False):
        self.seen.add(key)
        if key not in self.data:
            if required:
                raise ConfigError(f"{self.prefix}.{key}: missing")
            return default
        return self.data[key]

    def number(self, key, default=None, integer=False, low=None, high=None, positive=False):
        value = self.get(key, default, required=default is None)
        name = f"{self.prefix}.{key}"
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ConfigError(f"{name}: expected a number, got {value!r}")
        if integer and int(value) != value:
            raise ConfigError(f"{name}: expected an integer, got {value!r}")
        if positive and value <= 0:
            raise ConfigError(f"{name}: must be > 0, got {value}")
        if (low is not None and value < low) or (high is not None and value > high):
            raise ConfigError(f"{name}: must be in [{low}, {high}], got {value}")
        return int(value) if integer else float(value)

    def choice(self, key, options, default=None):
        value = self.get(key, default, required=default is None)
        if value not in options:
            raise ConfigError(f"{self.prefix}.{key}: expected one of {', '.join(options)}, got {value!r}")
        return value

    def done(self) -> None:
        extra = sorted(set(self.data) - self.seen)
        if extra:
            raise ConfigError(f"{self.prefix}.{extra[0]}: unknown field (known: {', '.join(sorted(self.seen))})")


def _id(value, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= 252:
        raise ConfigError(f"{name}: expected a motor id 0..252, got {value!r}")
    return value


def _sign(value, name: str) -> int:
    if value not in (1, -1) or isinstance(value, bool):
        raise ConfigError(f"{name}: expected +1 or -1, got {value!r}")
    return int(value)


def _hand_from_dict(side: str, data, prefix: str) -> HandConfig:
    v = _Fields(data, prefix)
    port = v.get("port", required=True)
    if not isinstance(port, str) or not port:
        raise ConfigError(f"{prefix}.port: expected a device path, got {port!r}")
    geometry = str(v.get("geometry", side))
    sp = _Fields(v.get("spools", required=True), f"{prefix}.spools")
    ids = sp.get("ids", required=True)
    if not isinstance(ids, list) or len(ids) < 6:
        raise ConfigError(f"{prefix}.spools.ids: expected a list of at least 6 motor ids, got {ids!r}")
    ids = tuple(_id(x, f"{prefix}.spools.ids[{k}]") for k, x in enumerate(ids))
    dirs = sp.get("directions", required=True)
    if not isinstance(dirs, list) or len(dirs) != len(ids):
        raise ConfigError(f"{prefix}.spools.directions: expected {len(ids)} entries of +1/-1, got {dirs!r}")
    dirs = tuple(_sign(x, f"{prefix}.spools.directions[{k}]") for k, x in enumerate(dirs))
    try:
        geo = _geometry(geometry)
    except (ConfigError, OSError) as exc:
        raise ConfigError(f"{prefix}.geometry: cannot load {geometry!r} ({exc})") from None
    # default to the geometry's motor values; when given they must agree (the core and driver share them)
    radius = sp.number("spool_radius", geo.spool_radius, positive=True)
    kt = sp.number("torque_constant", geo.torque_constant, positive=True)
    limit = sp.number("current_limit", geo.current_limit, positive=True, high=MODELS[SPOOL_MODEL].max_current / 1000)
    for key, value in (("spool_radius", radius), ("torque_constant", kt)):
        if not math.isclose(value, getattr(geo, key), rel_tol=1e-9):
            raise ConfigError(f"{prefix}.spools.{key}: {value} differs from geometry {geometry!r} "
                              f"{key} {getattr(geo, key)}")
    if limit > geo.current_limit * (1 + 1e-9):
        raise ConfigError(f"{prefix}.spools.current_limit: {limit} A above geometry {geometry!r} current_limit "
                          f"{geo.current_limit} A")
    sp.done()
    gb = _Fields(v.get("gimbal", required=True), f"{prefix}.gimbal")
    mode = gb.choice("mode", ("current", "position"), "current")
    position_current = gb.number("position_current", 0.4, low=0, high=MODELS[GIMBAL_MODEL].max_current / 1000)
    jd = gb.get("joints", required=True)
    if not isinstance(jd, dict) or set(jd) != set(GIMBAL_JOINTS):
        raise ConfigError(f"{prefix}.gimbal.joints: expected exactly {', '.join(GIMBAL_JOINTS)}, got {jd!r}")
    joints = []
    for name in GIMBAL_JOINTS:
        jf = _Fields(jd[name], f"{prefix}.gimbal.joints.{name}")
        joints.append(JointConfig(
            name=name,
            id=_id(jf.get("id", required=True), f"{prefix}.gimbal.joints.{name}.id"),
            sign=_sign(jf.get("sign", 1), f"{prefix}.gimbal.joints.{name}.sign"),
            offset=jf.number("offset", 0.0),
            current_limit=jf.number("current_limit", positive=True, high=MODELS[GIMBAL_MODEL].max_current / 1000),
        ))
        jf.done()
    gb.done()
    for k, dxl_id in enumerate(ids):
        if dxl_id in ids[:k]:
            raise ConfigError(f"{prefix}.spools.ids[{k}]: motor id {dxl_id} used twice on this bus")
    for k, j in enumerate(joints):
        if j.id in ids or j.id in [o.id for o in joints[:k]]:
            raise ConfigError(f"{prefix}.gimbal.joints.{j.name}.id: motor id {j.id} used twice on this bus")
    pedal = {}
    pd = v.get("pedal") or {}
    if not isinstance(pd, dict):
        raise ConfigError(f"{prefix}.pedal: expected a mapping button -> {{joint, above}}")
    for button, spec in pd.items():
        name = f"{prefix}.pedal.{button}"
        if button not in PEDAL_BUTTONS:
            raise ConfigError(f"{name}: unknown button (known: {', '.join(PEDAL_BUTTONS)})")
        if spec is None:
            continue
        pf = _Fields(spec, name)
        joint = pf.choice("joint", GIMBAL_JOINTS)
        pedal[button] = (joint, pf.number("above"))
        pf.done()
    v.done()
    return HandConfig(side, port, geometry, ids, dirs, radius, kt, limit, mode, position_current, tuple(joints), pedal)


# =========================================================================================== calibration
@dataclasses.dataclass
class HandCalibration:
    """One hand's calibration: l0 (m,) cable lengths at delta_l = 0, m; gimbal_offsets (5,) rad."""

    l0: np.ndarray
    gimbal_offsets: np.ndarray


def load_calibration(path: str | Path) -> dict[str, HandCalibration]:
    """Read a calibration YAML ({side: {l0, gimbal_offsets}}, other keys ignored) written by `cdpr calibrate`."""
    data = yaml.safe_load(Path(path).read_text())
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping side -> {{l0, gimbal_offsets}}")
    out = {}
    for side, d in ((s, data[s]) for s in ("left", "right") if s in data):
        for key, n in (("l0", None), ("gimbal_offsets", len(GIMBAL_JOINTS))):
            arr = np.asarray((d or {}).get(key, []), dtype=float)
            if arr.ndim != 1 or (n is not None and arr.shape != (n,)) or not arr.size or not np.all(np.isfinite(arr)):
                raise ConfigError(f"{path}: {side}.{key}: expected a list of {n or 'm'} finite numbers")
        out[side] = HandCalibration(np.asarray(d["l0"], float), np.asarray(d["gimbal_offsets"], float))
    return out


def save_calibration(path: str | Path, calibration: dict[str, HandCalibration], **extra) -> None:
    """Write a calibration YAML; `extra` adds per-file fields (e.g. residual_rms)."""
    data = {s: {"l0": c.l0.tolist(), "gimbal_offsets": c.gimbal_offsets.tolist()} for s, c in calibration.items()}
    data.update(extra)
    Path(path).write_text(yaml.safe_dump(data, sort_keys=False, default_flow_style=None))


# ================================================================================================ driver
class DynamixelError(RuntimeError):
    """A start-up or configuration problem on the bus; the message names the motor."""


class DynamixelFault(RuntimeError):
    """The bus failed at run time; the hand is in its safe state. `missing`: motor ids not answering ping."""

    def __init__(self, message: str, missing: list[int] | None = None, hardware_errors: dict | None = None):
        super().__init__(message)
        self.missing = missing or []
        self.hardware_errors = hardware_errors or {}


def _geometry(name: str) -> CdprGeometry:
    """A hand's CdprGeometry: a shipped side ('left', 'right') or a YAML path."""
    return CdprGeometry.default(name) if name in ("left", "right") else CdprGeometry.from_yaml(name)


class _Port(PortHandler):
    """SDK PortHandler with a short packet timeout and select() waits instead of a busy spin.

    wait_s accumulates the time spent waiting for bytes (to separate software cost from bus time).
    """

    def __init__(self, port_name: str, latency_ms: float):
        super().__init__(port_name)
        self.latency_ms = latency_ms
        self.wait_s = 0.0

    def setupPort(self, cflag_baud):
        ok = super().setupPort(cflag_baud)
        try:
            self.ser.set_low_latency_mode(True)
        except (ValueError, OSError, AttributeError):
            pass  # not a USB serial (pty) or not supported
        sysfs = Path("/sys/bus/usb-serial/devices") / Path(self.port_name).resolve().name / "latency_timer"
        if sysfs.exists() and sysfs.read_text().strip() != "1":
            warnings.warn(f"{self.port_name}: FTDI latency_timer is {sysfs.read_text().strip()} ms; set it to 1 "
                          f"(echo 1 > {sysfs}) for a fast bus", stacklevel=2)
        return ok

    def setPacketTimeout(self, packet_length):
        self.packet_start_time = self.getCurrentTime()
        self.packet_timeout = self.tx_time_per_byte * packet_length + 2.0 * self.latency_ms + 2.0

    def readPort(self, length):
        data = self.ser.read(length)
        if not data:
            remaining = (self.packet_timeout - self.getTimeSinceStart()) / 1000.0
            if remaining > 0:
                t0 = time.perf_counter()
                select.select([self.ser.fileno()], [], [], remaining)
                self.wait_s += time.perf_counter() - t0
                data = self.ser.read(length)
        return data


class DynamixelHand:
    """One hand's bus (one U2D2): start-up, cyclic read/write, faults, safe state, host watchdog.

    read() and write() may be called from one control thread; a lock serialises them with the watchdog.
    """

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
        self.spool_limit_ma = int(round(hand.current_limit * 1000))
        self.ph = PacketHandler(2.0)
        self.port: _Port | None = None
        self.current_writer: GroupSyncWrite | None = None  # made during start(); None until then
        self.gimbal_mode = hand.gimbal_mode
        self.fast = False
        self.firmware: dict[int, int] = {}
        self.hardware_errors: dict[int, list[str]] = {}
        self.counters = {"cycles": 0, "read_ok": 0, "read_failures": 0, "retries": 0, "writes": 0,
                         "port_busy_cleared": 0, "stray_replies": 0, "watchdog_trips": 0,
                         "bus_watchdog_rearmed": 0, "mode_switches": 0}
        self.fault: DynamixelFault | None = None
        self.safe = False
        self._lock = threading.RLock()
        self._failures = 0
        self._last_write = self._safe_sent = time.monotonic()
        self._stop = threading.Event()
        self._watchdog: threading.Thread | None = None
        self._last: HandReading | None = None

    # ------------------------------------------------------------------ low level
    def _clear_busy(self) -> None:
        """Reset the SDK's is_using flag left True by an interrupted transaction ("Port is in use")."""
        if self.port.is_using:
            self.port.is_using = False
            self.counters["port_busy_cleared"] += 1

    def _write_item(self, dxl_id: int, name: str, value: int, tries: int = 3) -> None:
        """Write one control-table item with status; DynamixelError naming the motor on failure."""
        it = ITEMS[name]
        fn = {1: self.ph.write1ByteTxRx, 2: self.ph.write2ByteTxRx, 4: self.ph.write4ByteTxRx}[it.size]
        for _ in range(tries):
            self._clear_busy()
            result, error = fn(self.port, dxl_id, it.addr, int(value) & ((1 << (8 * it.size)) - 1))
            if result == COMM_SUCCESS and not (error & 0x7F):
                return
            time.sleep(0.002)
        why = self.ph.getTxRxResult(result) if result != COMM_SUCCESS else self.ph.getRxPacketError(error)
        raise DynamixelError(f"{self.hand.role(dxl_id)}: writing {name} = {value} failed: {why}")

    def _read_item(self, dxl_id: int, name: str, tries: int = 3) -> int:
        """Read one control-table item (signed per the table); DynamixelError naming the motor on failure.

        The reply's length is checked: a late reply to an earlier, timed-out read must not pass as this one.
        """
        it = ITEMS[name]
        why = "no valid reply"
        for _ in range(tries):
            self._clear_busy()
            tx = [0] * 14
            tx[4], tx[5], tx[7] = dxl_id, 7, INST_READ
            tx[8:12] = [it.addr & 0xFF, it.addr >> 8, it.size, 0]
            rx, result, error = self.ph.txRxPacket(self.port, tx)
            if result == COMM_SUCCESS and (rx[5] | (rx[6] << 8)) == it.size + 4 and not (error & 0x7F):
                return int.from_bytes(bytes(rx[9 : 9 + it.size]), "little", signed=it.signed)
            why = self.ph.getTxRxResult(result) if result != COMM_SUCCESS else self.ph.getRxPacketError(error)
            time.sleep(0.002)  # let a late reply arrive; the next transmit flushes it
        raise DynamixelError(f"{self.hand.role(dxl_id)}: reading {name} failed: {why}")

    def _ping(self, dxl_id: int, tries: int = 2) -> int | None:
        """Model number, or None when the motor does not answer."""
        for _ in range(tries):
            self._clear_busy()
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
                self.port = _Port(hand.port, self.config.latency_timer_ms)
                try:
                    opened = self.port.openPort() and self.port.setBaudRate(self.config.baudrate)
                except Exception as exc:  # pyserial raises SerialException/OSError on a bad path
                    raise DynamixelError(f"{hand.side}: cannot open {hand.port}: {exc}") from None
                if not opened:
                    raise DynamixelError(f"{hand.side}: cannot open {hand.port} at {self.config.baudrate} baud")
            self.fault, self.safe, self._failures = None, False, 0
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
                limit = self.spool_limit_ma if spool else int(round(self.joint_limits[k - self.n_spool] * 1000))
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
            self._sync_write(goal, pos)
            for dxl_id in self.ids:
                self._write_item(dxl_id, "torque_enable", 1)
                expect[dxl_id]["torque_enable"] = 1
            for dxl_id, items in expect.items():
                for name, value in items.items():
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
            self._last_write = time.monotonic()
        if self._watchdog is None:
            self._stop.clear()
            self._watchdog = threading.Thread(target=self._watch, name=f"dxl-watchdog-{hand.side}", daemon=True)
            self._watchdog.start()

    def _setup_groups(self) -> None:
        self.reader = GroupSyncRead(self.port, self.ph, STATE_ADDR, STATE_LEN)
        self.status_reader = GroupSyncRead(self.port, self.ph, _STATUS_ADDR, _STATUS_LEN)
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
        return chunks

    def _read_raw(self) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """One state read: (current mA, velocity units, position pulses), or None on failure."""
        chunks = self._group_read(self.reader, STATE_LEN, self.fast)
        if chunks is None:
            return None
        block = np.frombuffer(b"".join(chunks), dtype=_STATE)
        return (block["current"].astype(np.int64), block["velocity"].astype(np.int64),
                block["position"].astype(np.int64))

    def _decode(self, raw) -> HandReading:
        cur, vel, pos = raw
        self.currents = cur * 0.001  # A, signed Present Current of every motor (spools then gimbal)
        self.velocities = vel * _VEL_RAD_S  # rad/s, signed Present Velocity
        n = self.n_spool
        step = (pos[:n] - self._raw_last + 2**31) % 2**32 - 2**31  # int32 wrap-safe increment
        self._turns += step
        self._raw_last = pos[:n].copy()
        counts = self.directions * self._turns
        delta_l = counts * (2.0 * math.pi * self.hand.spool_radius / PULSES_PER_REV)
        gimbal = self.joint_signs * pos[n:] * (2.0 * math.pi / PULSES_PER_REV) - self.offsets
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
        with self._lock:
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
        chunks = self._group_read(self.status_reader, _STATUS_LEN)
        if chunks is None:
            return  # the state read already counts bus failures
        errors = {}
        for k, (dxl_id, data) in enumerate(zip(self.ids, chunks, strict=True)):
            if data[0]:
                errors[dxl_id] = decode_hw_error(data[0]) or [f"0x{data[0]:02x}"]
            if k < self.n_spool and self.config.bus_watchdog and struct.unpack("b", data[28:29])[0] == -1:
                self._write_item(dxl_id, "bus_watchdog", 0)
                self._write_item(dxl_id, "bus_watchdog", self.config.bus_watchdog)
                self.counters["bus_watchdog_rearmed"] += 1
        self.hardware_errors = errors
        if errors:
            text = "; ".join(f"{self.hand.role(i)}: {', '.join(b)}" for i, b in errors.items())
            self._fail(f"hardware error ({text}); reboot the motor (DynamixelHand.recover) after fixing the cause")

    def _fail(self, why: str) -> None:
        """Safe state, ping every motor to name the missing ones, raise DynamixelFault."""
        self._apply_safe()
        missing = [i for i in self.ids if self._ping(i, tries=4) is None]  # a loaded host can miss one reply
        names = ", ".join(self.hand.role(i) for i in missing)
        where = f"; not answering ping: {names}" if missing else "; every motor answers ping"
        self.fault = DynamixelFault(f"{self.hand.side} hand: {why}; safe state ({self.config.safe_state}) "
                                    f"applied{where}", missing, dict(self.hardware_errors))
        raise self.fault

    def _safe_goals(self) -> np.ndarray:
        """Goal currents (signed mA) of the safe state: spools at pretension (or 0), gimbal 0."""
        goal = np.zeros(len(self.ids), dtype=np.int64)
        if self.config.safe_state == "pretension":
            amps = np.minimum(tensions_to_currents(np.full(self.n_spool, self.config.pretension), self.geometry),
                              self.hand.current_limit)
            goal[: self.n_spool] = -self.directions * np.minimum(np.floor(amps * 1000), self.spool_limit_ma)
        return goal

    def _gimbal_position_current(self) -> np.ndarray:
        return np.floor(np.minimum(self.hand.position_current, self.joint_limits) * 1000).astype(np.int64)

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

    def _apply_safe(self) -> None:
        self._sync_write(self._safe_goals())
        self.safe = True

    def command_currents(self, cmd: HandCommand) -> tuple[list[int], list[int] | None]:
        """The goal currents (signed mA, spools then gimbal) and gimbal goal positions (pulses) for `cmd`.

        Position mode without gimbal_goal holds the last read joint angles; current mode without gimbal_current: 0.
        """
        n = self.n_spool
        tensions = np.asarray(cmd.tensions, dtype=float)
        if tensions.shape != (n,):
            raise ValueError(f"{self.hand.side}: tensions: expected ({n},), got {tensions.shape}")
        ma_per_n = 1000.0 * self.hand.spool_radius / self.hand.torque_constant
        lim = self.spool_limit_ma
        # magnitude in mA, truncated toward 0, never above the limit; NaN/negative → 0; pulling = reel in
        goal = [-d * (int(min(t * ma_per_n, lim)) if t > 0 else 0) for d, t in zip(self.hand.directions,
                                                                                 tensions.tolist(), strict=True)]
        goal += [0] * len(self.hand.joints)
        if cmd.gimbal_mode == "position":
            goal[n:] = self._gimbal_position_current().tolist()
            target = self._last.gimbal if cmd.gimbal_goal is None else np.asarray(cmd.gimbal_goal, dtype=float)
            pulses = self.joint_signs * (target + self.offsets) * (PULSES_PER_REV / (2.0 * math.pi))
            return goal, [int(round(p)) for p in pulses]
        gc = np.zeros(5) if cmd.gimbal_current is None else np.nan_to_num(np.asarray(cmd.gimbal_current, float))
        gc = np.clip(gc, -self.joint_limits, self.joint_limits)
        goal[n:] = (self.joint_signs * np.trunc(gc * 1000)).astype(int).tolist()
        return goal, None

    def write(self, cmd: HandCommand) -> None:
        """Send `cmd`: tensions → spool goal currents (never negative pull, never above the limit)."""
        if self.fault is not None:
            raise self.fault
        if self.port is None:
            raise DynamixelError(f"{self.hand.side}: write() before start() (or after close())")
        if cmd.gimbal_mode not in ("current", "position"):
            raise ValueError(f"{self.hand.side}: gimbal_mode: expected current or position, got {cmd.gimbal_mode!r}")
        goal, pos = self.command_currents(cmd)
        with self._lock:
            if cmd.gimbal_mode != self.gimbal_mode:
                self._switch_gimbal_mode(cmd.gimbal_mode)
            self._sync_write(goal, pos)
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
                    if time.monotonic() - self._last_write > period:
                        self._apply_safe()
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

    def close(self) -> None:
        """Safe state, torque off on every motor (best effort), stop the watchdog, close the port."""
        self._stop.set()
        if self._watchdog is not None:
            self._watchdog.join(timeout=1.0)
            self._watchdog = None
        if self.port is None:
            return
        with self._lock:
            try:
                if self.current_writer is not None:  # start() got far enough to have goal writers
                    self._apply_safe()
                for dxl_id in self.ids:
                    self._clear_busy()
                    self.ph.write1ByteTxRx(self.port, dxl_id, ITEMS["torque_enable"].addr, 0)
            finally:
                self.port.clearPort()
                self.port.is_using = False
                self.port.closePort()
                self.port = None


class DynamixelMaster:
    """Both hands on Dynamixel buses, as a MasterDevice. calibration: YAML path (default: config.calibration).

    read()/write() drive the two buses in parallel (the right hand on a worker thread); call them from one thread.
    """

    def __init__(self, config: DynamixelConfig | str | Path | None = None, calibration: str | Path | None = None):
        if config is None:
            config = DynamixelConfig.default()
        elif not isinstance(config, DynamixelConfig):
            config = DynamixelConfig.from_yaml(config)
        missing = {"left", "right"} - set(config.hands)
        if missing:
            raise ConfigError(f"dynamixel.hands.{sorted(missing)[0]}: missing (the master needs both hands)")
        self.config = config
        path = calibration or config.calibration
        self.calibration = load_calibration(path) if path else {}
        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="dxl-right")  # the buses run in parallel
        for side, cal in self.calibration.items():
            if cal.l0.shape != (len(config.hands[side].spool_ids),):
                raise ConfigError(f"{path}: {side}.l0: {cal.l0.size} lengths for {len(config.hands[side].spool_ids)} "
                                  "spools")
        self.hands = {}
        for side in ("left", "right"):
            cal = self.calibration.get(side)
            self.hands[side] = DynamixelHand(config.hands[side], config, None if cal is None else cal.gimbal_offsets)
        try:
            for hand in self.hands.values():
                hand.start()
        except Exception:
            self.close()
            raise

    @property
    def l0(self) -> dict[str, np.ndarray | None]:
        """Calibrated cable lengths at delta_l = 0 per side (None without a calibration)."""
        return {s: (c.l0 if (c := self.calibration.get(s)) else None) for s in ("left", "right")}

    def _both(self, fn) -> tuple:
        """fn(hand) for left (this thread) and right (the worker) at once; on a fault both hands go safe."""
        future = self._pool.submit(fn, self.hands["right"])
        out, faults = {}, []
        try:
            out["left"] = fn(self.hands["left"])
        except DynamixelFault as exc:
            faults.append(exc)
        try:
            out["right"] = future.result()
        except DynamixelFault as exc:
            faults.append(exc)
        if faults:
            for hand in self.hands.values():
                if hand.fault is None and hand.port is not None:
                    with hand._lock:
                        hand._apply_safe()
            raise faults[0]
        return out["left"], out["right"]

    def read(self) -> tuple[HandReading, HandReading]:
        """(left, right) readings; a fault on one hand puts the other safe too and raises DynamixelFault."""
        return self._both(DynamixelHand.read)

    def write(self, left: HandCommand, right: HandCommand) -> None:
        """Send both hands' commands."""
        cmds = {"left": left, "right": right}
        self._both(lambda h: h.write(cmds[h.hand.side]))

    def close(self) -> None:
        """Both hands safe, torque off, ports closed."""
        for hand in self.hands.values():
            try:
                hand.close()
            except Exception as exc:  # close the other hand even if this bus is gone
                warnings.warn(f"{hand.hand.side}: close failed: {exc}", stacklevel=2)
        self._pool.shutdown(wait=True)
