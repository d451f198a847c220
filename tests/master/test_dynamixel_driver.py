"""The Dynamixel driver against the emulator process, through the real dynamixel-sdk and pyserial on a pty."""

import copy
import dataclasses
import math
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from cdpr_gym.config import shipped
from cdpr_gym.core.geometry import ConfigError
from cdpr_gym.master.device import HandCommand, MasterDevice, SimulatedDevice
from cdpr_gym.master.dynamixel.config import DynamixelConfig
from cdpr_gym.master.dynamixel.hand import DynamixelError, DynamixelFault, DynamixelHand
from cdpr_gym.master.dynamixel.master import DynamixelMaster
from cdpr_gym.master.dynamixel.protocol import build_status
from cdpr_gym.testbench.emulator import EmulatorProcess

BASE = yaml.safe_load(shipped("dynamixel.yaml").read_text())
SPOOLS = list(range(1, 9))
GIMBAL = list(range(9, 14))
ONE_HAND = [{"id": i, "model": 1190} for i in SPOOLS] + [{"id": i, "model": 1230} for i in GIMBAL]


#: The emulator answers from a Python process that shares the CPU: on a loaded machine (a load of 4 and more on
#: 2 cores) its reply can come 10-20 ms late. The tests give the packet timeout that slack (wire time + 2·10 ms +
#: 2 ms) and the cycle a retry budget of 200 ms; the shipped values are for a real U2D2 (latency timer 1 ms).
MARGIN = {"latency_timer_ms": 10, "cycle_budget_ms": 200.0}


def config(port: str, right_port: str | None = None, **overrides) -> DynamixelConfig:
    """The shipped config on emulator ports, with top-level overrides (safe_state zero: motors at rest)."""
    data = copy.deepcopy(BASE)
    data.update({"safe_state": "zero", **MARGIN, **overrides})
    data["hands"]["left"]["port"] = port
    data["hands"]["right"]["port"] = right_port or port
    return DynamixelConfig.from_dict(data)


def emulator(**kw) -> EmulatorProcess:
    return EmulatorProcess({"motors": ONE_HAND, **kw})


@pytest.fixture
def emu():
    with emulator() as e:
        yield e


def started(port: str, **overrides) -> DynamixelHand:
    cfg = config(port, **overrides)
    hand = DynamixelHand(cfg.hands["left"], cfg)
    hand.start()
    return hand


def ma(tension: float) -> float:
    """Spool goal current magnitude for a tension, mA (shipped spool radius and torque constant)."""
    return tension * 0.0085 / 0.146 * 1000


def motors(emu) -> dict[int, dict]:
    return {int(k): v for k, v in emu.control("state")["motors"].items()}


def wait_for(condition, timeout: float = 5.0) -> bool:
    """Poll `condition` until it holds or `timeout` s pass (a bound on waiting, not a timing assertion)."""
    t_end = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > t_end:
            return False
        time.sleep(0.01)
    return True


def stall_host(hand, seconds: float = 0.3) -> None:
    """The whole host goes silent (no loop, no host watchdog thread) for longer than the Bus Watchdog (100 ms)."""
    hand._stop.set()
    hand._watchdog.join()
    time.sleep(seconds)


def test_startup_sequence(emu):
    hand = started(emu.port)
    try:
        assert hand.fast  # the emulator answers fast sync read
        assert hand.firmware == {i: 52 for i in SPOOLS + GIMBAL}
        log = emu.control("log")["log"]
        assert all(err == 0 for *_, err in log)
        for dxl_id in SPOOLS + GIMBAL:
            seq = [(name, value) for i, name, value, _ in log if i == dxl_id]
            names = [n for n, _ in seq]
            off, on = names.index("torque_enable"), len(names) - 1 - names[::-1].index("torque_enable")
            assert seq[off] == ("torque_enable", 0) and seq[on] == ("torque_enable", 1)
            eeprom = {n: v for n, v in seq[off:on] if n in ("return_delay_time", "operating_mode", "current_limit",
                                                            "drive_mode")}
            limit = 1470 if dxl_id in SPOOLS else (400 if dxl_id == 12 else 600)
            assert eeprom == {"return_delay_time": 0, "operating_mode": 0, "current_limit": limit, "drive_mode": 0}
        state = motors(emu)
        assert all(state[i]["bus_watchdog"] == 5 for i in SPOOLS)
        assert all(state[i]["bus_watchdog"] == 0 for i in GIMBAL)
        assert all(state[i]["torque_enable"] == 1 for i in SPOOLS + GIMBAL)
        reading = hand.read()
        assert reading.ok and reading.delta_l.shape == (8,) and reading.gimbal.shape == (5,)
    finally:
        hand.close()
    assert all(m["torque_enable"] == 0 for m in motors(emu).values())


def test_fast_sync_read_fallback():
    with emulator(fast_sync_read=False) as emu:
        hand = started(emu.port)
        try:
            assert not hand.fast
            assert hand.read().ok
        finally:
            hand.close()


def test_wrong_model_and_missing_motor_at_startup():
    wrong = [dict(m, model=1230) if m["id"] == 3 else m for m in ONE_HAND]
    with EmulatorProcess({"motors": wrong}) as emu:
        with pytest.raises(DynamixelError, match=r"left spool 3 \(id 3\): model 1230 \(XC330-M181\), expected 1190"):
            started(emu.port)
    with emulator(faults={"missing": [11]}) as emu:
        with pytest.raises(DynamixelError, match=r"left gimbal yaw \(id 11\): no answer to ping"):
            started(emu.port)


def test_sign_decoding(emu):
    data = copy.deepcopy(BASE)
    data["hands"]["left"]["gimbal"]["joints"]["pitch"]["sign"] = -1
    data["hands"]["left"]["gimbal"]["joints"]["yaw"]["offset"] = 0.25
    data.update(safe_state="zero", **MARGIN)
    data["hands"]["left"]["port"] = data["hands"]["right"]["port"] = emu.port
    cfg = DynamixelConfig.from_dict(data)
    hand = DynamixelHand(cfg.hands["left"], cfg)
    hand.start()
    try:
        r0 = hand.read()
        start = {i: motors(emu)[i]["present_position"] for i in (1, 5)}
        emu.control("set_position", id=1, position=start[1] + 2048)  # direction +1: pays out
        emu.control("set_position", id=5, position=start[5] + 2048)  # direction -1: reels in
        for dxl_id, pulses in ((9, 1024), (10, 1024), (11, 0), (13, -2048)):
            emu.control("set_position", id=dxl_id, position=pulses)
        r = hand.read()
        r_spool = 0.0085
        assert r.spool_counts[0] - r0.spool_counts[0] == 2048
        assert r.spool_counts[4] - r0.spool_counts[4] == -2048
        assert r.delta_l[0] - r0.delta_l[0] == pytest.approx(r_spool * math.pi)
        assert r.delta_l[4] - r0.delta_l[4] == pytest.approx(-r_spool * math.pi)
        assert r.gimbal[[0, 1, 2, 4]] == pytest.approx([math.pi / 2, -math.pi / 2, -0.25, -math.pi])
        # a pulling tension gives a negative goal current on a direction +1 spool: the spool reels in
        def reeling():  # keep writing (a pause > 50 ms puts the host watchdog's safe state in between)
            nonlocal r2
            hand.write(HandCommand(tensions=np.array([10.0] + [0.0] * 7)))
            r2 = hand.read()
            # the cable shortens too: on a loaded box a reading can show the velocity before a whole pulse is reeled
            return hand.currents[0] < -0.3 and hand.velocities[0] < 0 and r2.delta_l[0] < r.delta_l[0]

        r2 = None
        assert wait_for(reeling, 5.0)
        assert motors(emu)[1]["goal_current"] == pytest.approx(-ma(10.0), abs=1)
    finally:
        hand.close()


def test_multi_turn_tracking(emu):
    hand = started(emu.port)
    try:
        r0 = hand.read()
        p0 = motors(emu)[2]["present_position"]
        for k in range(1, 11):  # 10 steps of 3000 pulses = 7.3 turns
            emu.control("set_position", id=2, position=p0 + 3000 * k)
            hand.read()
        emu.control("set_position", id=3, position=2**31 - 100)  # across the int32 wrap
        hand.read()
        emu.control("set_position", id=3, position=2**31 + 100)
        r = hand.read()
        assert motors(emu)[3]["present_position"] < 0  # the register wrapped
        assert r.spool_counts[1] - r0.spool_counts[1] == 30000
        assert r.delta_l[1] - r0.delta_l[1] == pytest.approx(30000 * 2 * math.pi * 0.0085 / 4096)
        r_wrap = hand.read()
        assert r_wrap.spool_counts[2] == r.spool_counts[2]
        hand.close()
        hand.start()  # delta_l restarts from zero at start-up
        assert hand.read().spool_counts[1] == 0
    finally:
        hand.close()


def test_packet_loss_keeps_loop_running():
    with emulator(faults={"drop_rate": 0.05, "corrupt_rate": 0.02}, seed=3) as emu:
        hand = started(emu.port, retries=0)
        try:
            held = 0
            prev = None
            for _ in range(250):
                r = hand.read()
                if not r.ok:
                    held += 1
                    assert np.array_equal(r.delta_l, prev.delta_l)  # the last good reading is held
                else:
                    prev = r
                hand.write(HandCommand(tensions=np.full(8, 2.0)))
            assert held > 0 and hand.counters["read_failures"] == held
            assert hand.counters["read_ok"] == 250 - held and hand.fault is None
            stats = emu.control("state")["stats"]
            assert stats["dropped"] > 0 and stats["corrupted"] > 0
        finally:
            hand.close()


def test_missing_motor_ends_in_safe_state_naming_it(emu):
    hand = started(emu.port, safe_state="pretension", max_failures=4)
    try:
        hand.write(HandCommand(tensions=np.full(8, 15.0)))
        emu.control("fault", id=4, missing=True)
        with pytest.raises(DynamixelFault, match=r"not answering ping: left spool 4 \(id 4\)") as info:
            for _ in range(50):
                hand.write(HandCommand(tensions=np.full(8, 15.0)))
                hand.read()
        assert info.value.missing == [4] and hand.safe
        state = motors(emu)
        assert [abs(state[i]["goal_current"]) for i in SPOOLS if i != 4] == pytest.approx([ma(1.0)] * 7, abs=1)
        assert all(state[i]["goal_current"] == 0 for i in GIMBAL)
        with pytest.raises(DynamixelFault):
            hand.read()
    finally:
        hand.close()


def test_reply_latency_within_and_beyond_the_timeout(emu):
    # packet timeout: wire time + 2·10 ms + 2 ms (MARGIN). The retry runs only while the cycle budget lasts, and on
    # a loaded box one timed-out read alone can outlast the shipped 10 ms, so this test allows the retry a wide budget.
    # The test writes no goal: the host watchdog would send the safe state every 25 ms, each send a Bus Watchdog look
    # that times out at 70 ms too and counts toward the failed reads in a row (on a loaded box 10 of them came before
    # the latency was lifted: a fault). Those looks are test_a_goal_after_a_host_stall…'s subject, not this one's.
    hand = started(emu.port, cycle_budget_ms=200.0, host_watchdog_ms=60_000.0)
    try:
        emu.control("fault", latency_ms=2.0)
        assert all(hand.read().ok for _ in range(5))
        emu.control("fault", latency_ms=70.0)  # beyond the timeout: the read and its retry both time out
        r = hand.read()
        assert not r.ok and hand.counters["read_failures"] == 1 and hand.counters["retries"] == 1
        emu.control("fault", latency_ms=0.0)
        time.sleep(0.3)  # late replies arrive; the next transmit flushes them
        assert hand.read().ok
    finally:
        emu.control("fault", latency_ms=0.0)
        hand.close()


@pytest.mark.parametrize("fast", [True, False])
def test_stray_reply_and_garbage_are_not_taken_as_state(fast):
    with emulator(fast_sync_read=fast) as emu:
        hand = started(emu.port)
        try:
            assert hand.fast == fast
            r0 = hand.read()
            # a late 1-byte status from motor 1 arrives just before the state reply: that attempt fails, the retry reads
            emu.control("fault", prepend=build_status(1, 0, b"\x07").hex())
            r = hand.read()
            assert r.ok and hand.counters["stray_replies"] == 1 and hand.counters["retries"] == 1
            assert np.array_equal(r.spool_counts, r0.spool_counts)
            emu.control("fault", prepend="00ff12fffffd00")  # line noise before the header is skipped
            assert hand.read().ok and hand.counters["retries"] == 1
        finally:
            hand.close()


def test_hardware_error_reported_and_recovered(emu):
    hand = started(emu.port, status_every=5)
    try:
        emu.control("fault", id=2, hardware_error=0x20)
        with pytest.raises(DynamixelFault, match=r"left spool 2 \(id 2\): overload") as info:
            for _ in range(20):
                hand.read()
                hand.write(HandCommand(tensions=np.zeros(8)))
        assert info.value.hardware_errors == {2: ["overload"]}
        hand.recover()
        assert hand.read().ok and motors(emu)[2]["torque_enable"] == 1
    finally:
        hand.close()


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(allow_nan=True, allow_infinity=True, width=64), min_size=8, max_size=8),
       st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=5, max_size=5))
def test_goal_current_never_above_limit_nor_pushing(tensions, gimbal):
    cfg = config("/dev/null")
    hand = DynamixelHand(cfg.hands["left"], cfg)
    goal, _ = hand.command_currents(HandCommand(tensions=np.array(tensions), gimbal_current=np.array(gimbal)))
    for d, g, t in zip(cfg.hands["left"].directions, goal[:8], tensions, strict=True):
        assert abs(g) <= 1470 and g * d <= 0  # pull only: against the pay-out direction
        if 0 < t < math.inf:
            assert abs(g) == pytest.approx(min(ma(t), 1470), abs=1)
        elif not math.isfinite(t):  # tensions_to_currents's rule: NaN, -inf -> f_min, +inf -> f_max
            assert abs(g) == pytest.approx(ma(25.0 if t == math.inf else 1.0), abs=1)
    assert all(abs(g) <= lim for g, lim in zip(goal[8:], (600, 600, 600, 400, 600), strict=True))


@pytest.fixture(scope="module")
def live_hand():
    with emulator() as emu:
        hand = started(emu.port)
        yield emu, hand
        hand.close()


@settings(max_examples=25, deadline=None)
@given(st.lists(st.floats(min_value=-1e6, max_value=1e6), min_size=8, max_size=8))
def test_emulated_goal_current_never_above_limit(live_hand, tensions):
    emu, hand = live_hand
    cmd = HandCommand(tensions=np.array(tensions))
    with hand._lock:  # the host watchdog's safe state must not land between the write and the look
        hand.write(cmd)
        state = emu.control("state")
    goal = hand.command_currents(cmd)[0]
    # every goal is on the bus: a write refused by a tripped Bus Watchdog (a host stalled > 100 ms between
    # examples) was re-armed and sent again by the driver, never passed silently
    assert [state["motors"][str(i)]["goal_current"] for i in SPOOLS] == goal[:8]
    assert state["stats"]["rejected_writes"] == 0 or hand.counters["goals_refused"] > 0
    assert all(state["max_goal_current"][str(i)] <= 1470 for i in SPOOLS)


def test_non_finite_tensions_reach_the_bus_by_the_core_rule(live_hand):
    """NaN and -inf tensions give the pretension's goal current (f_min), +inf the one of f_max: read back from the
    emulated motors' Goal Current."""
    emu, hand = live_hand
    tensions = np.array([np.nan, np.inf, -np.inf, 5.0, 0.0, -3.0, 1e6, 2.0])
    with hand._lock:  # the host watchdog's safe state must not land between the write and the look
        hand.write(HandCommand(tensions=tensions))
        goal = {int(k): v["goal_current"] for k, v in emu.control("state")["motors"].items()}
    want = [ma(1.0), ma(25.0), ma(1.0), ma(5.0), 0, 0, 1470, ma(2.0)]
    for dxl_id, d, w in zip(SPOOLS, BASE["hands"]["left"]["spools"]["directions"], want, strict=True):
        assert goal[dxl_id] == pytest.approx(-d * w, abs=1), dxl_id


def test_host_watchdog_and_bus_watchdog(emu):
    hand = started(emu.port, safe_state="pretension")
    try:
        with hand._lock:  # the host watchdog waits while the test looks
            hand.write(HandCommand(tensions=np.full(8, 20.0)))
            assert abs(motors(emu)[1]["goal_current"]) == pytest.approx(ma(20.0), abs=1)
        time.sleep(0.25)  # the control loop stalls: more than host_watchdog_ms and the bus watchdog (100 ms)
        pre = ma(1.0)

        def safe_and_armed():  # the host watchdog's safe state, and the spools' watchdog fed (or re-armed by it)
            state = motors(emu)
            return (all(abs(abs(state[i]["goal_current"]) - pre) <= 1 for i in SPOOLS)
                    and all(state[i]["bus_watchdog"] == 5 for i in SPOOLS))

        assert wait_for(safe_and_armed)
        assert hand.counters["watchdog_trips"] >= 1 and hand.safe
        with hand._lock:
            hand.write(HandCommand(tensions=np.full(8, 20.0)))
            assert abs(motors(emu)[1]["goal_current"]) > pre and not hand.safe
        # the host goes silent altogether (watchdog thread gone): the spools' bus watchdog trips
        hand._stop.set()
        hand._watchdog.join()
        assert wait_for(lambda: all(m["bus_watchdog"] == -1 for i, m in motors(emu).items() if i in SPOOLS))
        hand.config = dataclasses.replace(hand.config, status_every=1)
        rearmed = hand.counters["bus_watchdog_rearmed"]
        hand.read()  # the status read finds them tripped: re-armed, the last goal sent again
        assert hand.counters["bus_watchdog_rearmed"] - rearmed == 8
        state = motors(emu)
        assert all(state[i]["bus_watchdog"] == 5 for i in SPOOLS)
        assert [state[i]["goal_current"] for i in SPOOLS] == list(hand._last_goal[0][:8])
    finally:
        hand.close()


@pytest.mark.parametrize("read_first", [False, True])
def test_a_goal_after_a_host_stall_longer_than_the_bus_watchdog_is_rearmed_and_resent(emu, read_first):
    """A stall of the whole host (GIL, scheduler) past the Bus Watchdog trips the spools; the sync write after it
    has no status packet, so the driver looks, re-arms and sends the goal again: it reaches the bus in that cycle."""
    hand = started(emu.port)
    try:
        hand.write(HandCommand(tensions=np.full(8, 20.0)))
        stall_host(hand)
        assert wait_for(lambda: all(motors(emu)[i]["bus_watchdog"] == -1 for i in SPOOLS))
        if read_first:  # the loop's order: read, then write
            assert hand.read().ok
        hand.write(HandCommand(tensions=np.full(8, 10.0)))
        state = motors(emu)
        assert [abs(state[i]["goal_current"]) for i in SPOOLS] == pytest.approx([ma(10.0)] * 8, abs=1)
        assert all(state[i]["bus_watchdog"] == 5 for i in SPOOLS)
        assert hand.counters["goals_refused"] >= 1 and hand.counters["bus_watchdog_rearmed"] >= 8
        assert emu.control("state")["stats"]["rejected_writes"] >= 8  # the first send was refused, not lost
    finally:
        hand.close()


def test_a_spool_that_cannot_be_rearmed_is_a_fault_naming_it(emu):
    hand = started(emu.port, safe_state="pretension")
    try:
        hand.write(HandCommand(tensions=np.full(8, 20.0)))
        stall_host(hand)
        assert wait_for(lambda: all(motors(emu)[i]["bus_watchdog"] == -1 for i in SPOOLS))
        hand.guard.rearm(hand, [])  # nothing to re-arm: no fault
        emu.control("fault", id=6, missing=True)
        with pytest.raises(DynamixelFault, match=r"left spool 6 \(id 6\)"):
            hand.guard.rearm(hand, [6])
        assert hand.fault is not None and hand.safe
        with pytest.raises(DynamixelFault):
            hand.write(HandCommand(tensions=np.full(8, 20.0)))
    finally:
        hand.close()


def test_gimbal_mode_switch_sequence(emu):
    hand = started(emu.port)
    try:
        emu.control("log", clear=True)
        goal = np.array([0.5, -0.3, 0.0, 0.2, 1.0])
        cmd = HandCommand(tensions=np.zeros(8), gimbal_mode="position", gimbal_goal=goal)
        hand.write(cmd)
        state = motors(emu)
        assert all(state[i]["operating_mode"] == 5 and state[i]["torque_enable"] == 1 for i in GIMBAL)
        assert all(state[i]["operating_mode"] == 0 for i in SPOOLS)
        log = emu.control("log", clear=True)["log"]
        assert all(err == 0 for *_, err in log)
        for dxl_id in GIMBAL:
            names = [n for i, n, _, _ in log if i == dxl_id]
            assert names == ["torque_enable", "operating_mode", "goal_current", "goal_position", "torque_enable"]
        t_end = time.monotonic() + 1.0
        while time.monotonic() < t_end:
            hand.write(cmd)
            r = hand.read()
        assert r.gimbal == pytest.approx(goal, abs=0.03)
        hand.write(HandCommand(tensions=np.zeros(8), gimbal_current=np.array([0.1, 0, 0, 0, 0])))
        state = motors(emu)
        assert all(state[i]["operating_mode"] == 0 and state[i]["torque_enable"] == 1 for i in GIMBAL)
        assert state[9]["goal_current"] == 100 and state[10]["goal_current"] == 0
        assert hand.counters["mode_switches"] == 2
    finally:
        hand.close()


def test_stuck_port_in_use_flag_cleared(emu):
    hand = started(emu.port)
    try:
        hand.port.is_using = True  # as left by an exception between tx and rx
        assert hand.read().ok
        assert hand.counters["port_busy_cleared"] == 1
    finally:
        hand.close()


def test_master_device_two_hands_and_pedal():
    with emulator() as left, emulator() as right:
        data = copy.deepcopy(BASE)
        data.update(safe_state="zero", **MARGIN)
        data["hands"]["left"]["port"], data["hands"]["right"]["port"] = left.port, right.port
        data["hands"]["right"]["pedal"]["clutch"] = {"joint": "trigger", "above": 0.5}
        master = DynamixelMaster(DynamixelConfig.from_dict(data))
        try:
            assert isinstance(master, MasterDevice) and not isinstance(master, SimulatedDevice)  # wall clock
            right.control("set_position", id=12, position=512)  # trigger 0.785 rad
            lr, rr = master.read()
            assert lr.ok and rr.ok and rr.buttons == {"clutch": True} and lr.buttons == {}
            master.write(HandCommand(tensions=np.full(8, 3.0)), HandCommand(tensions=np.full(8, 4.0)))
            assert abs(motors(left)[1]["goal_current"]) < abs(motors(right)[1]["goal_current"])
        finally:
            master.close()
        assert all(m["torque_enable"] == 0 for m in motors(right).values())


@pytest.mark.parametrize(
    "path,value,field",
    [
        (("hands", "left", "spools", "directions"), [1, 2, 1, 1, -1, -1, -1, -1], r"spools\.directions\[1\]"),
        (("hands", "left", "spools", "current_limit"), 2.5, r"hands\.left\.spools\.current_limit"),
        (("hands", "left", "gimbal", "joints", "roll", "id"), 3, r"gimbal\.joints\.roll\.id: motor id 3 used twice"),
        (("hands", "right", "pedal", "brake"), None, r"hands\.right\.pedal\.brake: unknown button"),
        (("hands", "left", "gimbal", "mode"), "torque", r"hands\.left\.gimbal\.mode"),
        (("safe_state",), "float", r"dynamixel\.safe_state"),
        (("baudrate",), 4_500_000, r"dynamixel\.baudrate"),
        (("hands", "left", "spools", "radius"), 0.01, r"hands\.left\.spools\.radius: unknown field"),
        (("hands", "left", "spools", "spool_radius"), 0.01, r"spools\.spool_radius: 0.01 differs from geometry"),
        (("hands", "left", "geometry"), "/nope.yaml", r"hands\.left\.geometry: cannot load"),
    ],
)
def test_bad_config_names_field(path, value, field):
    data = copy.deepcopy(BASE)
    node = data
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    with pytest.raises(ConfigError, match=field):
        DynamixelConfig.from_dict(data)


@pytest.mark.hardware
def test_hardware_scan_and_cycle():
    """On real U2D2s (the ports in the shipped config): start, read, write pretension, close."""
    cfg = DynamixelConfig.default()
    absent = [h.port for h in cfg.hands.values() if not Path(h.port).exists()]
    if absent:
        pytest.skip(f"no Dynamixel bus at {', '.join(absent)}")
    master = DynamixelMaster(cfg)
    try:
        left, right = master.read()
        assert left.ok and right.ok
        master.write(HandCommand(tensions=np.full(8, 1.0)), HandCommand(tensions=np.full(8, 1.0)))
    finally:
        master.close()
