"""Pedal / button sources shared by the simulated and the real master.

A button source has `poll(t) -> dict[str, bool]` for the names in PEDAL_BUTTONS (clutch, keep, rerecord,
discard, stop); t is the caller's clock, s. ManualButtons (set from code), ScriptedButtons (a timeline),
AnyButtons (OR of several); the keyboard's and evdev devices' sources are in cdpr_gym.inputs.keyboard / devices.
"""

from __future__ import annotations

import bisect
from collections.abc import Iterable
from typing import Protocol, runtime_checkable

from cdpr_gym.master.device import PEDAL_BUTTONS

__all__ = ["ButtonSource", "ManualButtons", "ScriptedButtons", "AnyButtons"]


def check_button(name: str) -> str:
    """The button name, or ValueError unless it is one of PEDAL_BUTTONS."""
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
        self.state[check_button(name)] = bool(pressed)

    def poll(self, t: float) -> dict[str, bool]:
        return dict(self.state)


class ScriptedButtons:
    """A timeline of (t s, name, pressed) events; poll(t) gives the states after every event at or before t."""

    def __init__(self, events: Iterable[tuple[float, str, bool]]) -> None:
        self.events = sorted((float(t), check_button(n), bool(p)) for t, n, p in events)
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
