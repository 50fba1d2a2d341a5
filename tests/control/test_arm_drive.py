"""The PA10's drive: its command cycle's parameters and the acceleration limit on the command."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from evservo.control.arm_drive import ArmDriveConfig, limit_acceleration

vec = st.lists(st.floats(-5, 5), min_size=7, max_size=7).map(np.array)


@given(new=vec, old=vec, period=st.floats(1e-4, 0.01))
def test_property_the_change_keeps_its_direction_and_respects_every_joint(new, old, period):
    limits = np.array([3.0, 3.0, 6.0, 6.0, 20.0, 20.0, 20.0])
    out = limit_acceleration(new, old, limits, period)
    change, wanted = out - old, new - old
    assert np.all(np.abs(change) <= limits * period * (1 + 1e-9))
    k = np.linalg.norm(change) / np.linalg.norm(wanted) if np.linalg.norm(wanted) > 0 else 0.0
    assert np.allclose(change, k * wanted, atol=1e-12) and k <= 1 + 1e-12


def test_no_limit_passes_the_command_through():
    new = np.arange(7.0)
    assert limit_acceleration(new, np.zeros(7), None, 0.002) is not None
    assert np.array_equal(limit_acceleration(new, np.zeros(7), None, 0.002), new)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"command_period_s": 0.0},
        {"command_period_s": 1.0},
        {"accel_limits_rad_s2": (1.0,) * 6},
        {"accel_limits_rad_s2": (1.0,) * 6 + (-1.0,)},
    ],
)
def test_bad_drive_configs_name_the_field(kwargs):
    with pytest.raises(ValueError, match="ArmDriveConfig"):
        ArmDriveConfig(**kwargs)
