"""One emulated X330 motor: its control table (EEPROM + RAM) and what a write to it does.
"""

from __future__ import annotations

import struct

from cdpr_gym.master.dynamixel.protocol import (
    ITEMS,
    MODE_ONE_TURN,
    MODELS,
    OPERATING_MODES,
    PULSES_PER_REV,
    TABLE_SIZE,
    Err,
)

__all__ = ["EmulatedMotor"]


GOAL_ITEMS = ("goal_pwm", "goal_current", "goal_velocity", "goal_position")


_ADDR_ITEM = {a: it for it in ITEMS.values() for a in range(it.addr, it.addr + it.size)}


NAME_BY_ADDR = {it.addr: n for n, it in ITEMS.items()}


_FORMATS = {1: "b", 2: "h", 4: "i"}


# name -> (address, reader struct (signed per the table), writer struct (unsigned), mask): the hot path's access
_ACCESS = {n: (it.addr, struct.Struct("<" + (_FORMATS[it.size] if it.signed else _FORMATS[it.size].upper())),
               struct.Struct("<" + _FORMATS[it.size].upper()), (1 << (8 * it.size)) - 1) for n, it in ITEMS.items()}


# the physics step's outputs in one pack each: realtime_tick + moving, present current + velocity + position
TICK = (ITEMS["realtime_tick"].addr, struct.Struct("<HB"))


PRESENT = (ITEMS["present_current"].addr, struct.Struct("<HII"))
assert ITEMS["moving"].addr == TICK[0] + 2
assert ITEMS["present_velocity"].addr == PRESENT[0] + 2 and ITEMS["present_position"].addr == PRESENT[0] + 6


# ------------------------------------------------------------------------------------------------- motors
class EmulatedMotor:
    """One motor's control table (bytes) and firmware rules."""

    def __init__(self, dxl_id: int, model: int):
        self.model = MODELS[model]
        self.table = bytearray(TABLE_SIZE)
        self.version = 0  # bumped by every change of the table but the physics step's outputs
        for name, value in self.model.defaults.items():
            self.set(name, value)
        self.set("id", dxl_id)
        self.turn_offset = 0  # pulses added to the plant position (one-turn resets)
        self.offset = 0  # homing offset + turn offset at the last physics step, pulses
        self.heard_at = 0.0  # perf_counter s by which the last packet addressed to this motor had arrived

    @property
    def id(self) -> int:
        return self.table[ITEMS["id"].addr]

    def get(self, name: str) -> int:
        addr, reader, _, _ = _ACCESS[name]
        return reader.unpack_from(self.table, addr)[0]

    def set(self, name: str, value: int) -> None:
        addr, _, writer, mask = _ACCESS[name]
        writer.pack_into(self.table, addr, int(value) & mask)
        self.version += 1

    def reset_ram(self) -> None:
        """Power-on RAM state (reboot): defaults, torque off, errors cleared, position within one turn."""
        self.version += 1
        ram = ITEMS["torque_enable"].addr  # RAM area: torque_enable onwards
        self.table[ram:] = bytes(TABLE_SIZE - ram)
        for name, value in self.model.defaults.items():
            if ITEMS[name].addr >= ram:
                self.set(name, value)

    def write(self, addr: int, data: bytes) -> int:
        """Apply a write as the firmware would; the error number (0 = done)."""
        end = addr + len(data)
        if not data or end > TABLE_SIZE:
            return Err.ACCESS
        items = {_ADDR_ITEM.get(a) for a in range(addr, end)}
        if any(it is None or not it.writable for it in items):
            return Err.ACCESS
        if self.get("torque_enable") and any(it.eeprom for it in items):
            return Err.ACCESS
        new = bytearray(self.table)
        new[addr:end] = data

        def val(name: str) -> int:
            it = ITEMS[name]
            return int.from_bytes(new[it.addr : it.addr + it.size], "little", signed=it.signed)

        touched = {NAME_BY_ADDR[it.addr] for it in items}
        if self.get("bus_watchdog") == -1 and touched & set(GOAL_ITEMS):
            return Err.DATA_RANGE
        limit = val("current_limit")
        if "current_limit" in touched and limit > self.model.max_current:
            return Err.DATA_RANGE
        if "goal_current" in touched and abs(val("goal_current")) > limit:
            return Err.DATA_RANGE
        if "operating_mode" in touched and val("operating_mode") not in OPERATING_MODES:
            return Err.DATA_RANGE
        if "torque_enable" in touched and val("torque_enable") not in (0, 1):
            return Err.DATA_RANGE
        mode_changed = val("operating_mode") != self.get("operating_mode")
        torque_on = val("torque_enable") and not self.get("torque_enable")
        self.table[:] = new
        self.version += 1
        if self.get("hardware_error_status"):  # shutdown: torque stays off until reboot
            self.set("torque_enable", 0)
            torque_on = False
        if mode_changed:  # eManual: gains to defaults, profiles 0, goal PWM/current to their limits
            for name in ("velocity_i_gain", "velocity_p_gain", "position_d_gain", "position_i_gain",
                         "position_p_gain"):
                self.set(name, self.model.defaults[name])
            self.set("profile_velocity", 0)
            self.set("profile_acceleration", 0)
            self.set("goal_current", self.get("current_limit"))
            self.set("goal_pwm", self.get("pwm_limit"))
        if torque_on and self.get("operating_mode") == MODE_ONE_TURN:
            self.one_turn_reset()
        return 0

    def one_turn_reset(self) -> None:
        """Bring Present Position within one turn (position mode entry, reboot)."""
        self.turn_offset -= (self.get("present_position") // PULSES_PER_REV) * PULSES_PER_REV
        self.version += 1
