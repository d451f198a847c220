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

__all__ = ["add_key_feed", "remove_key_feed", "KeyReader", "KeyboardButtons", "HandKeys", "AnyKeys"]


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


#: the operator's key map (jog keys move the active hand; Tab / 1 / 2 choose it)
KEY_MAP = (
    ("w / s, a / d, e / c", "hand x, y, z (1 cm)"),
    ("u / j, i / k, o / l", "hand roll, pitch, yaw"),
    ("t / g, y / h", "trigger, rotation"),
    ("Tab, 1, 2", "jog the other / left / right hand"),
    ("space", "clutch (both hands)"),
)


RECORD_KEYS = (("n / r / x", "keep / re-record / discard"), ("q, Esc", "stop"))


TELEOP_KEYS = (("q, Esc", "stop"),)
