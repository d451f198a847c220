"""USB input devices through Linux evdev (`pip install 'cdpr-gym[gamepad]'`): a foot pedal and a gamepad.
"""

from __future__ import annotations

from cdpr_gym.inputs.buttons import check_button
from cdpr_gym.inputs.keyboard import jog_key
from cdpr_gym.master.device import PEDAL_BUTTONS

__all__ = ["evdev_available", "EvdevPedal", "EvdevGamepad", "find_gamepad"]


def evdev_available() -> bool:
    """Whether the `evdev` package can be imported (Linux input devices)."""
    try:
        import evdev  # noqa: F401
    except ImportError:
        return False
    return True


class EvdevPedal:
    """A USB foot pedal read through Linux evdev (non-blocking). codes: evdev key code → button name;
    default: the common 3-pedal PCsensor codes (KEY_A/B/C → clutch/keep/rerecord). path: /dev/input/eventN,
    or None for the first device whose name contains `name_contains`."""

    def __init__(self, path: str | None = None, codes: dict[int, str] | None = None,
                 name_contains: str = "pedal") -> None:
        try:
            import evdev
        except ImportError:
            raise RuntimeError("EvdevPedal: the `evdev` package is not installed (pip install evdev)") from None
        self._evdev = evdev
        if path is None:
            for p in evdev.list_devices():
                if name_contains.lower() in evdev.InputDevice(p).name.lower():
                    path = p
                    break
            if path is None:
                raise RuntimeError(f"EvdevPedal: no input device whose name contains {name_contains!r}")
        self.device = evdev.InputDevice(path)
        ec = evdev.ecodes
        self.codes = codes or {ec.KEY_A: "clutch", ec.KEY_B: "keep", ec.KEY_C: "rerecord"}
        for name in self.codes.values():
            check_button(name)
        self.state = dict.fromkeys(PEDAL_BUTTONS, False)

    def poll(self, t: float) -> dict[str, bool]:
        try:
            for event in self.device.read():
                if event.type == self._evdev.ecodes.EV_KEY and event.code in self.codes:
                    self.state[self.codes[event.code]] = event.value != 0  # 1 down, 2 repeat, 0 up
        except BlockingIOError:
            pass
        return dict(self.state)

    def close(self) -> None:
        """Release the input device."""
        self.device.close()


class EvdevGamepad:
    """A gamepad read through Linux evdev (non-blocking), both hands: the left stick jogs the left hand in x/y,
    the right stick the right hand, the triggers (ABS_Z / ABS_RZ) raise the hands (held with the shoulder
    button: lower); South (A) = clutch, East (B) = keep, West (X) = rerecord, Start = stop. A stick deflection
    d in [-1, 1] beyond `deadzone` gives jog keys at `rate` × |d| keys/s (each a KeyboardTarget step), so the
    gamepad drives the same KeyboardTarget as the keys. `side(name)`: that hand's jog keys; poll(t): buttons.
    path: /dev/input/eventN, or None for the first device with sticks and a South button."""

    # (hand, key at -1, key at +1): stick right = +x of the master (w), stick up (-1) = +y, away from the operator (a)
    AXES = {"ABS_X": ("left", jog_key(0, -1), jog_key(0, 1)), "ABS_Y": ("left", jog_key(1, 1), jog_key(1, -1)),
            "ABS_RX": ("right", jog_key(0, -1), jog_key(0, 1)), "ABS_RY": ("right", jog_key(1, 1), jog_key(1, -1)),
            "ABS_Z": ("left", None, jog_key(2, 1)), "ABS_RZ": ("right", None, jog_key(2, 1))}
    BUTTONS = {"BTN_SOUTH": "clutch", "BTN_EAST": "keep", "BTN_WEST": "rerecord", "BTN_START": "stop"}
    LOWER = {"BTN_TL": "left", "BTN_TR": "right"}  # held: a trigger lowers its hand instead

    def __init__(self, path: str | None = None, rate: float = 20.0, deadzone: float = 0.15) -> None:
        try:
            import evdev
        except ImportError:
            raise RuntimeError("EvdevGamepad: the `evdev` package is not installed (pip install evdev)") from None
        self._ec = evdev.ecodes
        if path is None:
            path = next((p for p in evdev.list_devices() if self._is_gamepad(evdev.InputDevice(p))), None)
            if path is None:
                raise RuntimeError("EvdevGamepad: no gamepad (an input device with sticks and a South button)")
        self.device = evdev.InputDevice(path)
        self._range = {}
        for code, info in self.device.capabilities().get(self._ec.EV_ABS, []):
            self._range[code] = (info.min, info.max)
        self.rate, self.deadzone = float(rate), float(deadzone)
        self.deflection = {name: 0.0 for name in self.AXES}  # -1..1
        self.state = dict.fromkeys(PEDAL_BUTTONS, False)
        self.lower = {"left": False, "right": False}
        self._credit = {name: 0.0 for name in self.AXES}
        self._t: float | None = None
        self._pending = {"left": [], "right": []}

    def _is_gamepad(self, dev) -> bool:
        caps = dev.capabilities()
        return self._ec.ABS_X in [c for c, _ in caps.get(self._ec.EV_ABS, [])] and \
            self._ec.BTN_SOUTH in caps.get(self._ec.EV_KEY, [])

    def handle(self, type_: int, code: int, value: int) -> None:
        """One input event (evdev type, code, value)."""
        ec = self._ec
        if type_ == ec.EV_ABS:
            name = ec.ABS.get(code)
            if name in self.AXES:
                lo, hi = self._range.get(code, (-32768, 32767))
                d = 2.0 * (value - lo) / max(hi - lo, 1) - 1.0
                if self.AXES[name][1] is None:  # a trigger: 0..1
                    d = (value - lo) / max(hi - lo, 1)
                self.deflection[name] = d if abs(d) > self.deadzone else 0.0
        elif type_ == ec.EV_KEY:
            names = ec.BTN.get(code, ())
            for n in (names,) if isinstance(names, str) else names:
                if n in self.BUTTONS:
                    self.state[self.BUTTONS[n]] = value != 0
                if n in self.LOWER:
                    self.lower[self.LOWER[n]] = value != 0

    def _read(self, t: float) -> None:
        try:
            for event in self.device.read():
                self.handle(event.type, event.code, event.value)
        except BlockingIOError:
            pass
        dt = 0.0 if self._t is None else max(t - self._t, 0.0)
        self._t = t
        for name, (hand, neg, pos) in self.AXES.items():
            d = self.deflection[name]
            if neg is None and self.lower[hand]:
                neg, pos, d = pos, jog_key(2, -1), -d
            self._credit[name] += self.rate * abs(d) * dt
            n = int(self._credit[name])
            self._credit[name] -= n
            key = pos if d > 0 else neg
            if key is not None:
                self._pending[hand] += [key] * n

    def poll(self, t: float) -> dict[str, bool]:
        """Button states (a ButtonSource); also turns the sticks' deflection since the last poll into jog keys."""
        self._read(t)
        return dict(self.state)

    def side(self, name: str) -> _GamepadStream:
        """The jog keys of hand `name` (filled by poll)."""
        return _GamepadStream(self, name)

    def close(self) -> None:
        """Release the input device."""
        self.device.close()


def find_gamepad() -> EvdevGamepad | None:
    """The first gamepad present, or None (no `evdev` package, no input devices, or none is a gamepad)."""
    try:
        return EvdevGamepad()
    except (RuntimeError, OSError):
        return None


class _GamepadStream:
    def __init__(self, pad: EvdevGamepad, name: str) -> None:
        self.pad, self.name = pad, name

    def keys(self) -> list[str]:
        out, self.pad._pending[self.name] = self.pad._pending[self.name], []
        return out
