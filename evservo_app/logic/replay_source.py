"""Replaying a recording in the app: load a file safely, then step it like a loop.

:func:`load_recording` reads a whole event file (AEDAT 2.0, AEDAT4 or evservo ``.npz``,
recognised by content through :func:`evservo.io.open_events`) after checking its size
against a limit and its sensor against the simulated camera's. AEDAT4 is read in a child
process with a timeout (:func:`evservo.io.isolated.read_aedat4_isolated`), because
dv-processing can hang forever on a corrupt file.
:func:`save_upload` writes an uploaded file atomically to a temporary directory first.

:class:`ReplayLoop` has the interface the sim thread needs of a loop (``step``, ``apply``,
``reset``, ``snapshot``, ``dt_s``): each step runs the next ``packet_us`` µs of the
recording (cut on the recording's clock from its first event, quiet packets included up to
``max_quiet_us`` after the last event; a longer gap is skipped, :mod:`evservo.runs.packets`)
through an :class:`~evservo.pipeline.EventPipeline`, and the runner paces the steps at
real time. The arm is not simulated meanwhile: the snapshot carries the parked
simulation's arm, robots and cameras unchanged. Settings from the sliders are taken at
the next packet (the pipeline part only, on the file's sensor size). At the end the
recording starts again from its first packet with a fresh pipeline.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from evservo.events import SensorSize
from evservo.io import atomic_write, detect_format, open_events
from evservo.io.isolated import AEDAT4_TIMEOUT_S, read_aedat4_isolated
from evservo.pipeline import EventPipeline
from evservo.runs.packets import DEFAULT_MAX_QUIET_US, plan_for_times

from .events_only_snapshot import EventsOnlySnapshot
from .text import md_text

if TYPE_CHECKING:
    from evservo.loop import LoopSettings, Snapshot
    from evservo.pipeline import PipelineConfig, PipelineResult

UPLOAD_LIMIT_BYTES = 64 * 2**20
"""Largest recording the app replays (an upload or a path on the server): 64 MiB."""
REPLAY_PACKET_US = 5000
"""µs of recording per replay step (the runner paces the steps at real time)."""

STORED_NAME_MAX_BYTES = 160
"""Longest base name (UTF-8 bytes) an upload is stored under; a longer one is stored as ``upload`` plus
its extension. Linux allows 255 bytes a name (NAME_MAX) and :func:`evservo.io.atomic_write` adds about
30 to it for its temporary file. The name shown and in messages stays the one the user gave."""


@dataclass(frozen=True)
class Recording:
    """A whole recording in memory: ``events`` (EVENT_DTYPE, time-sorted, at least one)."""

    name: str
    path: Path
    format: str
    sensor_size: SensorSize
    events: np.ndarray

    @property
    def duration_s(self) -> float:
        t = self.events["t"]
        return (int(t[-1]) - int(t[0])) / 1e6


def load_recording(
    path: str | os.PathLike,
    expected_sensor_size: SensorSize | None,
    *,
    name: str | None = None,
    max_bytes: int = UPLOAD_LIMIT_BYTES,
    aedat4_timeout_s: float = AEDAT4_TIMEOUT_S,
) -> Recording:
    """Read the whole recording at ``path`` (checks first; each failure a ValueError naming the file).

    ``expected_sensor_size``: the simulated event camera's (None: any); ``name``: what to call it
    in messages (an upload's own name; default the path's name).
    """
    path = Path(path)
    label = name or path.name
    try:
        if detect_format(path, max_bytes) == "aedat4":  # even its header is read in the child
            events, sensor_size = read_aedat4_isolated(path, expected_sensor_size, max_bytes, aedat4_timeout_s)
            fmt = "aedat4"
        else:
            source = open_events(path, expected_sensor_size=expected_sensor_size, max_bytes=max_bytes)
            events, sensor_size, fmt = source.read(), source.sensor_size, source.format
    except ValueError as exc:
        text = str(exc)
        raise ValueError(text if label in text else f"{label}: {text}") from None
    if events.size == 0:
        raise ValueError(f"{label} holds no events; there is nothing to replay")
    return Recording(label, path, fmt, sensor_size, events)


def save_upload(name: str, content: bytes, directory: str | os.PathLike, max_bytes: int = UPLOAD_LIMIT_BYTES) -> Path:
    """Write an uploaded file to ``directory`` atomically (under its base name) and return the path.

    Refuses (ValueError naming the file) a file over ``max_bytes`` or an empty one before writing.
    """
    base = Path(name or "upload").name or "upload"
    if len(content) > max_bytes:
        raise ValueError(
            f"{base} is {len(content):,} bytes, more than the upload limit of {max_bytes / 2**20:g} MiB "
            f"({max_bytes:,} bytes); cut the recording shorter or give its path on the server"
        )
    if not content:
        raise ValueError(f"{base} is empty (0 bytes); there is nothing to replay")
    stored = base
    if len(base.encode("utf-8", "surrogateescape")) > STORED_NAME_MAX_BYTES:
        suffix = Path(base).suffix
        stored = "upload" + (suffix if len(suffix.encode("utf-8", "surrogateescape")) <= 16 else "")
    target = Path(directory) / stored
    with atomic_write(target) as tmp:
        tmp.write_bytes(content)
    return target


@dataclass(frozen=True)
class ReplaySnapshot(EventsOnlySnapshot):
    """What the GUI reads while a recording replays (the fields :func:`evservo_app.logic.view.view_of` looks for).

    ``sim_time_s``: recording seconds since its first event at the current packet's end;
    ``q``, ``robot_poses``, ``camera_poses``: the parked simulation's, unchanged (the arm idle).
    """

    replay_name: str
    replay_duration_s: float
    replay_n_events: int
    replay_events_done: int
    stage_reason: str = "replaying a recording; the arm is idle"
    mode: str = "replay"


class ReplayLoop:
    """Steps a :class:`Recording` through the pipeline, one ``packet_us`` packet per :meth:`step`."""

    def __init__(
        self,
        recording: Recording,
        settings: LoopSettings,
        idle: Snapshot | None = None,
        packet_us: int = REPLAY_PACKET_US,
        max_quiet_us: int = DEFAULT_MAX_QUIET_US,
    ) -> None:
        if not isinstance(packet_us, int) or packet_us < 100:
            raise ValueError(f"packet_us must be an integer >= 100 µs, got {packet_us!r}")
        self.recording = recording
        self.packet_us = packet_us
        self.dt_s = packet_us / 1e6
        self.settings = settings
        self._idle = idle
        self._t0, self._k, self._start, self._stop = plan_for_times(
            recording.events["t"], packet_us, max_quiet_us, recording.name
        )
        self._pending: LoopSettings | None = None
        self.reset()

    @property
    def n_packets(self) -> int:
        """Packets one pass runs (quiet ones after a gap's first ``max_quiet_us`` are skipped)."""
        return int(self._k.size)

    def pipeline_config(self, settings: LoopSettings) -> PipelineConfig:
        """The pipeline part of ``settings`` on the recording's sensor size."""
        return replace(settings.pipeline, sensor_size=self.recording.sensor_size)

    def apply(self, settings: LoopSettings) -> None:
        """Take ``settings`` (the pipeline part) at the next packet."""
        self.pipeline_config(settings)  # raises now when it cannot apply
        self._pending = settings

    def reset(self) -> ReplaySnapshot:
        """Back to the recording's first packet with a fresh pipeline."""
        self._pipeline = EventPipeline(self.pipeline_config(self.settings))
        self._j = 0
        self.snapshot = self._snapshot(None, 0.0)
        return self.snapshot

    def step(self) -> ReplaySnapshot:
        if self._pending is not None:
            self.settings, self._pending = self._pending, None
            self._pipeline.reconfigure(self.pipeline_config(self.settings))
        if self._j >= self.n_packets:  # the end: start again
            self.reset()
        j = self._j
        packet = self.recording.events[self._start[j] : self._stop[j]]
        t_end = self._t0 + (int(self._k[j]) + 1) * self.packet_us
        result = self._pipeline.process(packet, t_end)
        self._j += 1
        self.snapshot = self._snapshot(result, (t_end - self._t0) / 1e6)
        return self.snapshot

    @property
    def end_s(self) -> float:
        """The recording's time (s from its first event) at its last packet's end: where a seek may go."""
        return (int(self._k[-1]) + 1) * self.packet_us / 1e6 if self.n_packets else 0.0

    def seek(self, t_s: object) -> ReplaySnapshot:
        """Go to the last packet that ends at or before ``t_s`` (s of the recording, 0 … :attr:`end_s`; a
        ``ValueError`` naming that range otherwise), as a continuous replay reaches it: back means again from
        the first packet with a fresh pipeline, forward runs on from here; both run the packets in between
        (unpublished), so windows, clusters and histogram are what they would be."""
        end = self.end_s
        try:
            t = float(t_s)  # type: ignore[arg-type]
        except (TypeError, ValueError):
            t = float("nan")
        if isinstance(t_s, bool) or not 0.0 <= t <= end + 1e-9:
            raise ValueError(
                f"a seek in {self.recording.name} goes to between 0 and {end:.3f} s of the recording; got {t_s!r}"
            )
        target = int(np.searchsorted((self._k + 1) * self.packet_us, round(t * 1e6), side="right"))
        if target < self._j:
            self.reset()
        while self._j < target:
            self.step()
        return self.snapshot

    def _snapshot(self, result: PipelineResult | None, t_s: float) -> ReplaySnapshot:
        cfg = self._pipeline.config
        idle = self._idle
        n = 0 if result is None else len(result.events)
        return ReplaySnapshot(
            sim_time_s=t_s,
            step_index=self._j,
            pipeline_result=result,
            pipeline_config=cfg,
            band_us=(cfg.classify.tau1_us, cfg.classify.tau2_us),
            tau_b_us=getattr(result, "tau_b_us", None),
            event_rate_eps=n / self.dt_s if result is not None else None,
            replay_name=self.recording.name,
            replay_duration_s=self.recording.duration_s,
            replay_n_events=int(self.recording.events.size),
            replay_events_done=int(self._stop[self._j - 1]) if self._j else 0,
            q=getattr(idle, "q", None),
            robot_poses=getattr(idle, "robot_poses", None),
            camera_poses=getattr(idle, "camera_poses", None),
        )

    def capture_sd(self, *args, **kwargs):
        raise ValueError("s_d cannot be captured from a replayed recording; press 'Back to simulation' first")

    def force_stage(self, stage):
        raise ValueError("no stages while replaying a recording; press 'Back to simulation' first")


def replay_status_markdown(snap: ReplaySnapshot, playing: bool) -> str:
    """The status line while replaying."""
    state = "" if playing else " (paused)"
    return "  \n".join(
        [
            f"**Replaying {md_text(snap.replay_name)}**: "  # the uploaded name, escaped: it is outside text
            f"t = {snap.sim_time_s:.4f} s of {snap.replay_duration_s:.2f} s, "
            f"{snap.replay_n_events:,} events{state}",
            f"{snap.replay_events_done:,} events replayed so far · the arm is idle · 'Back to simulation' returns",
        ]
    )
