"""The latency budget: the frame camera's pipeline and the DVS packet rate as app controls, and
what each loop pays between a motion and the arm's command, in milliseconds.

Pure functions, no viser. :class:`LatencyBudget` holds the four figures a user may change; they
are *scenario* fields (:class:`evservo.loop.Scenario` ``frame_camera`` and ``dvs_rate_hz``), fixed
when a loop is built, so the app applies them at the next reset (:func:`apply_budget` builds the
scenario the next loop runs). Every figure of :func:`loop_budgets` is read from the configs' own
fields and the core's constants, never retyped here:

- events: the packet period ``1 / dvs_rate_hz`` (an event waits at most that long for its packet to
  close), the sensor's ``SensorConfig.latency_us``, and the arm's ``ArmDriveConfig.command_period_s``
  (the command waits at most one cycle). The pipeline's and the controller's compute time is
  *measured* here (the loop's own step timing), shown beside the budget: the simulation does not
  add it to the loop's delay.
- frames: the wait for the next exposure (0 to one frame period), half the exposure (to the
  exposure's midpoint), ``FrameCameraConfig.delay_s`` from the exposure's midpoint to usable
  features (its default is half the exposure + the GigE transfer + the processing:
  :data:`evservo.world.frame_camera.DEFAULT_DELAY_S`), and the arm's command cycle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

from evservo.loop.scenario import DVS_PACKET_RATE_HZ, MAX_DVS_RATE_HZ
from evservo.world import frame_camera as fc

from ..logic.settings_map import SliderSpec

if TYPE_CHECKING:
    from evservo.loop import Scenario


@dataclass(frozen=True)
class LatencyBudget:
    """The controls of the latency budget panel.

    - ``frame_rate_hz`` (Hz): frames per second of the conventional camera;
    - ``exposure_ms`` (ms): its exposure, at most one frame period;
    - ``delay_ms`` (ms): exposure midpoint → features usable by the servo, at least half the exposure;
    - ``dvs_rate_hz`` (Hz): DVS packets per second, the event loop's control rate.

    Checked by the core's own configs (:class:`~evservo.world.frame_camera.FrameCameraConfig`, the
    scenario's ``dvs_rate_hz`` range): a bad combination raises ``ValueError`` saying which rule.
    """

    frame_rate_hz: float = fc.FRAME_RATE_HZ
    exposure_ms: float = fc.EXPOSURE_S * 1e3
    delay_ms: float = fc.DEFAULT_DELAY_S * 1e3
    dvs_rate_hz: float = DVS_PACKET_RATE_HZ

    def __post_init__(self) -> None:
        self.frame_camera(fc.FrameCameraConfig())  # raises the core's message for a bad combination
        v = self.dvs_rate_hz
        if isinstance(v, bool) or not (isinstance(v, (int, float)) and math.isfinite(v) and 10 <= v <= MAX_DVS_RATE_HZ):
            raise ValueError(f"DVS packet rate must be in [10, {MAX_DVS_RATE_HZ:g}] Hz, got {v!r}")

    def frame_camera(self, base: fc.FrameCameraConfig) -> fc.FrameCameraConfig:
        """``base`` with this budget's rate, exposure and delay (its other fields kept)."""
        return replace(
            base, frame_rate_hz=self.frame_rate_hz, exposure_s=self.exposure_ms / 1e3, delay_s=self.delay_ms / 1e3
        )

    @classmethod
    def of(cls, scenario: Scenario) -> LatencyBudget:
        """The budget a scenario runs with now."""
        cam = scenario.frame_camera
        return cls(cam.frame_rate_hz, cam.exposure_s * 1e3, cam.delay_s * 1e3, scenario.dvs_rate_hz)


_AT_RESET = "; takes effect at the next Reset"
BUDGET_SLIDERS: tuple[SliderSpec[LatencyBudget], ...] = (
    SliderSpec(
        "frame_rate",
        "frame rate (Hz)",
        5.0,
        240.0,
        1.0,
        "frames per second of the conventional camera" + _AT_RESET,
        "frame_rate_hz",
    ),
    SliderSpec("exposure", "exposure (ms)", 0.1, 100.0, 0.1, "at most one frame period" + _AT_RESET, "exposure_ms"),
    SliderSpec(
        "delay",
        "frame delay (ms)",
        0.0,
        500.0,
        0.5,
        "exposure midpoint → features usable by the servo; at least half the exposure (33.3 ms = 1 frame at 30 fps)"
        + _AT_RESET,
        "delay_ms",
    ),
    SliderSpec(
        "dvs_rate",
        "DVS packet rate (Hz)",
        50.0,
        10_000.0,
        50.0,
        "the event loop's control rate" + _AT_RESET,
        "dvs_rate_hz",
    ),
)
"""The latency budget panel's sliders, one per :class:`LatencyBudget` field (its GUI units)."""


def frames_delay(frames: float, frame_rate_hz: float = fc.FRAME_RATE_HZ) -> float:
    """A delay of ``frames`` frame periods at ``frame_rate_hz``, in ms (the crossover map's pipelines)."""
    return frames * 1e3 / frame_rate_hz


def apply_budget(scenario: Scenario, budget: LatencyBudget | None) -> Scenario:
    """``scenario`` with the budget's frame camera and DVS packet rate (None: unchanged)."""
    if budget is None:
        return scenario
    return replace(scenario, frame_camera=budget.frame_camera(scenario.frame_camera), dvs_rate_hz=budget.dvs_rate_hz)


@dataclass(frozen=True)
class Budgets:
    """Each loop's budget in ms (see the module docstring); ``frames_wait_ms`` is the range 0..this."""

    packet_ms: float
    sensor_latency_ms: float
    arm_cycle_ms: float
    events_total_ms: float
    frames_wait_ms: float
    half_exposure_ms: float
    frame_delay_ms: float
    frames_min_ms: float
    frames_max_ms: float
    delay_frames: float


def loop_budgets(scenario: Scenario) -> Budgets:
    """The budget of each loop of ``scenario`` (its configs' fields)."""
    cam = scenario.frame_camera
    packet = 1e3 / scenario.dvs_rate_hz
    latency = scenario.sensor.latency_us / 1e3
    arm = scenario.arm_drive.command_period_s * 1e3
    half = cam.exposure_s * 1e3 / 2
    delay = cam.delay_s * 1e3
    wait = cam.period_s * 1e3
    fixed = half + delay + arm
    return Budgets(
        packet, latency, arm, packet + latency + arm, wait, half, delay, fixed, fixed + wait, cam.delay_frames
    )


def budget_markdown(scenario: Scenario, compute_ms: float | None = None, pending: Scenario | None = None) -> str:
    """The budget panel's text for ``scenario`` (the one in force); ``compute_ms``: the pipeline and
    control's measured wall time per packet here; ``pending``: the scenario the next reset builds,
    when it differs."""
    b = loop_budgets(scenario)
    compute = f" · compute here {compute_ms:.2f} ms/packet (measured; not in the model)" if compute_ms else ""
    lines = [
        f"**Events loop: {b.events_total_ms:.2f} ms** = packet {b.packet_ms:.2f} + sensor latency "
        f"{b.sensor_latency_ms:.3f} + arm cycle {b.arm_cycle_ms:.1f}{compute}",
        f"**Frames loop: {b.frames_min_ms:.1f}–{b.frames_max_ms:.1f} ms** = wait for the next exposure "
        f"0–{b.frames_wait_ms:.1f} + exposure/2 {b.half_exposure_ms:.1f} + delay {b.frame_delay_ms:.1f} "
        f"({b.delay_frames:.2f} frames; the model's default is exposure/2 + GigE transfer "
        f"{fc.TRANSFER_S * 1e3:.1f} + processing {fc.PROCESSING_S * 1e3:.0f}) + arm cycle {b.arm_cycle_ms:.1f}",
    ]
    if pending is not None:
        p = loop_budgets(pending)
        if p != b:
            lines.append(
                f"*Pending, at the next Reset:* events {p.events_total_ms:.2f} ms, frames "
                f"{p.frames_min_ms:.1f}–{p.frames_max_ms:.1f} ms"
            )
    return "  \n".join(lines)
