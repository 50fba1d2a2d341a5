"""Headless runs: a scenario stepped to its end (trace, summary, plots), comparisons, sweeps of many
runs on Dask (grid, resolution of its keys, run keys, the results store, plots; plans of dependent
batches of runs, the one place work goes to the workers), and the replay of event files through the
pipeline."""

from .._lazy import lazy_exports

__getattr__, __dir__, __all__ = lazy_exports(
    __name__,
    {
        "compare_grid": ".compare",
        "compare_row": ".compare",
        "format_table": ".compare",
        "write_compare": ".compare",
        "ReplayConfig": ".replay",
        "ReplayResult": ".replay",
        "summary_dict": ".replay",
        "write_replay": ".replay",
        "Grid": ".grid",
        "grid_from_dict": ".grid",
        "load_grid": ".grid",
        "dask_client": ".engine",
        "run_key": ".fingerprint",
        "ScenarioSource": ".resolve",
        "read_table": ".store",
        "Task": ".plans",
        "run_plans": ".plans",
        "RunSpec": ".spec",
        "run_spec": ".spec",
        "SweepResult": ".sweep",
        "TIMING_KEYS": ".sweep",
        "execute_run": ".spec",
        "plan_runs": ".sweep",
        "run_sweep": ".sweep",
        "plot_sweep": ".sweep_plots",
        "MOTION_THRESHOLD_M": ".run",
        "RunResult": ".run",
        "Trace": ".run",
        "TraceRecorder": ".run",
        "run_scenario": ".run",
        "write_outputs": ".run",
    },
)
