"""The rotation rule: which components IBVS commands, and the loop's servo applying it alike to the
AVF, the event tracker and the frame camera: an isotropic cluster commands no ωz under "gated", an
elongated one does; "always" and "never" ignore the confidence; unknown rules are refused."""

from __future__ import annotations

import math
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest

from evservo.control.arm_drive import ArmDriveConfig
from evservo.control.classical import points_from_axis
from evservo.control.desired import TRACKER_SD, DesiredFeatures
from evservo.control.kinematics import ArmKinematics
from evservo.control.rotation import ROTATION_RULES, check_rotation_rule, commanded_dofs
from evservo.loop.servo import Servo, ServoInput
from evservo.loop.settings import LoopSettings
from evservo.world import assets

DVS, RGB = assets.DVS_FRAME, assets.RGB_FRAME
K = np.array([[115.0, 0.0, 63.5], [0.0, 115.0, 63.5], [0.0, 0.0, 1.0]])


def test_commanded_dofs_follow_the_rule_and_the_threshold():
    assert commanded_dofs("gated", 0.7, 0.5) == "planar"
    assert commanded_dofs("gated", 0.5, 0.5) == "planar"  # at the threshold: confident
    assert commanded_dofs("gated", 0.49, 0.5) == "translation"
    assert commanded_dofs("gated", None, 0.5) == "translation"  # unknown: no rotation
    assert commanded_dofs("gated", math.nan, 0.0) == "translation"
    for c in (None, 0.0, 1.0):
        assert commanded_dofs("always", c, 0.5) == "planar"
        assert commanded_dofs("never", c, 0.5) == "translation"


@pytest.mark.parametrize("bad", ["Gated", "planar", "", None, 1])
def test_an_unknown_rule_is_refused_naming_the_choices(bad):
    with pytest.raises(ValueError, match=r"rotation_rule must be one of \('gated', 'always', 'never'\).*got"):
        check_rotation_rule(bad)
    with pytest.raises(ValueError, match="LoopSettings.rotation_rule must be one of"):
        LoopSettings(rotation_rule=bad)


@pytest.mark.parametrize("bad", [-0.01, 1.01, math.nan])
def test_a_threshold_outside_0_1_is_refused_by_the_settings(bad):
    with pytest.raises(ValueError, match=r"LoopSettings.axis_confidence_min must be a number in \[0, 1\]"):
        LoopSettings(axis_confidence_min=bad)


def _servo_and_inputs():
    kin = ArmKinematics()
    q = kin.home_q
    poses = kin.camera_poses(q)
    return kin, Servo(kin, ArmDriveConfig(), q, 1e-3), q, poses


GOAL = points_from_axis((63.5, 63.5), (63.5 + 18.0, 63.5))  # s_d: centred, axis along +x
SEEN = points_from_axis((70.0, 60.0), (70.0 + 18.0 * math.cos(0.3), 60.0 + 18.0 * math.sin(0.3)))
"""The features seen: off centre and turned by 0.3 rad, so IBVS wants both translation and ωz."""


def _command(source: str, confidence: float, rule: str) -> np.ndarray:
    kin, servo, q, poses = _servo_and_inputs()
    sd = DesiredFeatures(GOAL, np.array([63.5, 63.5]))
    feats = SimpleNamespace(points_px=SEEN, axis_confidence=confidence, velocity_px_s=np.zeros(2))
    settings = LoopSettings(rotation_rule=rule, source="tracker" if source == "tracker" else "avf")
    result = SimpleNamespace(avf=feats, tracker=feats)
    frames = SimpleNamespace(current=SimpleNamespace(features=feats, mid_s=0.0))
    stage = 3 if source == "frame" else 2
    inputs = ServoInput(
        t_s=0.0,
        stage=stage,
        pipeline_result=result,
        frames=frames,
        q=q,
        camera_poses=poses,
        depths_m={DVS: 0.5, RGB: 0.5},
        s_d={DVS: sd, RGB: sd, TRACKER_SD: sd},
        settings=settings,
    )
    servo.command(inputs, {DVS: K, RGB: K})
    assert servo.rotating == (servo.twist[5] != 0.0)
    return servo.twist


@pytest.mark.parametrize("source", ["avf", "tracker", "frame"])
def test_the_gate_commands_wz_only_for_a_confident_axis_for_every_source(source):
    isotropic = _command(source, 0.05, "gated")
    assert isotropic[5] == 0.0 and np.hypot(*isotropic[:2]) > 0
    elongated = _command(source, 0.9, "gated")
    assert elongated[5] != 0.0 and np.hypot(*elongated[:2]) > 0
    # the old behaviour and translation only, whatever the confidence
    assert _command(source, 0.05, "always")[5] == pytest.approx(elongated[5])
    assert _command(source, 0.9, "never")[5] == 0.0
    np.testing.assert_allclose(_command(source, 0.9, "never"), isotropic)


def test_the_rules_are_the_documented_three():
    assert ROTATION_RULES == ("gated", "always", "never")
    assert LoopSettings().rotation_rule == "gated"
    assert replace(LoopSettings(), rotation_rule="always").rotation_rule == "always"
