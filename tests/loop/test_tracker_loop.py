"""The event tracker as stage 2's source in the closed loop: the arm's first command follows the
first signal event by the time the tracker needs to track a cluster.

Model parameters of the figures below: DVS packets of 1 ms, the sensor ideal but for threshold
mismatch (σ 0.02; no background noise, so the first event is the robot's), the tracker's defaults
(a cluster is supported at 10 events of support, TrackerConfig.support_threshold, and tracked once it
has lived one position time constant, 25 ms, TrackerConfig.tracked_min_age_taus), events mode.
Measured (sudden start at 0.3 and 0.9 m/s, 5 m/s²): the first event 11.2 ms after the onset on the
two-tone top and 5.9 ms on the textured one; the first command 26.8 ms and 27.1 ms after it, at the
end of the packet in which the first cluster has lived 25 ms, whatever the speed (the start's first
millimetres are the same). Under the old rule (tracked_min_age_taus = 0: tracked from the event that
makes it supported) 2.8 ms and 6.1 ms, at the end of the packet that completes the support.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from evservo.loop import ClosedLoop, builtin
from evservo.pipeline.tracker_config import TrackerConfig
from evservo.sensor import SensorConfig

pytestmark = pytest.mark.slow  # closed-loop runs

MEASURED_MS = {
    (1.0, "sudden-start"): 26.83,
    (1.0, "sudden-start-textured"): 27.11,
    (0.0, "sudden-start"): 2.83,
    (0.0, "sudden-start-textured"): 6.11,
}
"""(tracked_min_age_taus, scenario) → the first command after the first event, ms."""


def _first_event_and_command(name: str, speed: float, taus: float = 1.0) -> tuple[float, float, int]:
    sc = builtin(name).with_overrides(
        mode="events", source="tracker", speed_m_s=speed, duration_s=0.6, tracked_min_age_taus=taus
    )
    sc = dataclasses.replace(sc, sensor=SensorConfig(noise_rate_hz=0.0))
    loop = ClosedLoop(sc)
    first_event = first_command = None
    stage_at_command = None
    while loop.snapshot.sim_time_s < sc.duration_s - 1e-9 and first_command is None:
        snap = loop.step()
        if first_event is None and snap.n_events:
            first_event = snap.pipeline_result.events["t"][0] * 1e-6
        if np.linalg.norm(snap.twist_cmd[:3]) > 0:
            first_command, stage_at_command = snap.sim_time_s, snap.stage
    loop.close()
    return first_event, first_command, stage_at_command


@pytest.mark.parametrize("taus", [1.0, 0.0])
@pytest.mark.parametrize("name", ["sudden-start", "sudden-start-textured"])
def test_the_tracker_commands_the_arm_a_few_packets_after_the_first_event(name, taus):
    for speed in (0.3, 0.9):
        first_event, first_command, stage = _first_event_and_command(name, speed, taus)
        assert first_event is not None and first_command is not None and stage == 2
        assert first_event > builtin(name).target.motion_onset_s  # no noise: the first event is the robot's
        latency_ms = 1e3 * (first_command - first_event)
        assert 0 < latency_ms <= MEASURED_MS[(taus, name)] + 1.0  # measured, plus one packet
        if taus > 0:  # never before the cluster can have lived its age since the first event
            assert latency_ms >= taus * TrackerConfig().position_tau_us * 1e-3
