"""The keyboard: the one key map, a non-blocking terminal key reader, pedals from keys and the jog keys' routing.

Keys reach a KeyReader from the terminal and from every registered key feed (`add_key_feed`: e.g. the operator
view's window, so keys typed with the window focused count too). KeyboardButtons turns keys into pedal buttons,
HandKeys routes jog keys to the hand they move (Tab switches, 1 = left, 2 = right).
"""

from __future__ import annotations

import collections
import os
import select
import sys
import threading

from cdpr_gym.inputs.buttons import check_button
from cdpr_gym.master.device import PEDAL_BUTTONS

__all__ = ["JOG_KEYS", "HAND_KEYS", "CLUTCH_KEYS", "EVENT_KEYS", "STOP_KEYS", "KEY_MAP", "RECORD_KEYS", "TELEOP_KEYS",
           "jog_key", "add_key_feed", "remove_key_feed", "KeyFeed", "KeyReader", "KeyboardButtons", "HandKeys",
           "AnyKeys"]


# ------------------------------------------------------------------------------------------ the one key map
#: jog keys: key → (hand-target component, direction); components x, y, z (a KeyboardTarget step each, 1 cm), roll,
#: pitch, yaw, trigger, rotation (0.05 rad each)
JOG_KEYS = {"w": (0, 1), "s": (0, -1), "a": (1, 1), "d": (1, -1), "e": (2, 1), "c": (2, -1),
            "u": (3, 1), "j": (3, -1), "i": (4, 1), "k": (4, -1), "o": (5, 1), "l": (5, -1),
            "t": (6, 1), "g": (6, -1), "y": (7, 1), "h": (7, -1)}
#: keys that choose the hand the jog keys move (Tab: the other one)
HAND_KEYS = {"\t": None, "1": "left", "2": "right"}
#: the clutch of both hands, a toggle (terminals give no key-up)
CLUTCH_KEYS = {" ": "clutch"}
#: a recording's episode events, momentary buttons
EVENT_KEYS = {"n": "keep", "r": "rerecord", "x": "discard", "q": "stop", "\x1b": "stop"}
#: the one event of a session that records nothing
STOP_KEYS = {"q": "stop", "\x1b": "stop"}

_KEY_NAMES = {"\t": "Tab", " ": "space", "\x1b": "Esc"}
_EVENT_NAMES = {"keep": "keep", "rerecord": "re-record", "discard": "discard", "stop": "stop"}


def jog_key(component: int, direction: int) -> str:
    """The jog key of a hand-target component (0..7) and direction (+1 / -1)."""
    return next(k for k, v in JOG_KEYS.items() if v == (component, direction))


def _keys_of(table: dict, value) -> str:
    return ", ".join(_KEY_NAMES.get(k, k) for k, v in table.items() if v == value)


def _event_help(table: dict) -> tuple[tuple[str, str], ...]:
    """(keys, what they do) lines of an event key table: the momentary buttons on one line, stop on its own."""
    events = [e for e in _EVENT_NAMES if e != "stop" and e in table.values()]
    lines = [(" / ".join(_keys_of(table, e) for e in events), " / ".join(_EVENT_NAMES[e] for e in events))]
    return tuple(line for line in lines if line[0]) + ((_keys_of(table, "stop"), "stop"),)


def _jog(components) -> str:
    return ", ".join(f"{jog_key(c, 1)} / {jog_key(c, -1)}" for c in components)


#: the key map as the view's overlay and the README show it: (keys, what they do)
KEY_MAP = (
    (_jog((0, 1, 2)), "hand x, y, z (1 cm)"),
    (_jog((3, 4, 5)), "hand roll, pitch, yaw"),
    (_jog((6, 7)), "trigger, rotation"),
    (", ".join(_KEY_NAMES.get(k, k) for k in HAND_KEYS), "jog the other / left / right hand"),
    (_keys_of(CLUTCH_KEYS, "clutch"), "clutch (both hands)"),
)
RECORD_KEYS = _event_help(EVENT_KEYS)
TELEOP_KEYS = _event_help(STOP_KEYS)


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
    """Pedals from keys: `toggle` keys latch (default CLUTCH_KEYS: space → clutch), `momentary` keys (default
    EVENT_KEYS) press a button for `hold_s` s after each key (terminals give no key-up). Keys not mapped are kept
    in `unmapped` for others
    (e.g. a keyboard hand jog) to consume."""

    def __init__(
        self,
        reader: KeyReader | None = None,
        toggle: dict[str, str] | None = None,
        momentary: dict[str, str] | None = None,
        hold_s: float = 0.3,
    ) -> None:
        self.reader = reader or KeyReader()
        self.toggle = CLUTCH_KEYS if toggle is None else toggle
        self.momentary = EVENT_KEYS if momentary is None else momentary
        for name in list(self.toggle.values()) + list(self.momentary.values()):
            check_button(name)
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


class HandKeys:
    """Routes jog keys to one hand at a time: `side(name)` is that hand's key stream (anything with keys(), for a
    KeyboardTarget). switch keys: Tab toggles the jogged hand, 1 = left, 2 = right. keys: the upstream (e.g. a
    KeyboardButtons' unmapped keys); active: the hand the jog keys move now."""

    def __init__(self, keys, active: str = "right") -> None:
        self.upstream = keys
        self.active = active
        self._pending = {"left": [], "right": []}

    def _pull(self) -> None:
        for key in self.upstream.keys():
            if key in HAND_KEYS:
                self.active = HAND_KEYS[key] or ("left" if self.active == "right" else "right")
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
