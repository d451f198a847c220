"""Env benchmark plumbing (tiny step counts; no rate targets asserted)."""

import math
import time

from cdpr_gym.benchmarks import env as bench


def test_ours_rates_are_measured_for_both_cases():
    rates = {}
    for obs_type, steps in (("state", 20), ("pixels_agent_pos", 3)):
        t0 = time.perf_counter()
        rates[obs_type] = bench.ours_steps_per_second(obs_type, steps)
        wall = time.perf_counter() - t0
        # both timed runs of `steps` steps happen inside the call, and the rate is the better one's
        assert 2 * steps / wall < rates[obs_type] < math.inf
    assert rates["pixels_agent_pos"] < rates["state"]  # a rendered 480x640 camera costs time


def test_case_ratio_and_missing_anchor():
    case = bench._case("x", 30.0, 10.0, "n")
    assert case["ratio"] == 3.0 and case["unit"] == "steps/s"
    assert bench._case("x", 30.0, None, "n")["ratio"] is None
