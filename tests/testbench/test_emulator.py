"""Protocol 2.0 codec (CRC vectors, stuffing, parsing) and the emulator driven by the unmodified dynamixel-sdk."""

import os
import signal
import struct
import time

import dynamixel_sdk.port_handler
import pytest
from dynamixel_sdk import (
    COMM_SUCCESS,
    GroupBulkRead,
    GroupBulkWrite,
    GroupSyncRead,
    GroupSyncWrite,
    PacketHandler,
    PortHandler,
)

from cdpr_gym.config import shipped
from cdpr_gym.core.geometry import ConfigError
from cdpr_gym.master.dynamixel.protocol import (
    Err,
    PacketParser,
    build_fast_status,
    build_packet,
    crc16,
    decode_state,
    stuff,
    unstuff,
)
from cdpr_gym.testbench.emulator import Emulator, EmulatorConfig, EmulatorProcess

# (packet without CRC, CRC_L CRC_H) from the eManual Protocol 2.0 page.
CRC_VECTORS = [
    ("FF FF FD 00 01 03 00 01", "19 4E"),
    ("FF FF FD 00 01 07 00 55 00 06 04 26", "65 5D"),
    ("FF FF FD 00 FE 03 00 01", "31 42"),
    ("FF FF FD 00 01 07 00 02 84 00 04 00", "1D 15"),
    ("FF FF FD 00 01 08 00 55 00 A6 00 00 00", "8C C0"),
    ("FF FF FD 00 01 09 00 03 74 00 00 02 00 00", "CA 89"),
    ("FF FF FD 00 01 04 00 55 00", "A1 0C"),
    ("FF FF FD 00 01 03 00 08", "2F 4E"),
    ("FF FF FD 00 01 08 00 10 01 44 58 4C 22", "B1 DC"),
    ("FF FF FD 00 FE 09 00 82 84 00 04 00 01 02", "CE FA"),
    ("FF FF FD 00 FE 11 00 83 74 00 04 00 01 96 00 00 00 02 AA 00 00 00", "82 87"),
    ("FF FF FD 00 FE 0D 00 92 01 90 00 02 00 02 92 00 01 00", "1A 05"),
    ("FF FF FD 00 FE 10 00 93 01 20 00 02 00 A0 00 02 1F 00 01 00 50", "B7 68"),
]


@pytest.mark.parametrize("packet,crc", CRC_VECTORS)
def test_crc_vectors(packet, crc):
    data = bytes.fromhex(packet)
    assert crc16(data).to_bytes(2, "little") == bytes.fromhex(crc)
    # build_packet reproduces the whole packet from id, instruction and params
    assert build_packet(data[4], data[7], data[8:]) == data + bytes.fromhex(crc)


def test_crc_check_value():
    assert crc16(b"123456789") == 0xFEE8


def test_stuffing_round_trip_and_parse():
    # Present Current -1 and Present Velocity -3 put FF FF FD into a status packet
    block = struct.pack("<hii", -1, -3, 2048)
    body = bytes([0x55, 0x00]) + block
    assert stuff(body) != body and unstuff(stuff(body)) == body
    pkt = build_packet(1, 0x55, bytes([0]) + block)
    assert pkt[5] == 0x0F  # LEN counts the stuffing byte
    parser = PacketParser()
    corrupt = bytearray(pkt)
    corrupt[-1] ^= 0xFF
    got = parser.feed(b"\x00\xff\x12" + bytes(corrupt) + pkt[:9]) + parser.feed(pkt[9:])
    assert parser.crc_errors == 1
    assert len(got) == 1 and got[0].id == 1 and got[0].inst == 0x55
    assert decode_state(got[0].params[1:]) == (-1, -3, 2048)


def test_fast_status_running_crc():
    pkt = build_fast_status([(0, 1, b"\x01\x02"), (0, 2, b"\x03\x04")])
    assert pkt[5] | (pkt[6] << 8) == 1 + 2 * (2 + 4)
    assert crc16(pkt[:-2]) == int.from_bytes(pkt[-2:], "little")
    assert crc16(pkt[:12]) == int.from_bytes(pkt[12:14], "little")  # first block's CRC: running


def test_emulator_config_names_field():
    with pytest.raises(ConfigError, match=r"emulator.motors\[1\].model"):
        EmulatorConfig.from_dict({"motors": [{"id": 1, "model": 1190}, {"id": 2, "model": "XM430"}]})
    with pytest.raises(ConfigError, match=r"emulator.faults.drop_rate"):
        EmulatorConfig.from_dict({"motors": [{"id": 1, "model": 1190}], "faults": {"drop_rate": 2}})


@pytest.fixture(autouse=True)
def patient_sdk(monkeypatch):
    """The SDK's own packet-timeout knob (LATENCY_TIMER, ms; timeout = 2·it + 2 ms + wire) at 40 ms instead of 16:
    the emulator answers from a Python process sharing the CPU, late by tens of ms on a loaded machine."""
    monkeypatch.setattr(dynamixel_sdk.port_handler, "LATENCY_TIMER", 40)


@pytest.fixture(scope="module")
def sdk():
    """The default one-hand emulator in a process, and an SDK port on it."""
    with EmulatorProcess() as emu:
        port = PortHandler(emu.port)
        assert port.openPort() and port.setBaudRate(4_000_000)
        yield emu, port, PacketHandler(2.0)
        port.closePort()


def test_ping_models_and_missing(sdk):
    _, port, ph = sdk
    assert ph.ping(port, 1)[:2] == (1190, COMM_SUCCESS)
    assert ph.ping(port, 13)[:2] == (1230, COMM_SUCCESS)
    assert ph.ping(port, 40)[1] != COMM_SUCCESS
    found, result = ph.broadcastPing(port)
    assert result == COMM_SUCCESS and sorted(found) == list(range(1, 14))
    assert found[9] == [1230, 52]


def test_eeprom_locked_while_torque_on(sdk):
    _, port, ph = sdk
    assert ph.write1ByteTxRx(port, 2, 64, 1) == (COMM_SUCCESS, 0)
    assert ph.write1ByteTxRx(port, 2, 11, 0) == (COMM_SUCCESS, Err.ACCESS)
    assert ph.write1ByteTxRx(port, 2, 64, 0) == (COMM_SUCCESS, 0)
    assert ph.write1ByteTxRx(port, 2, 11, 0) == (COMM_SUCCESS, 0)
    assert ph.read1ByteTxRx(port, 2, 11)[0] == 0
    assert ph.write2ByteTxRx(port, 2, 102, 5000)[1] == Err.DATA_RANGE  # above Current Limit
    assert ph.write1ByteTxRx(port, 2, 0, 1)[1] == Err.ACCESS  # read-only model number


def test_signed_goal_current_sync_read_and_bulk(sdk):
    emu, port, ph = sdk
    for dxl_id in (3, 4):
        ph.write1ByteTxRx(port, dxl_id, 9, 0)
        ph.write1ByteTxRx(port, dxl_id, 11, 0)
        ph.write2ByteTxRx(port, dxl_id, 102, 0)  # the mode switch left Goal Current at Current Limit
        ph.write1ByteTxRx(port, dxl_id, 64, 1)
    bulk = GroupBulkWrite(port, ph)
    bulk.addParam(3, 102, 2, list(struct.pack("<h", -50)))
    bulk.addParam(4, 102, 2, list(struct.pack("<h", 50)))
    assert bulk.txPacket() == COMM_SUCCESS
    time.sleep(0.1)  # let the emulated motors respond
    group = GroupSyncRead(port, ph, 126, 10)
    for dxl_id in (3, 4):
        group.addParam(dxl_id)
    for read in (group.txRxPacket, group.fastSyncRead):
        assert read() == COMM_SUCCESS
        c3, v3, _ = decode_state(group.data_dict[3])
        c4, v4, _ = decode_state(group.data_dict[4])
        assert c3 < 0 < c4 and v3 < 0 < v4
    breader = GroupBulkRead(port, ph)
    breader.addParam(3, 102, 2)
    breader.addParam(4, 64, 1)
    for read in (breader.txRxPacket, breader.fastBulkRead):
        assert read() == COMM_SUCCESS
        assert struct.unpack("<h", struct.pack("<H", breader.getData(3, 102, 2)))[0] == -50
        assert breader.getData(4, 64, 1) == 1
    for dxl_id in (3, 4):
        ph.write1ByteTxRx(port, dxl_id, 64, 0)


def test_status_return_level_and_reboot(sdk):
    emu, port, ph = sdk
    ph.write1ByteTxRx(port, 5, 68, 0)  # level 0 applies at once: even this write gets no status
    assert ph.read1ByteTxRx(port, 5, 68)[1] != COMM_SUCCESS  # level 0: reads get no reply
    assert ph.ping(port, 5)[1] == COMM_SUCCESS  # ping always answers
    emu.control("fault", id=5, hardware_error=0x20)
    ph.reboot(port, 5)  # no status at level 0
    assert ph.read1ByteTxRx(port, 5, 68) == (2, COMM_SUCCESS, 0)  # RAM back to defaults
    ph.write1ByteTxRx(port, 6, 64, 0)
    emu.control("fault", id=6, hardware_error=0x20)
    assert ph.read1ByteTxRx(port, 6, 70) == (0x20, COMM_SUCCESS, 0x80)  # alert bit, overload
    assert ph.reboot(port, 6) == (COMM_SUCCESS, 0x80)
    assert ph.read1ByteTxRx(port, 6, 70) == (0, COMM_SUCCESS, 0)


def test_mode_switch_side_effects_and_one_turn_reset(sdk):
    emu, port, ph = sdk
    ph.write1ByteTxRx(port, 10, 64, 0)
    ph.write1ByteTxRx(port, 10, 11, 0)
    emu.control("set_position", id=10, position=3 * 4096 + 500)
    assert ph.read4ByteTxRx(port, 10, 132)[0] == 3 * 4096 + 500  # multi-turn while not in mode 3
    assert ph.write1ByteTxRx(port, 10, 11, 3) == (COMM_SUCCESS, 0)
    assert ph.read2ByteTxRx(port, 10, 102)[0] == 2352  # a mode switch resets Goal Current to Current Limit
    ph.write4ByteTxRx(port, 10, 116, 500)
    assert ph.write1ByteTxRx(port, 10, 64, 1) == (COMM_SUCCESS, 0)
    assert ph.read4ByteTxRx(port, 10, 132)[0] == 500  # torque on in position mode: within one turn
    ph.write1ByteTxRx(port, 10, 64, 0)


def test_shipped_emulator_config_is_the_default():
    path = shipped("dynamixel_emulator.yaml")
    assert EmulatorConfig.from_yaml(path) == EmulatorConfig.default()


def test_emulator_in_process_thread():
    emu = Emulator(EmulatorConfig(motors={7: 1230}))
    port = PortHandler(emu.start_thread())
    try:
        assert port.openPort() and port.setBaudRate(4_000_000)
        ph = PacketHandler(2.0)
        assert ph.ping(port, 7)[:2] == (1230, COMM_SUCCESS)
        assert ph.read2ByteTxRx(port, 7, 38) == (2352, COMM_SUCCESS, 0)
        assert emu.control("state")["motors"]["7"]["current_limit"] == 2352
    finally:
        port.closePort()
        emu.stop()


def test_bus_watchdog_judges_silence_by_when_bytes_arrive():
    """A motor's Bus Watchdog trips when no packet arrived for Bus Watchdog × 20 ms, as the firmware counts: the
    emulator process stopped (starved) while the host keeps writing trips nothing, and every goal written meanwhile
    lands; the host silent trips it (goals refused, Data Range Error, until it is written 0)."""
    with EmulatorProcess({"motors": [{"id": 1, "model": 1190}]}) as emu:
        port = PortHandler(emu.port)
        assert port.openPort() and port.setBaudRate(4_000_000)
        ph = PacketHandler(2.0)
        try:
            assert ph.write1ByteTxRx(port, 1, 64, 1) == (COMM_SUCCESS, 0)  # current mode, torque on
            assert ph.write1ByteTxRx(port, 1, 98, 5) == (COMM_SUCCESS, 0)  # 100 ms
            writer = GroupSyncWrite(port, ph, 102, 2)
            writer.addParam(1, [0, 0])
            gaps, t_prev = [], time.monotonic()
            os.kill(emu.proc.pid, signal.SIGSTOP)  # the emulator starved for ~0.3 s
            try:
                for k in range(1, 31):
                    writer.changeParam(1, [k, 0])
                    writer.txPacket()
                    now = time.monotonic()
                    gaps.append(now - t_prev)
                    t_prev = now
                    time.sleep(0.01)
            finally:
                os.kill(emu.proc.pid, signal.SIGCONT)
            state = emu.control("state")
            if max(gaps) < 0.08:  # the host itself kept within the period (it does unless starved for 80 ms)
                assert state["motors"]["1"]["bus_watchdog"] == 5 and state["stats"]["rejected_writes"] == 0
                assert state["motors"]["1"]["goal_current"] == 30
            t_end = time.monotonic() + 5.0  # the host silent: the watchdog trips
            while emu.control("state")["motors"]["1"]["bus_watchdog"] != -1:
                assert time.monotonic() < t_end, "the Bus Watchdog never tripped"
                time.sleep(0.05)
            assert ph.write2ByteTxRx(port, 1, 102, 7) == (COMM_SUCCESS, Err.DATA_RANGE)
            assert ph.write1ByteTxRx(port, 1, 98, 0) == (COMM_SUCCESS, 0)
            assert ph.write2ByteTxRx(port, 1, 102, 7) == (COMM_SUCCESS, 0)
        finally:
            port.closePort()
