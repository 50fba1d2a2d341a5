"""Adaptive DVS sampling: the rule that cuts a packet into samples (ESIM's bound on image motion)."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from evservo.sensor.sampling import DVSSamplingConfig, samples_per_packet

CFG = DVSSamplingConfig()


def test_a_still_image_takes_one_sample_per_millisecond():
    assert samples_per_packet(0.0, 1e-3, CFG) == 1
    assert samples_per_packet(0.0, 8e-3, CFG) == 8  # a 125 Hz packet still takes a sample every 1 ms


def test_fast_motion_takes_more_samples_within_the_bounds():
    assert samples_per_packet(0.5, 1e-3, CFG) == 1
    assert samples_per_packet(0.51, 1e-3, CFG) == 2
    assert samples_per_packet(2.2, 1e-3, CFG) == 5
    assert samples_per_packet(100.0, 1e-3, CFG) == 10  # never finer than 0.1 ms


@given(motion=st.floats(0.0, 50.0), packet_ms=st.integers(1, 20))
def test_property_the_motion_per_sample_is_bounded_unless_the_finest_sample_is_reached(motion, packet_ms):
    packet = packet_ms * 1e-3
    n = samples_per_packet(motion, packet, CFG)
    assert packet / n <= CFG.max_period_s + 1e-12
    assert packet / n >= CFG.min_period_s - 1e-12
    assert motion / n <= CFG.max_motion_px + 1e-9 or packet / n <= CFG.min_period_s + 1e-12


@pytest.mark.parametrize("kwargs", [{"max_motion_px": 0.0}, {"min_period_s": 2e-3}, {"max_period_s": 1.0}])
def test_bad_sampling_config_names_the_field(kwargs):
    with pytest.raises(ValueError, match="DVSSamplingConfig"):
        DVSSamplingConfig(**kwargs)


def test_a_non_positive_packet_is_refused():
    with pytest.raises(ValueError, match="packet_s"):
        samples_per_packet(1.0, 0.0, CFG)
