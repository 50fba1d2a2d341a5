"""The snapshot of a loop that runs events through the pipeline and drives no arm: a replayed recording
(:mod:`evservo_app.logic.replay_source`) or a live camera (:mod:`evservo_app.logic.live_source`)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from evservo.pipeline import PipelineResult
    from evservo.pipeline.config import PipelineConfig


@dataclass(frozen=True)
class EventsOnlySnapshot:
    """The fields :func:`evservo_app.logic.view.view_of` looks for, shared by the replay's and the live
    camera's snapshots.

    ``sim_time_s``: the source's seconds since its first event at the current packet's end; ``step_index``:
    packets run; ``band_us``: (τ1, τ2) in µs; ``tau_b_us``: stage 1's τ_b (µs) or None; ``event_rate_eps``:
    events per second of the packet. Keyword-only: ``q``, ``robot_poses``, ``camera_poses``, the parked
    simulation's, shown unchanged (the arm is not driven); ``s_d_px_by_source`` and ``stage``: none.
    """

    sim_time_s: float
    step_index: int
    pipeline_result: PipelineResult | None
    pipeline_config: PipelineConfig
    band_us: tuple[int, int]
    tau_b_us: float | None
    event_rate_eps: float | None
    q: np.ndarray | None = field(default=None, kw_only=True)
    robot_poses: np.ndarray | None = field(default=None, kw_only=True)
    camera_poses: dict[str, np.ndarray] | None = field(default=None, kw_only=True)
    s_d_px_by_source: dict = field(default_factory=dict, kw_only=True)
    stage: int | None = field(default=None, kw_only=True)
