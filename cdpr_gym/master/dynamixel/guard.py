"""The spools' Bus Watchdog seen from the host: when a goal may have met a tripped watchdog, look.

A spool whose Bus Watchdog has tripped (no instruction for Bus Watchdog × 20 ms with torque on: it stops and the
register reads −1) refuses every goal write until the register is written 0, and a goal sync write has no status
packet to say so. The firmware judges silence by when bytes arrive, which the host cannot see; it can bound it. A
sync read that was answered reached every spool at some instant after the host began it, so between the start of
one answered read and the end of a later transmission the spools heard nothing of the host longer than that
interval. A goal written when that interval exceeds half the watchdog period is suspect (whatever stalled the host:
the GIL, the scheduler, a slow rendering frame): the driver then reads Bus Watchdog of every spool, re-arms the
tripped ones and re-sends the goal (cdpr_gym.master.dynamixel.hand), and a spool that cannot be re-armed is a
fault naming it. Nothing passes on a guess: a look that gets no answer leaves the goal suspect for the next one.
"""

from __future__ import annotations

import struct
import time

from dynamixel_sdk import COMM_SUCCESS, GroupSyncRead

from cdpr_gym.errors import DeviceError
from cdpr_gym.master.dynamixel.protocol import ITEMS

__all__ = ["WatchdogGuard"]


class WatchdogGuard:
    """Tracks how long the spools may have heard nothing, and reads their Bus Watchdog when that may have tripped it.

    bus_watchdog: the armed register value (× 20 ms). `suspect`: a goal sent since the last look may have been
    refused. `looks`: Bus Watchdog reads made.
    """

    def __init__(self, port, ph, spool_ids: list[int], bus_watchdog: int, suspect: bool = False):
        self.ids = list(spool_ids)
        self.limit = bus_watchdog * 0.020 / 2.0  # s: half the period, the margin for bytes late on the wire
        self.reader = GroupSyncRead(port, ph, ITEMS["bus_watchdog"].addr, 1)
        for dxl_id in self.ids:
            self.reader.addParam(dxl_id)
        self.suspect = suspect
        self.looks = 0
        self._heard = time.monotonic()  # the spools heard the host at some instant after this

    def heard(self, t_start: float, t_end: float) -> None:
        """A read that reached every spool was begun at t_start and answered by t_end (monotonic s)."""
        self.sent(t_end)
        self._heard = t_start

    def sent(self, t_end: float) -> None:
        """A goal transmission ended by t_end (monotonic s): suspect if the spools may have been silent too long."""
        if t_end - self._heard > self.limit:
            self.suspect = True

    def look(self) -> list[int] | None:
        """Read Bus Watchdog of every spool: the ids that read −1 (tripped), or None when the read got no answer.
        An answer clears `suspect` (a trip is sticky, so every goal sent before it met an armed watchdog, or the
        id is listed)."""
        self.looks += 1
        t0 = time.monotonic()
        try:
            result = self.reader.txRxPacket()
        except IndexError:  # a stray reply the SDK cannot parse (it left the port marked in use)
            self.reader.port.is_using = False
            return None
        if result != COMM_SUCCESS or any(len(self.reader.data_dict[i]) != 1 for i in self.ids):
            return None
        self._heard = t0
        self.suspect = False
        return [i for i in self.ids if struct.unpack("b", bytes(self.reader.data_dict[i]))[0] == -1]

    def confirm(self, hand, goal, goal_pos) -> None:
        """After `hand` (a DynamixelHand) sync wrote `goal` (+ `goal_pos`): while suspect, look; re-arm the tripped
        spools and send the goal again, until an answered look finds every spool armed. A spool that trips again
        at once, three times, is a DynamixelFault naming it; a look without an answer counts toward the failed reads
        in a row (max_failures: the hand's fault naming the missing motors), the goal staying suspect."""
        tripped: list[int] = []
        for _ in range(3):
            if not self.suspect:
                return
            hand._clear_busy()
            tripped = self.look()
            hand.counters["watchdog_looks"] += 1
            if tripped is None:
                hand.counters["watchdog_look_failures"] += 1
                hand._failures += 1
                if hand._failures >= hand.config.max_failures:
                    hand._fail(f"{hand._failures} consecutive failed reads (Bus Watchdog of the spools)")
                return
            if not tripped:
                return
            self.rearm(hand, tripped)
            hand._sync_write(goal, goal_pos)
            self.sent(time.monotonic())
            self.suspect = True  # look at the re-sent goal too
        names = ", ".join(hand.hand.role(i) for i in tripped)
        hand._fail(f"goal refused: {names}: Bus Watchdog tripped again right after re-arming, three times")

    def rearm(self, hand, ids: list[int]) -> None:
        """Re-arm tripped Bus Watchdogs of `hand` (write 0, then the armed value, each acknowledged); a spool that
        does not take it is the hand's DynamixelFault naming it. Counts a refused goal (goals_refused)."""
        hand.counters["goals_refused"] += bool(ids)
        for dxl_id in ids:
            try:
                hand._write_item(dxl_id, "bus_watchdog", 0)
                hand._write_item(dxl_id, "bus_watchdog", hand.config.bus_watchdog)
            except DeviceError as exc:  # DynamixelError: no valid status after the retries
                hand._fail(f"{hand.hand.role(dxl_id)}: its Bus Watchdog tripped (goal refused) and cannot be "
                           f"re-armed ({exc})")
            hand.counters["bus_watchdog_rearmed"] += 1
