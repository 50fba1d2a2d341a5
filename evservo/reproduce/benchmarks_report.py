"""Section 6's tables and figure from the figures :mod:`evservo.bench.peers` measured."""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt

from ..bench.loop import loop_figures, memory_figures, publishing_figures
from ..bench.peers import io_figures, pipeline_figures
from .common import cell, md_table, save_figure
from .params import BenchmarkParams

STEPS = ("pipeline", "io", "loop", "publishing", "memory")
"""The benchmark steps, in the order they run (one progress tick each)."""


def measure(p: BenchmarkParams, step: str) -> dict:
    """Run one benchmark step (serially, after the pool has finished: nothing of ours competes)."""
    if step == "pipeline":
        return pipeline_figures(p)
    if step == "io":
        return io_figures(p)
    if step == "loop":
        return loop_figures(p.rtf_duration_s)
    if step == "publishing":
        return publishing_figures(p.rtf_duration_s)
    if step == "memory":
        return memory_figures(p.rss_duration_s)
    raise ValueError(f"benchmark step must be one of {STEPS}, got {step!r}")


def plot_pipeline(res: dict, path: Path) -> Path:
    comps = [(s["stream"], c) for s in res["pipeline"]["streams"] for c in s["comparisons"]]
    fig, ax = plt.subplots(figsize=(9, 3.8))
    labels, colours = (
        [],
        {
            "evservo chain": "#1f77b4",
            "evservo filter": "#9ecae1",
            "dv-processing BA filter": "#d62728",
            "tonic denoise": "#2ca02c",
        },
    )
    x = 0
    for stream, c in comps:
        for row in c["rows"]:
            ax.bar(x, row["meps_cpu"], color=colours[row["implementation"]], edgecolor="k")
            ax.text(x, row["meps_cpu"], f"{row['meps_cpu']:.1f}", ha="center", va="bottom", fontsize=7)
            x += 1
        labels.append((x - 2, f"{stream.split()[0]}, first {c['slice_s']:.2f} s\nvs {c['reference'].split()[0]}"))
        x += 1
    ax.set_yscale("log")
    ax.set_xticks([p for p, _ in labels], [t for _, t in labels], fontsize=7)
    ax.set_ylabel("Meps per CPU second (log)")
    ax.axhline(20, color="k", ls=":", lw=1)
    handles = [plt.Rectangle((0, 0), 1, 1, color=c) for c in colours.values()]
    ax.legend(handles, list(colours), fontsize=7, loc="upper right")
    ax.set_title("Throughput on the same events in the same run (dotted: the 20 Meps target)")
    fig.tight_layout()
    return save_figure(fig, path)


def markdown(res: dict, fig: str, command: str) -> str:
    md = [
        "## 7. Benchmarks",
        "",
        f"Measured after the experiments, one at a time. Command: `{command}` "
        "(or `make bench` / `python -m evservo.bench all`, which prints the same kinds of figures).",
        "",
    ]
    rows = []
    for s in res["pipeline"]["streams"]:
        w = s["whole"]
        rows.append(
            [
                s["stream"],
                "whole stream",
                cell(w["events"], 0),
                cell(w["duration_s"], 2),
                w["implementation"],
                cell(w["meps_cpu"], 2),
                cell(w["meps_wall"], 2),
                cell(w["busy_percent"], 2),
                cell(w["p50_us"], 1),
                cell(w["p99_us"], 1),
                "–",
                "–",
            ]
        )
        for c in s["comparisons"]:
            for r in c["rows"]:
                ratio = (
                    c["chain_over_reference"]
                    if r["implementation"] == "evservo chain"
                    else (c["filter_over_reference"] if r["implementation"] == "evservo filter" else None)
                )
                rows.append(
                    [
                        s["stream"],
                        f"first {cell(c['slice_s'], 2)} s",
                        cell(r["events"], 0),
                        cell(r["duration_s"], 2),
                        r["implementation"],
                        cell(r["meps_cpu"], 2),
                        cell(r["meps_wall"], 2),
                        cell(r["busy_percent"], 2),
                        "–" if r["one_call"] else cell(r["p50_us"], 1),
                        "–" if r["one_call"] else cell(r["p99_us"], 1),
                        cell(r["kept"], 0),
                        cell(ratio, 2),
                    ]
                )
    md += [
        "**Table 7.1 — event pipeline against dv-processing and tonic** (1 ms packets; ratio = the reference's CPU "
        "time / ours on the same slice, > 1 means we are faster; tonic runs as one call on the whole slice, so it "
        "has no per-packet latency; kept = events the noise filter kept).",
        "",
        md_table(
            [
                "stream",
                "slice",
                "events",
                "span (s)",
                "implementation",
                "Meps CPU",
                "Meps wall",
                "CPU per stream second (%)",
                "p50 (µs)",
                "p99 (µs)",
                "kept",
                "ratio ours / reference",
            ],
            rows,
        ),
        "",
        f"![pipeline]({fig})",
        "",
        f"*Figure 7.1 — events per CPU second of each implementation on the same slices.* Command: `{command}`.",
        "",
    ]
    io = res["io"]
    if "rows" in io:
        md += [
            f"**Table 7.2 — event files** ({io['events']} events of the real recording, best of {io['repeat']}).",
            "",
            md_table(
                ["operation", "time (ms)", "Meps", "file (KiB)"],
                [[r["operation"], cell(r["ms"], 2), cell(r["meps"], 2), cell(r["file_kib"], 0)] for r in io["rows"]],
            ),
            "",
        ]
    else:
        md += [f"Event files: skipped ({io['skipped']}).", ""]
    loop = res["loop"]
    md += [
        f"**Table 7.3 — the closed loop's real-time factor** (sudden start, {loop['duration_s']:g} simulated s; "
        "RTF = sim s per wall s; ms per control step by part).",
        "",
        md_table(
            [
                "mode",
                "RTF",
                "RTF steps only",
                "ms per step",
                "render DVS",
                "render RGB",
                "physics",
                "sensor",
                "pipeline",
                "control",
            ],
            [
                [
                    m["mode"],
                    cell(m["rtf"], 2),
                    cell(m["rtf_steps_only"], 2),
                    cell(m["ms_per_step"], 2),
                    cell(m["ms_render_dvs"], 2),
                    cell(m["ms_render_rgb"], 2),
                    cell(m["ms_physics"], 2),
                    cell(m["ms_sensor"], 2),
                    cell(m["ms_pipeline"], 2),
                    cell(m["ms_control"], 2),
                ]
                for m in loop["modes"]
            ],
        ),
        "",
    ]
    pub = res["publishing"]
    if "app_rtf" in pub:
        md += [
            "**Table 7.4 — with the app's snapshot publishing on** (one subprocess: the bare loop, then the app's sim "
            "thread unpaced with a GUI thread building the app's image payload at up to 25 Hz, no server).",
            "",
            md_table(
                [
                    "scenario",
                    "simulated (s)",
                    "headless RTF",
                    "app RTF",
                    "app / headless",
                    "GUI updates (Hz)",
                    "GUI thread busy (%)",
                    "payload per update (KiB)",
                ],
                [
                    [
                        pub["scenario"],
                        cell(pub["duration_s"], 1),
                        cell(pub["headless_rtf"], 2),
                        cell(pub["app_rtf"], 2),
                        cell(pub["app_over_headless"], 2),
                        cell(pub["gui_updates_hz"], 1),
                        cell(100 * pub["gui_busy_fraction"], 1),
                        cell(pub["payload_kib_per_update"], 1),
                    ]
                ],
            ),
            "",
        ]
        pub["gui_busy_percent"] = 100 * pub["gui_busy_fraction"]
    else:
        md += [f"With the app's publishing: not measured ({pub.get('error')}).", ""]
    mem = res["memory"]["runs"]
    md += [
        "**Table 7.5 — memory** (peak resident set of the whole child process, trace kept).",
        "",
        md_table(
            ["command", "simulated (s)", "steps", "peak RSS (MiB)", "wall (s)", "RTF"],
            [
                [
                    f"`{r.get('command', '')}`",
                    cell(r["duration_s"], 1),
                    cell(r.get("steps"), 0),
                    cell(r.get("peak_rss_mib"), 1),
                    cell(r.get("wall_s"), 1),
                    cell(r.get("rtf"), 2),
                ]
                for r in mem
            ],
        ),
        "",
    ]
    return "\n".join(md)


def finish(p: BenchmarkParams, measured: dict, out_dir: Path, command: str) -> tuple[dict, str]:
    res = dict(measured)
    fig = "benchmarks_pipeline.png"
    plot_pipeline(res, out_dir / fig)
    md = markdown(res, fig, command)
    res["figures"] = {"pipeline": fig}
    return res, md


def headline(res: dict) -> dict:
    """The figures the targets are judged on."""
    streams = res["pipeline"]["streams"]
    syn = streams[0]

    def vs_dv(stream):
        return next(c for c in stream["comparisons"] if c["reference"].startswith("dv"))

    modes = {m["mode"]: m["rtf"] for m in res["loop"]["modes"]}
    return {
        "pipeline_meps_cpu": syn["whole"]["meps_cpu"],
        "pipeline_meps_wall": syn["whole"]["meps_wall"],
        "filter_over_dv": {s["stream"]: vs_dv(s)["filter_over_reference"] for s in streams},
        "chain_over_dv": {s["stream"]: vs_dv(s)["chain_over_reference"] for s in streams},
        "events_per_packet": {
            s["stream"]: s["events"] / max(s["duration_s"] * 1e6 / s["packet_us"], 1.0) for s in streams
        },
        "rtf_headless": modes,
        "rtf_app": res["publishing"].get("app_rtf"),
    }
