"""Pedal / button inputs shared by the simulated and the real master.

A button source has `poll(t) -> dict[str, bool]` for the names in PEDAL_BUTTONS (clutch, keep, rerecord,
discard, stop); t is the caller's clock, s. Sources: ManualButtons (set from code), ScriptedButtons (a timeline),
KeyboardButtons (non-blocking terminal keys), EvdevPedal (a USB foot pedal, when `evdev` is installed), and
AnyButtons (OR of several).
"""

from __future__ import annotations

import bisect
import os
import select
import sys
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
    "evdev_available",
]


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
        """Keys typed since the last call (never blocks)."""
        out = []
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
