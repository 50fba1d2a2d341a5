"""The status line: stage, why the last switch happened, event rate, real-time factor."""

from __future__ import annotations

from evservo.control.stages import STAGE_NAMES

from .runner import Published
from .settings_map import format_us
from .text import md_text
from .view import View


def _rate(hz: float | None) -> str:
    if hz is None:
        return "–"
    if hz >= 1e6:
        return f"{hz / 1e6:.2f} Mev/s"
    if hz >= 1e3:
        return f"{hz / 1e3:.1f} kev/s"
    return f"{hz:.0f} ev/s"


BEHIND_FRACTION = 0.9
"""The achieved real-time factor is marked when it falls below this fraction of the chosen time scale
(more than 10 % behind: issue 19's rule; smaller lags are the pacer's jitter)."""


def behind(pub: Published) -> bool:
    """Whether the loop plays more than 10 % below the chosen time scale (:data:`BEHIND_FRACTION`)."""
    return pub.playing and pub.rtf is not None and pub.rtf < BEHIND_FRACTION * pub.time_scale


def rtf_text(pub: Published) -> str:
    """Real-time factor against the chosen time scale, marked when the loop cannot keep up with it."""
    if not pub.playing:
        return "paused"
    if pub.rtf is None:
        return "measuring …"
    scale = pub.time_scale
    text = f"{pub.rtf:.2f}×" if scale == 1.0 else f"{pub.rtf:.2f}× of the chosen {scale:g}×"
    if behind(pub):
        text += " — **slower than real time**" if scale == 1.0 else " — **slower than the chosen scale**"
        if pub.capacity is not None:
            text += f" (its steps alone run at {pub.capacity:.2f}×)"
    return text


WARMING_UP = "Warming up"
"""The status line's first words until the simulation's first step is done (a test waits for them)."""


def warming_up(pub: Published) -> bool:
    """Whether the page should say it is warming up: playing, no error, and no step finished yet."""
    return pub.playing and pub.steps == 0 and pub.error is None


def status_markdown(view: View, pub: Published, gui_hz: float | None) -> str:
    """Markdown for the status block at the top of the control panel: six lines whatever they say (a
    forced stage says so on the first; before the first step they say the loop is warming up). The page
    shows it as a steady block (evservo_app.gui.steady_text): a line too long for the panel ends in "…"."""
    if warming_up(pub):
        return "  \n".join(
            [
                f"**{WARMING_UP} …** · scenario {md_text(pub.scenario)}",
                "The first step is running: its kernels",
                "load from the cache, or compile (≤ 1 min;",
                "`evservo warmup` compiles them ahead).",
                "Real-time factor: –",
                "Last error: none",
            ]
        )
    name = STAGE_NAMES.get(view.stage, "")
    if view.stage == 2 and view.source == "tracker":
        name = "event-tracker servo"  # stage 2 on the tracker's features, not the AVF
    stage = f"{view.stage} · {name}" if view.stage in STAGE_NAMES else "–"
    if view.stage_forced:
        stage += " (forced)"
    error = f"{view.error_px:.1f} px" if view.error_px is not None else "–"
    lines = [
        f"**Stage {stage}** · mode {md_text(view.mode or '–')} · scenario {md_text(pub.scenario)}",
        f"Last switch: {md_text(view.stage_reason or '–')}",
        f"t = {view.sim_time_s:.4f} s · error {error} · events {_rate(view.event_rate_hz)}",
        f"τ1 {format_us(view.tau1_us)} · τ2 {format_us(view.tau2_us)} · τ_b {format_us(view.tau_b_us)}",
        f"Real-time factor: {rtf_text(pub)} · GUI {gui_hz:.0f} Hz" if gui_hz else f"Real-time factor: {rtf_text(pub)}",
    ]
    # always the same lines (an error or not), so that the controls below never move as the text changes
    lines.append(f"Last error: {md_text(pub.error)}" if pub.error else "Last error: none")
    return "  \n".join(lines)
