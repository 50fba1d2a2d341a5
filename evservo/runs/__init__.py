"""Headless runs: a scenario stepped to its end (trace, summary, plots), comparisons, and the replay
of event files through the pipeline."""

from .._lazy import lazy_exports

__getattr__, __dir__, __all__ = lazy_exports(
    __name__,
    {
        "compare_row": ".compare",
        "format_table": ".compare",
        "write_compare": ".compare",
        "ReplayConfig": ".replay",
        "ReplayResult": ".replay",
        "summary_dict": ".replay",
        "write_replay": ".replay",
        "MOTION_THRESHOLD_M": ".run",
        "RunResult": ".run",
        "Trace": ".run",
        "TraceRecorder": ".run",
        "run_scenario": ".run",
        "write_outputs": ".run",
    },
)
