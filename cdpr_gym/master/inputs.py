"""Pedal / button inputs shared by the simulated and the real master.

A button source has `poll(t) -> dict[str, bool]` for the names in PEDAL_BUTTONS (clutch, keep, rerecord,
discard, stop); t is the caller's clock, s. Sources: ManualButtons (set from code), ScriptedButtons (a timeline),
KeyboardButtons (non-blocking terminal keys), EvdevPedal (a USB foot pedal, when `evdev` is installed), and
AnyButtons (OR of several).

Keys reach a KeyReader from the terminal and from every registered key feed (`add_key_feed`: e.g. the operator
view's window, so keys typed with the window focused count too). HandKeys routes jog keys to the hand they move
(Tab switches, 1 = left, 2 = right); EvdevGamepad turns a gamepad's sticks into jog keys for both hands.
"""

from __future__ import annotations

import bisect
import collections
import os
import select
import sys
import threading
from collections.abc import Iterable
from typing import Protocol, runtime_checkable

from cdpr_gym.master.device import PEDAL_BUTTONS

__all__ = [
    "ButtonSource",
    "ManualButtons",
    "ScriptedButtons",
    "KeyReader",
    "KeyboardButtons",
    "EvdevPedal",
    "AnyButtons",
    "HandKeys",
    "AnyKeys",
    "EvdevGamepad",
    "find_gamepad",
    "add_key_feed",
    "remove_key_feed",
    "evdev_available",
]


class KeyFeed:
    """Keys typed somewhere other than the terminal (a view window): `put(ch)` from any thread, `take()` all."""

    def __init__(self) -> None:
        self._keys: collections.deque[str] = collections.deque()

    def put(self, ch: str) -> None:
        self._keys.append(ch)

    def take(self) -> list[str]:
        out = []
        while self._keys:
            out.append(self._keys.popleft())
        return out


_FEEDS: list[KeyFeed] = []  # registered key feeds, drained by every KeyReader
_FEEDS_LOCK = threading.Lock()


def add_key_feed(feed: KeyFeed) -> None:
    """Register a key feed: its keys reach every KeyReader.keys() until removed."""
    with _FEEDS_LOCK:
        _FEEDS.append(feed)


def remove_key_feed(feed: KeyFeed) -> None:
    """Unregister a key feed (no error if it was not registered)."""
    with _FEEDS_LOCK:
        if feed in _FEEDS:
            _FEEDS.remove(feed)


def _check(name: str) -> str:
    if name not in PEDAL_BUTTONS:
        raise ValueError(f"button: unknown name {name!r} (known: {', '.join(PEDAL_BUTTONS)})")
    return name


@runtime_checkable
class ButtonSource(Protocol):
    """Anything that gives button states at time t (s)."""

    def poll(self, t: float) -> dict[str, bool]:
        """States by name; names not given count as released."""
        ...


class ManualButtons:
    """Buttons set from code (operator model, tests): `set('clutch', True)`."""

    def __init__(self) -> None:
        self.state = dict.fromkeys(PEDAL_BUTTONS, False)

    def set(self, name: str, pressed: bool) -> None:
        """Press (True) or release (False) one button."""
        self.state[_check(name)] = bool(pressed)

    def poll(self, t: float) -> dict[str, bool]:
        return dict(self.state)


class ScriptedButtons:
    """A timeline of (t s, name, pressed) events; poll(t) gives the states after every event at or before t."""

    def __init__(self, events: Iterable[tuple[float, str, bool]]) -> None:
        self.events = sorted((float(t), _check(n), bool(p)) for t, n, p in events)
        self._times = [e[0] for e in self.events]

    @classmethod
    def holds(cls, holds: Iterable[tuple[str, float, float]]) -> ScriptedButtons:
        """From (name, start s, end s) intervals during which the button is held."""
        ev = []
        for name, start, end in holds:
            if end < start:
                raise ValueError(f"button hold {name!r}: end {end} before start {start}")
            ev += [(start, name, True), (end, name, False)]
        return cls(ev)

    def poll(self, t: float) -> dict[str, bool]:
        state = dict.fromkeys(PEDAL_BUTTONS, False)
        for _, name, pressed in self.events[: bisect.bisect_right(self._times, t)]:
            state[name] = pressed
        return state


class KeyReader:
    """Non-blocking single-key reader on a terminal (cbreak mode, restored on close); no keys if not a tty."""

    def __init__(self, stream=None) -> None:
        self.stream = stream if stream is not None else sys.stdin
        self._old = None
        try:
            self._fd = self.stream.fileno()
            self.is_tty = os.isatty(self._fd)
        except (AttributeError, OSError, ValueError):
            self._fd, self.is_tty = None, False
        if self.is_tty:
            import termios
            import tty

            self._old = termios.tcgetattr(self._fd)
            tty.setcbreak(self._fd)

    def keys(self) -> list[str]:
        """Keys typed since the last call on the terminal and in the registered key feeds (never blocks)."""
        with _FEEDS_LOCK:
            out = [k for feed in _FEEDS for k in feed.take()]
        while self._fd is not None and select.select([self._fd], [], [], 0)[0]:
            ch = os.read(self._fd, 1)
            if not ch:
                break
            out.append(ch.decode(errors="ignore"))
        return out

    def close(self) -> None:
        """Restore the terminal mode."""
        if self._old is not None:
            import termios

            termios.tcsetattr(self._fd, termios.TCSADRAIN, self._old)
            self._old = None

    def __enter__(self) -> KeyReader:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class KeyboardButtons:
    """Pedals from keys: `toggle` keys latch (default space → clutch), `momentary` keys press a button for
    `hold_s` s after each key (terminals give no key-up). Keys not mapped are kept in `unmapped` for others
    (e.g. a keyboard hand jog) to consume."""

    def __init__(
        self,
        reader: KeyReader | None = None,
        toggle: dict[str, str] | None = None,
        momentary: dict[str, str] | None = None,
        hold_s: float = 0.3,
    ) -> None:
        self.reader = reader or KeyReader()
        self.toggle = {" ": "clutch"} if toggle is None else toggle
        self.momentary = {"k": "keep", "r": "rerecord", "\x1b": "stop", "q": "stop"} if momentary is None else momentary
        for name in list(self.toggle.values()) + list(self.momentary.values()):
            _check(name)
        self.hold_s = float(hold_s)
        self._latched = dict.fromkeys(PEDAL_BUTTONS, False)
        self._until = dict.fromkeys(PEDAL_BUTTONS, -1.0)
        self.unmapped: list[str] = []

    def poll(self, t: float) -> dict[str, bool]:
        for key in self.reader.keys():
            if key in self.toggle:
                name = self.toggle[key]
                self._latched[name] = not self._latched[name]
            elif key in self.momentary:
                self._until[self.momentary[key]] = t + self.hold_s
            else:
                self.unmapped.append(key)
        return {n: self._latched[n] or t <= self._until[n] for n in PEDAL_BUTTONS}

    def keys(self) -> list[str]:
        """The unmapped keys typed since the last call (a KeyboardTarget's `keys`), consumed."""
        out, self.unmapped[:] = list(self.unmapped), []
        return out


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
            _check(name)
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


class AnyButtons:
    """A button is pressed when it is pressed in any of the sources."""

    def __init__(self, *sources: ButtonSource) -> None:
        self.sources = sources

    def poll(self, t: float) -> dict[str, bool]:
        out = dict.fromkeys(PEDAL_BUTTONS, False)
        for src in self.sources:
            for name, pressed in src.poll(t).items():
                out[name] = out.get(name, False) or bool(pressed)
        return out


class HandKeys:
    """Routes jog keys to one hand at a time: `side(name)` is that hand's key stream (anything with keys(), for a
    KeyboardTarget). switch keys: Tab toggles the jogged hand, 1 = left, 2 = right. keys: the upstream (e.g. a
    KeyboardButtons' unmapped keys); active: the hand the jog keys move now."""

    SWITCH = {"\t": None, "1": "left", "2": "right"}

    def __init__(self, keys, active: str = "right") -> None:
        self.upstream = keys
        self.active = active
        self._pending = {"left": [], "right": []}

    def _pull(self) -> None:
        for key in self.upstream.keys():
            if key in self.SWITCH:
                self.active = self.SWITCH[key] or ("left" if self.active == "right" else "right")
            else:
                self._pending[self.active].append(key)

    def side(self, name: str) -> _HandStream:
        """The key stream of hand `name` (left / right)."""
        if name not in self._pending:
            raise ValueError(f"side: {name!r} is not left or right")
        return _HandStream(self, name)


class _HandStream:
    def __init__(self, hands: HandKeys, name: str) -> None:
        self.hands, self.name = hands, name

    def keys(self) -> list[str]:
        self.hands._pull()
        out, self.hands._pending[self.name] = self.hands._pending[self.name], []
        return out


class AnyKeys:
    """The keys of several key streams (anything with keys()), in order."""

    def __init__(self, *streams) -> None:
        self.streams = streams

    def keys(self) -> list[str]:
        return [k for s in self.streams for k in s.keys()]


class EvdevGamepad:
    """A gamepad read through Linux evdev (non-blocking), both hands: the left stick jogs the left hand in x/y,
    the right stick the right hand, the triggers (ABS_Z / ABS_RZ) raise the hands (held with the shoulder
    button: lower); South (A) = clutch, East (B) = keep, West (X) = rerecord, Start = stop. A stick deflection
    d in [-1, 1] beyond `deadzone` gives jog keys at `rate` × |d| keys/s (each a KeyboardTarget step), so the
    gamepad drives the same KeyboardTarget as the keys. `side(name)`: that hand's jog keys; poll(t): buttons.
    path: /dev/input/eventN, or None for the first device with sticks and a South button."""

    # (hand, key at -1, key at +1): stick right = +x of the master (w), stick up (-1) = +y, away from the operator (a)
    AXES = {"ABS_X": ("left", "s", "w"), "ABS_Y": ("left", "a", "d"),
            "ABS_RX": ("right", "s", "w"), "ABS_RY": ("right", "a", "d"),
            "ABS_Z": ("left", None, "e"), "ABS_RZ": ("right", None, "e")}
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
                neg, pos, d = pos, "c", -d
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
