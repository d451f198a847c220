"""The real master's config schema (dynamixel.yaml) and calibration files, validated with errors naming the field.

`DynamixelConfig` (bus timing, safe state, watchdogs, one `HandConfig` per side: port, geometry, spool ids and
directions, gimbal joints, pedal mapping) and the calibration YAML `cdpr calibrate` writes (`HandCalibration`:
l0 and gimbal offsets per hand). Units: m, rad, N, A, ms.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import yaml

from cdpr_gym.config import SIDES, load_yaml, shipped
from cdpr_gym.core.geometry import CdprGeometry
from cdpr_gym.core.statics import check_home_statics
from cdpr_gym.errors import ConfigError
from cdpr_gym.master.device import GIMBAL_JOINTS, PEDAL_BUTTONS
from cdpr_gym.master.dynamixel.protocol import GIMBAL_MODEL, MODELS, SPOOL_MODEL, UNITS_PER_AMP

__all__ = ["DynamixelConfig", "HandConfig", "JointConfig", "HandCalibration", "load_calibration", "save_calibration"]


#: Default gimbal joint ranges, rad (the joints' mechanical stops; the simulated master's GimbalSpec.ranges).
JOINT_RANGES = {"roll": (-1.4, 1.4), "pitch": (-1.4, 1.4), "yaw": (-2.6, 2.6), "trigger": (0.0, 0.6),
                "rotation": (-3.0, 3.0)}


@dataclasses.dataclass(frozen=True)
class JointConfig:
    """A gimbal joint: motor id, sign (+1/-1), zero offset rad, current limit A, range (lo, hi) rad (position-mode
    goals must lie inside it)."""

    name: str
    id: int
    sign: int
    offset: float
    current_limit: float
    range: tuple[float, float]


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
        """The hand's CdprGeometry (one whose cables cannot hold it at home is a ConfigError naming the field)."""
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
    loop_rate_hz: float = 500.0
    loop_max_misses: int = 25
    loop_mode: str = "process"  # where the master loop runs: 'process' | 'thread' (cdpr_gym.teleop.runner)
    loop_nice: int = 0  # added to a loop process's niceness (negative needs CAP_SYS_NICE)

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
            if side not in SIDES:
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
            loop_rate_hz=v.number("loop_rate_hz", 500.0, positive=True),
            loop_max_misses=v.number("loop_max_misses", 25, integer=True, low=1),
            loop_mode=v.choice("loop_mode", ("thread", "process"), "process"),
            loop_nice=v.number("loop_nice", 0, integer=True, low=-20, high=19),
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
        return cls.from_dict(load_yaml(path))

    @classmethod
    def default(cls) -> DynamixelConfig:
        """The shipped cdpr_gym/config/dynamixel.yaml."""
        return cls.from_yaml(shipped("dynamixel.yaml"))

    @classmethod
    def load(cls, config: DynamixelConfig | str | Path | None = None) -> DynamixelConfig:
        """A driver config from a config (as it is), a YAML path, or None / "" (the shipped one)."""
        if isinstance(config, DynamixelConfig):
            return config
        return cls.from_yaml(config) if config else cls.default()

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


def _range(value, name: str) -> tuple[float, float]:
    ok = isinstance(value, (list, tuple)) and len(value) == 2 and all(
        isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in value)
    if not ok or not value[0] < value[1]:
        raise ConfigError(f"{name}: expected [lo, hi] rad with lo < hi, got {value!r}")
    return float(value[0]), float(value[1])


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
    max_spool = MODELS[SPOOL_MODEL].max_current / UNITS_PER_AMP
    limit = sp.number("current_limit", geo.current_limit, positive=True, high=max_spool)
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
    max_gimbal = MODELS[GIMBAL_MODEL].max_current / UNITS_PER_AMP
    position_current = gb.number("position_current", 0.4, low=0, high=max_gimbal)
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
            current_limit=jf.number("current_limit", positive=True, high=max_gimbal),
            range=_range(jf.get("range", list(JOINT_RANGES[name])), f"{prefix}.gimbal.joints.{name}.range"),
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


def _geometry(name: str) -> CdprGeometry:
    """A hand's CdprGeometry: a shipped side ('left', 'right') or a YAML path; its cables must hold it at home."""
    return check_home_statics(CdprGeometry.default(name) if name in SIDES else CdprGeometry.from_yaml(name))


@dataclasses.dataclass
class HandCalibration:
    """One hand's calibration: l0 (m,) cable lengths at delta_l = 0, m; gimbal_offsets (5,) rad."""

    l0: np.ndarray
    gimbal_offsets: np.ndarray


def load_calibration(path: str | Path) -> dict[str, HandCalibration]:
    """Read a calibration YAML ({side: {l0, gimbal_offsets}}, other keys ignored) written by `cdpr calibrate`."""
    data = load_yaml(path)
    out = {}
    for side, d in ((s, data[s]) for s in SIDES if s in data):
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
