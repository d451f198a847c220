"""The serial port under the driver: dynamixel-sdk's PortHandler with a short packet timeout and select() waits."""

from __future__ import annotations

import select
import time
import warnings
from pathlib import Path

from dynamixel_sdk import PortHandler

__all__ = ["Port"]


class Port(PortHandler):
    """SDK PortHandler with a short packet timeout and select() waits instead of a busy spin.

    wait_s accumulates the time spent waiting for bytes (to separate software cost from bus time).
    """

    def __init__(self, port_name: str, latency_ms: float):
        super().__init__(port_name)
        self.latency_ms = latency_ms
        self.slack_ms = 0.0  # added to the packet timeout (a one-motor transaction's retry, outside the cycle)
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
        self.packet_timeout = self.tx_time_per_byte * packet_length + 2.0 * self.latency_ms + 2.0 + self.slack_ms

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
