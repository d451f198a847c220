"""Dynamixel Protocol 2.0 and the X330 motors: the one module the driver and the emulator share.

Wire format (CRC-16, byte stuffing, packet build/parse), the XL330-M077 / XC330-M181 control table and model
defaults, their units (pulse ↔ rad, velocity and current units), operating modes, and the per-cycle state block.
The driver sends packets through the real dynamixel-sdk; the emulator and the tests use the codec here.
Packet: FF FF FD 00 | ID | LEN_L LEN_H | INST | PARAM… | CRC_L CRC_H, LEN = len(INST..CRC) after stuffing.
"""

from __future__ import annotations

import dataclasses
import math
import struct

import numpy as np

__all__ = [
    "HEADER",
    "BROADCAST_ID",
    "Inst",
    "Err",
    "ALERT_BIT",
    "crc16",
    "stuff",
    "unstuff",
    "build_packet",
    "build_status",
    "build_fast_status",
    "Packet",
    "PacketParser",
    "Item",
    "ITEMS",
    "TABLE_SIZE",
    "Model",
    "MODELS",
    "SPOOL_MODEL",
    "GIMBAL_MODEL",
    "PULSES_PER_REV",
    "PULSE_RAD",
    "VEL_RAD_S",
    "UNITS_PER_AMP",
    "MODE_CURRENT",
    "MODE_ONE_TURN",
    "MODE_POSITION",
    "POSITION_MODES",
    "OPERATING_MODES",
    "STATE_ADDR",
    "STATE_LEN",
    "STATE_DTYPE",
    "decode_state",
    "decode_states",
    "STATUS_ADDR",
    "STATUS_LEN",
    "HW_ERROR_BITS",
    "decode_hw_error",
]

HEADER = b"\xff\xff\xfd\x00"
BROADCAST_ID = 0xFE
ALERT_BIT = 0x80


class Inst:
    """Instruction codes."""

    PING = 0x01
    READ = 0x02
    WRITE = 0x03
    REG_WRITE = 0x04
    ACTION = 0x05
    FACTORY_RESET = 0x06
    REBOOT = 0x08
    CLEAR = 0x10
    STATUS = 0x55
    SYNC_READ = 0x82
    SYNC_WRITE = 0x83
    FAST_SYNC_READ = 0x8A
    BULK_READ = 0x92
    BULK_WRITE = 0x93
    FAST_BULK_READ = 0x9A


class Err:
    """Status packet error numbers (bits 6..0 of the error byte)."""

    RESULT_FAIL = 0x01
    INSTRUCTION = 0x02
    CRC = 0x03
    DATA_RANGE = 0x04
    DATA_LENGTH = 0x05
    DATA_LIMIT = 0x06
    ACCESS = 0x07


def _make_table() -> list[int]:
    table = []
    for i in range(256):
        c = i << 8
        for _ in range(8):
            c = ((c << 1) ^ 0x8005) if c & 0x8000 else (c << 1)
        table.append(c & 0xFFFF)
    return table


_TABLE = _make_table()


def crc16(data: bytes | bytearray, crc: int = 0) -> int:
    """CRC-16/BUYPASS (poly 0x8005, init 0, unreflected) of `data`, continuing from `crc`."""
    for b in data:
        crc = ((crc << 8) ^ _TABLE[((crc >> 8) ^ b) & 0xFF]) & 0xFFFF
    return crc


def stuff(body: bytes) -> bytes:
    """Byte-stuff INST..PARAM: every FF FF FD becomes FF FF FD FD."""
    return body.replace(b"\xff\xff\xfd", b"\xff\xff\xfd\xfd")


def unstuff(body: bytes) -> bytes:
    """Undo byte stuffing: every FF FF FD FD becomes FF FF FD."""
    return body.replace(b"\xff\xff\xfd\xfd", b"\xff\xff\xfd")


def build_packet(dxl_id: int, inst: int, params: bytes = b"") -> bytes:
    """A complete stuffed packet with LEN and CRC."""
    body = stuff(bytes([inst]) + bytes(params))
    head = HEADER + struct.pack("<BH", dxl_id, len(body) + 2)
    pkt = head + body
    return pkt + struct.pack("<H", crc16(pkt))


def build_status(dxl_id: int, error: int, params: bytes = b"") -> bytes:
    """A status (0x55) packet from `dxl_id` with error byte `error`."""
    return build_packet(dxl_id, Inst.STATUS, bytes([error]) + bytes(params))


def build_fast_status(blocks: list[tuple[int, int, bytes]], announced: int | None = None) -> bytes:
    """A fast sync/bulk read reply: one 0xFE status packet of [ERR, ID, DATA, CRC] blocks, not stuffed.

    Each block's CRC is the running CRC of the packet so far; the last one is the packet CRC.
    `announced`: block bytes claimed in LEN (default: all of `blocks`); larger = a chain cut by a silent motor.
    """
    if announced is None:
        announced = sum(len(d) + 4 for _, _, d in blocks)
    pkt = bytearray(HEADER + struct.pack("<BHB", BROADCAST_ID, announced + 1, Inst.STATUS))
    for error, dxl_id, data in blocks:
        pkt += bytes([error, dxl_id]) + bytes(data)
        pkt += struct.pack("<H", crc16(pkt))
    return bytes(pkt)


@dataclasses.dataclass
class Packet:
    """A received packet: id, instruction, unstuffed params (for a status: params[0] is the error byte)."""

    id: int
    inst: int
    params: bytes


class PacketParser:
    """Streaming parser: feed() bytes, get complete packets; skips garbage, counts CRC failures."""

    def __init__(self) -> None:
        self.buf = bytearray()
        self.crc_errors = 0

    def feed(self, data: bytes) -> list[Packet]:
        """Append `data`; return the packets completed by it (bad-CRC packets are dropped and counted)."""
        self.buf += data
        out = []
        while True:
            start = self.buf.find(HEADER)
            if start < 0:
                del self.buf[: max(0, len(self.buf) - 3)]
                return out
            del self.buf[:start]
            if len(self.buf) < 7:
                return out
            length = self.buf[5] | (self.buf[6] << 8)
            if length < 3 or length > 1024:
                del self.buf[:1]
                continue
            total = 7 + length
            if len(self.buf) < total:
                return out
            raw = bytes(self.buf[:total])
            if crc16(raw[:-2]) != (raw[-2] | (raw[-1] << 8)):
                self.crc_errors += 1
                del self.buf[:1]
                continue
            del self.buf[:total]
            body = unstuff(raw[7:-2])
            out.append(Packet(raw[4], body[0], body[1:]))


# ----------------------------------------------------------------------------------------- control tables
@dataclasses.dataclass(frozen=True)
class Item:
    """One control-table item: address, size (bytes), signed, writable, in EEPROM (locked while torque on)."""

    addr: int
    size: int
    signed: bool = False
    writable: bool = True
    eeprom: bool = False


def _e(addr: int, size: int, signed: bool = False, writable: bool = True) -> Item:
    return Item(addr, size, signed, writable, eeprom=True)


# XL330-M077 and XC330-M181 share addresses and sizes (eManual); defaults differ (MODELS).
ITEMS: dict[str, Item] = {
    "model_number": _e(0, 2, writable=False),
    "model_information": _e(2, 4, writable=False),
    "firmware_version": _e(6, 1, writable=False),
    "id": _e(7, 1),
    "baud_rate": _e(8, 1),
    "return_delay_time": _e(9, 1),
    "drive_mode": _e(10, 1),
    "operating_mode": _e(11, 1),
    "secondary_id": _e(12, 1),
    "protocol_type": _e(13, 1),
    "homing_offset": _e(20, 4, signed=True),
    "moving_threshold": _e(24, 4),
    "temperature_limit": _e(31, 1),
    "max_voltage_limit": _e(32, 2),
    "min_voltage_limit": _e(34, 2),
    "pwm_limit": _e(36, 2),
    "current_limit": _e(38, 2),
    "velocity_limit": _e(44, 4),
    "max_position_limit": _e(48, 4),
    "min_position_limit": _e(52, 4),
    "startup_configuration": _e(60, 1),
    "pwm_slope": _e(62, 1),
    "shutdown": _e(63, 1),
    "torque_enable": Item(64, 1),
    "led": Item(65, 1),
    "status_return_level": Item(68, 1),
    "registered_instruction": Item(69, 1, writable=False),
    "hardware_error_status": Item(70, 1, writable=False),
    "velocity_i_gain": Item(76, 2),
    "velocity_p_gain": Item(78, 2),
    "position_d_gain": Item(80, 2),
    "position_i_gain": Item(82, 2),
    "position_p_gain": Item(84, 2),
    "feedforward_2nd_gain": Item(88, 2),
    "feedforward_1st_gain": Item(90, 2),
    "bus_watchdog": Item(98, 1, signed=True),
    "goal_pwm": Item(100, 2, signed=True),
    "goal_current": Item(102, 2, signed=True),
    "goal_velocity": Item(104, 4, signed=True),
    "profile_acceleration": Item(108, 4),
    "profile_velocity": Item(112, 4),
    "goal_position": Item(116, 4, signed=True),
    "realtime_tick": Item(120, 2, writable=False),
    "moving": Item(122, 1, writable=False),
    "moving_status": Item(123, 1, writable=False),
    "present_pwm": Item(124, 2, signed=True, writable=False),
    "present_current": Item(126, 2, signed=True, writable=False),
    "present_velocity": Item(128, 4, signed=True, writable=False),
    "present_position": Item(132, 4, signed=True, writable=False),
    "velocity_trajectory": Item(136, 4, signed=True, writable=False),
    "position_trajectory": Item(140, 4, signed=True, writable=False),
    "present_input_voltage": Item(144, 2, writable=False),
    "present_temperature": Item(146, 1, writable=False),
    "backup_ready": Item(147, 1, writable=False),
}
for _n in range(20):  # indirect address n at 168 + 2n (2 B), indirect data n at 208 + n (FW <= 52 layout)
    ITEMS[f"indirect_address_{_n + 1}"] = Item(168 + 2 * _n, 2)
    ITEMS[f"indirect_data_{_n + 1}"] = Item(208 + _n, 1)
TABLE_SIZE = 228  # bytes of control table (0..227)


@dataclasses.dataclass(frozen=True)
class Model:
    """A motor model: number, name, default control-table values (by item name), max current limit (mA)."""

    number: int
    name: str
    defaults: dict
    max_current: int


_COMMON = {
    "firmware_version": 52,
    "id": 1,
    "baud_rate": 1,
    "return_delay_time": 250,
    "drive_mode": 0,
    "operating_mode": 3,
    "protocol_type": 2,
    "moving_threshold": 10,
    "temperature_limit": 70,
    "max_voltage_limit": 70,
    "min_voltage_limit": 35,
    "pwm_limit": 885,
    "max_position_limit": 4095,
    "min_position_limit": 0,
    "pwm_slope": 140,
    "status_return_level": 2,
    "present_input_voltage": 50,
    "present_temperature": 30,
    "secondary_id": 255,
}
MODELS: dict[int, Model] = {
    1190: Model(
        1190,
        "XL330-M077",
        {**_COMMON, "model_number": 1190, "current_limit": 1750, "velocity_limit": 1620, "shutdown": 0x35,
         "velocity_i_gain": 400, "velocity_p_gain": 40, "position_d_gain": 0, "position_i_gain": 400,
         "position_p_gain": 400},
        1750,
    ),
    1230: Model(
        1230,
        "XC330-M181",
        {**_COMMON, "model_number": 1230, "current_limit": 2352, "velocity_limit": 545, "shutdown": 0x34,
         "velocity_i_gain": 1400, "velocity_p_gain": 100, "position_d_gain": 500, "position_i_gain": 0,
         "position_p_gain": 1200},
        2352,
    ),
}

SPOOL_MODEL = 1190  # XL330-M077: the cable spools
GIMBAL_MODEL = 1230  # XC330-M181: the gimbal joints

# ------------------------------------------------------------------------------------------------- units
PULSES_PER_REV = 4096  # Present/Goal Position pulses per output-shaft revolution
PULSE_RAD = 2.0 * math.pi / PULSES_PER_REV  # rad per position pulse
VEL_RAD_S = 0.229 * 2.0 * math.pi / 60.0  # rad/s per velocity unit (0.229 rpm)
UNITS_PER_AMP = 1000  # current units (Goal/Present Current, Current Limit) per A: 1 mA on X330

# Operating Mode (address 11): 0 current, 1 velocity, 3 position, 4 extended position, 5 current-based position
# (multi-turn, Goal Current bounds the effort), 16 PWM.
MODE_CURRENT = 0
MODE_ONE_TURN = 3  # position within one turn (entering it resets Present Position to one turn)
MODE_POSITION = 5  # the driver's gimbal position mode: current-based, multi-turn
POSITION_MODES = (3, 4, 5)
OPERATING_MODES = (0, 1, 3, 4, 5, 16)

# The per-cycle state block: Present Current (int16, 1/UNITS_PER_AMP A) + Velocity (int32, VEL_RAD_S) +
# Position (int32, PULSE_RAD) at 126..135, one 10-byte record per motor.
STATE_ADDR = 126
STATE_LEN = 10
STATE_DTYPE = np.dtype([("current", "<i2"), ("velocity", "<i4"), ("position", "<i4")])


def decode_states(data: bytes | bytearray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Signed (current, velocity, position) int64 arrays in raw units from consecutive 10-byte state blocks."""
    block = np.frombuffer(bytes(data), dtype=STATE_DTYPE)
    return block["current"].astype(np.int64), block["velocity"].astype(np.int64), block["position"].astype(np.int64)


def decode_state(data: bytes | bytearray | list) -> tuple[int, int, int]:
    """Signed (current mA, velocity 0.229 rpm units, position pulses) of one motor's 10-byte block."""
    return tuple(int(a[0]) for a in decode_states(bytes(data)[:STATE_LEN]))


# Hardware Error Status (70) .. Bus Watchdog (98): the periodic health read.
STATUS_ADDR = 70
STATUS_LEN = 29
HW_ERROR_BITS = {0: "input_voltage", 2: "overheating", 3: "motor_encoder", 4: "electrical_shock", 5: "overload"}


def decode_hw_error(status: int) -> list[str]:
    """Names of the bits set in a Hardware Error Status byte (address 70)."""
    return [name for bit, name in HW_ERROR_BITS.items() if status & (1 << bit)]
