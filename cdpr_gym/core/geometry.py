"""CdprGeometry: one hand's cable robot (anchors, attachments, limits, motor, mass), YAML in and out."""

from __future__ import annotations

import dataclasses
import functools
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from cdpr_gym.config import SIDES, geometry_variant, load_yaml, shipped
from cdpr_gym.errors import ConfigError

__all__ = ["CdprGeometry", "ConfigError", "GRAVITY", "TENSION_MODES"]

GRAVITY = 9.81  # m/s²
#: How the core solves the tensions (cdpr_gym.core.controller.HandController; the geometry says which its layout
#: needs): 'nominal' the translational force at the nominal orientation, 'measured' the full wrench at the FK pose.
TENSION_MODES = ("nominal", "measured")


def _array(data: dict, field: str, shape: tuple, prefix: str) -> np.ndarray:
    name = f"{prefix}.{field}"
    if field not in data:
        raise ConfigError(f"{name}: missing")
    try:
        arr = np.asarray(data[field], dtype=float)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{name}: not numeric ({exc})") from None
    if arr.ndim != len(shape) or any(w is not None and w != g for w, g in zip(shape, arr.shape)):
        want = "(" + ", ".join("m" if s is None else str(s) for s in shape) + ("," if len(shape) == 1 else "") + ")"
        raise ConfigError(f"{name}: expected shape {want}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ConfigError(f"{name}: contains NaN or inf")
    return arr


def _scalar(data: dict, field: str, prefix: str, positive: bool = True, default: Any = None) -> float:
    name = f"{prefix}.{field}"
    if field not in data:
        if default is not None:
            return float(default)
        raise ConfigError(f"{name}: missing")
    value = data[field]
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{name}: expected a number, got {value!r}")
    value = float(value)
    if not np.isfinite(value):
        raise ConfigError(f"{name}: must be finite, got {value}")
    if positive and value <= 0:
        raise ConfigError(f"{name}: must be > 0, got {value}")
    return value


def _integer(data: dict, field: str, prefix: str, default: int) -> int:
    """A positive integer field; 4096.5 (or any non-integer) is a ConfigError rather than truncated."""
    value = _scalar(data, field, prefix, default=default)
    if value != int(value):
        raise ConfigError(f"{prefix}.{field}: expected an integer, got {data[field]!r}")
    return int(value)


def _tension_mode(data: dict, prefix: str) -> str:
    value = data.get("tension_mode", "nominal")
    if value not in TENSION_MODES:
        raise ConfigError(f"{prefix}.tension_mode: expected one of {', '.join(TENSION_MODES)}, got {value!r}")
    return value


def _orientation_hold(data: dict, prefix: str) -> tuple[float, float] | None:
    if data.get("orientation_hold") is None:
        return None
    return tuple(_array(data, "orientation_hold", (2,), prefix).tolist())


@dataclasses.dataclass(frozen=True, eq=False)
class CdprGeometry:
    """One hand's CDPR. Lengths m, angles rad, forces N, mass kg, current A.

    anchors (m, 3): cable outlets A_i in the world frame {0}.
    attachments (m, 3): cable attachments B_i in the platform frame {1} (origin = gimbal control point).
    pose_lower/pose_upper (6,): FK bounds on q = [x, y, z, rx, ry, rz].
    home_pose (6,): workspace centre, zero orientation; the virtual fixture sits here.
    f_min/f_max: cable tension limits. spool_radius, torque_constant (N·m/A), current_limit: the spool motor.
    mass: platform + gimbal; com (3,): its centre of mass in {1}. fixture_radii (3,): ellipsoid a, b, c.
    encoder_counts: spool encoder counts per revolution.
    tension_mode, orientation_hold: how the core drives this layout unless told otherwise (HandController):
    'nominal' (default) for a layout whose cables hold the platform's orientation passively (positive
    tension-induced rotational stiffness, cdpr_gym.core.stiffness); 'measured' with an orientation hold
    (k N·m/rad, d N·m·s/rad) for one that needs the active hold (the crossed layout). orientation_hold None: none.
    """

    name: str
    anchors: np.ndarray
    attachments: np.ndarray
    pose_lower: np.ndarray
    pose_upper: np.ndarray
    home_pose: np.ndarray
    f_min: float
    f_max: float
    spool_radius: float
    torque_constant: float
    current_limit: float
    mass: float
    com: np.ndarray
    fixture_radii: np.ndarray
    encoder_counts: int = 4096
    tension_mode: str = "nominal"
    orientation_hold: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        self._freeze()
        self.validate()

    def _freeze(self) -> None:
        """Store the array fields as read-only float arrays."""
        for field in ("anchors", "attachments", "pose_lower", "pose_upper", "home_pose", "com", "fixture_radii"):
            arr = np.array(getattr(self, field), dtype=float)
            arr.setflags(write=False)
            object.__setattr__(self, field, arr)
        if self.orientation_hold is not None:
            object.__setattr__(self, "orientation_hold", tuple(float(v) for v in np.ravel(self.orientation_hold)))

    # ----------------------------------------------------------------- derived
    @property
    def m(self) -> int:
        """Number of cables."""
        return self.anchors.shape[0]

    @functools.cached_property
    def points(self) -> tuple[tuple[tuple[float, float, float], tuple[float, float, float]], ...]:
        """((A_i, B_i) for each cable) as Python floats, m: anchors and attachments for scalar hot paths."""
        pairs = zip(self.anchors.tolist(), self.attachments.tolist(), strict=True)
        return tuple((tuple(a), tuple(b)) for a, b in pairs)

    @functools.cached_property
    def attachment_skew(self) -> np.ndarray:
        """Block-diagonal [B_i]× (3m, 3m): (B × v).ravel() = attachment_skew · v.ravel() for v (m, 3)."""
        m = self.m
        skew = np.zeros((m, 3, m, 3))
        for i, (x, y, z) in enumerate(self.attachments):
            skew[i, :, i, :] = ((0.0, -z, y), (z, 0.0, -x), (-y, x, 0.0))
        skew = skew.reshape(3 * m, 3 * m)
        skew.setflags(write=False)
        return skew

    @property
    def motor_force_limit(self) -> float:
        """Largest cable tension the spool motor can give at its current limit, N."""
        return self.torque_constant * self.current_limit / self.spool_radius

    @property
    def encoder_resolution(self) -> float:
        """Cable length per encoder count, m."""
        return 2.0 * np.pi * self.spool_radius / self.encoder_counts

    # -------------------------------------------------------------- validation
    def validate(self) -> None:
        """Raise ConfigError naming the first bad field (the fields alone; whether the cables can hold the platform
        at home is cdpr_gym.core.statics.check_home_statics)."""
        p = self.name or "geometry"
        m = self.anchors.shape[0] if self.anchors.ndim == 2 else 0
        if self.anchors.ndim != 2 or self.anchors.shape[1] != 3:
            raise ConfigError(f"{p}.anchors: expected shape (m, 3), got {self.anchors.shape}")
        if m < 6:
            raise ConfigError(f"{p}.anchors: need at least 6 cables for a 6-DoF platform, got {m}")
        if self.attachments.shape != (m, 3):
            raise ConfigError(
                f"{p}.attachments: expected shape ({m}, 3) to match anchors, got {self.attachments.shape}"
            )
        for field in ("pose_lower", "pose_upper", "home_pose"):
            if getattr(self, field).shape != (6,):
                raise ConfigError(f"{p}.{field}: expected shape (6,), got {getattr(self, field).shape}")
        for field in ("com", "fixture_radii"):
            if getattr(self, field).shape != (3,):
                raise ConfigError(f"{p}.{field}: expected shape (3,), got {getattr(self, field).shape}")
        for field in ("anchors", "attachments", "pose_lower", "pose_upper", "home_pose", "com", "fixture_radii"):
            if not np.all(np.isfinite(getattr(self, field))):
                raise ConfigError(f"{p}.{field}: contains NaN or inf")
        d = np.linalg.norm(self.anchors[:, None] - self.anchors[None], axis=-1) + np.eye(m)
        i, j = np.unravel_index(np.argmin(d), d.shape)
        if d[i, j] < 1e-6:
            raise ConfigError(f"{p}.anchors: anchors {min(i, j)} and {max(i, j)} coincide")
        if np.any(self.pose_lower >= self.pose_upper):
            k = int(np.argmax(self.pose_lower >= self.pose_upper))
            raise ConfigError(f"{p}.pose_lower: entry {k} must be below pose_upper")
        if np.any(self.home_pose < self.pose_lower) or np.any(self.home_pose > self.pose_upper):
            raise ConfigError(f"{p}.home_pose: outside pose_lower/pose_upper")
        for field in ("f_max", "spool_radius", "torque_constant", "current_limit", "mass"):
            value = getattr(self, field)
            if not (np.isfinite(value) and value > 0):
                raise ConfigError(f"{p}.{field}: must be a finite number > 0, got {value}")
        if not (np.isfinite(self.f_min) and 0 <= self.f_min < self.f_max):
            raise ConfigError(f"{p}.f_min: must satisfy 0 <= f_min < f_max, got {self.f_min}")
        if self.f_max > self.motor_force_limit * (1 + 1e-9):
            raise ConfigError(
                f"{p}.f_max: {self.f_max:.2f} N exceeds the motor's torque_constant*current_limit/spool_radius"
                f" = {self.motor_force_limit:.2f} N"
            )
        if np.any(self.fixture_radii <= 0):
            raise ConfigError(f"{p}.fixture_radii: all radii must be > 0")
        if int(self.encoder_counts) != self.encoder_counts or self.encoder_counts <= 0:
            raise ConfigError(f"{p}.encoder_counts: must be a positive integer, got {self.encoder_counts}")
        if self.tension_mode not in TENSION_MODES:
            raise ConfigError(f"{p}.tension_mode: expected one of {', '.join(TENSION_MODES)}, got "
                              f"{self.tension_mode!r}")
        hold = self.orientation_hold
        if hold is not None:
            if len(hold) != 2 or not all(np.isfinite(v) and v >= 0 for v in hold):
                raise ConfigError(f"{p}.orientation_hold: expected [k N·m/rad, d N·m·s/rad], both finite and >= 0, "
                                  f"got {list(hold)}")
            if self.tension_mode != "measured":
                raise ConfigError(f"{p}.orientation_hold: needs tension_mode measured (the nominal mode leaves the "
                                  f"orientation to the cables)")

    # -------------------------------------------------------------------- YAML
    @classmethod
    def from_dict(cls, data: dict, prefix: str | None = None) -> CdprGeometry:
        """Build from a plain dict (as in YAML); errors name the field as `<name>.<field>`."""
        if not isinstance(data, dict):
            raise ConfigError(f"{prefix or 'geometry'}: expected a mapping, got {type(data).__name__}")
        name = str(data.get("name", prefix or "geometry"))
        p = prefix or name
        known = {f.name for f in dataclasses.fields(cls)}
        extra = sorted(set(data) - known)
        if extra:
            raise ConfigError(f"{p}.{extra[0]}: unknown field (known: {', '.join(sorted(known))})")
        anchors = _array(data, "anchors", (None, 3), p)
        if anchors.shape[0] < 6:
            raise ConfigError(f"{p}.anchors: need at least 6 cables for a 6-DoF platform, got {anchors.shape[0]}")
        return cls(
            name=name,
            anchors=anchors,
            attachments=_array(data, "attachments", (anchors.shape[0], 3), p),
            pose_lower=_array(data, "pose_lower", (6,), p),
            pose_upper=_array(data, "pose_upper", (6,), p),
            home_pose=_array(data, "home_pose", (6,), p),
            f_min=_scalar(data, "f_min", p, positive=False),
            f_max=_scalar(data, "f_max", p),
            spool_radius=_scalar(data, "spool_radius", p),
            torque_constant=_scalar(data, "torque_constant", p),
            current_limit=_scalar(data, "current_limit", p),
            mass=_scalar(data, "mass", p),
            com=_array(data, "com", (3,), p),
            fixture_radii=_array(data, "fixture_radii", (3,), p),
            encoder_counts=_integer(data, "encoder_counts", p, default=4096),
            tension_mode=_tension_mode(data, p),
            orientation_hold=_orientation_hold(data, p),
        )

    def to_dict(self) -> dict:
        """Plain dict of lists and floats (YAML-safe)."""
        out: dict[str, Any] = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            out[f.name] = v.tolist() if isinstance(v, np.ndarray) else list(v) if isinstance(v, tuple) else v
        return out

    @classmethod
    def from_yaml(cls, path: str | Path) -> CdprGeometry:
        """Load a geometry YAML file."""
        path = Path(path)
        data = load_yaml(path)
        return cls.from_dict(data, prefix=data.get("name", path.stem))

    def to_yaml(self, path: str | Path) -> None:
        """Write this geometry as YAML."""
        Path(path).write_text(yaml.safe_dump(self.to_dict(), sort_keys=False, default_flow_style=None))

    def replace(self, *, validate: bool = True, **changes: Any) -> CdprGeometry:
        """A copy with some fields changed, validated unless validate=False (an optimiser's trial point, e.g. the
        self-calibration's anchor guesses, which may be far from a buildable robot)."""
        if validate:
            return dataclasses.replace(self, **changes)
        trial = object.__new__(CdprGeometry)
        for f in dataclasses.fields(self):
            object.__setattr__(trial, f.name, changes.pop(f.name, getattr(self, f.name)))
        if changes:
            raise TypeError(f"replace: unknown fields {sorted(changes)}")
        trial._freeze()
        return trial

    @classmethod
    def default(cls, side: str = "left") -> CdprGeometry:
        """The shipped geometry of the paper-sized device: side 'left' or 'right'."""
        if side not in SIDES:
            raise ConfigError(f"side: expected 'left' or 'right', got {side!r}")
        return cls.from_yaml(shipped(f"cdpr_{side}.yaml"))

    @classmethod
    def variant(cls, name: str) -> tuple[CdprGeometry, CdprGeometry]:
        """The (left, right) geometries of a shipped layout variant cdpr_<side>_NAME.yaml ('default': the shipped
        cdpr_<side>.yaml; e.g. 'crossed', the seed's layout); a ConfigError naming it if there is none."""
        return tuple(cls.from_yaml(p) for p in geometry_variant(name))
