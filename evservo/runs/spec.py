"""One run of the sweep engine: what it is (:class:`RunSpec`, keyed by :func:`run_spec`, the one place a
run gets its key: :func:`evservo.runs.fingerprint.run_key` of its resolved scenario) and the Dask task
that runs it (:func:`execute_run`, the same :func:`evservo.runs.run_scenario` that ``evservo run``
calls). :mod:`evservo.runs.sweep` plans a grid's runs, :mod:`evservo.runs.plans` submits them."""

from __future__ import annotations

import traceback
from dataclasses import dataclass

from .fingerprint import package_version, run_key


@dataclass(frozen=True)
class RunSpec:
    """One run: its ``key``, ``params`` (grid key → value, and ``seed``), the resolved ``scenario``,
    the ``speed_m_s`` label the summary reports (None: from the path), the planning evservo
    ``version``, whether to keep the trace and which of its arrays (``trace_keys``, None: all).
    Made by :func:`run_spec`, the one place a run gets its key."""

    key: str
    params: dict
    scenario: object
    speed_m_s: float | None
    version: str
    traces: bool = False
    trace_keys: tuple[str, ...] | None = None


def run_spec(
    scenario,
    params: dict,
    speed_m_s: float | None = None,
    *,
    traces: bool = False,
    trace_keys: tuple[str, ...] | None = None,
    version: str | None = None,
) -> RunSpec:
    """The run of a resolved ``scenario`` (its duration and seed are the scenario's), keyed by
    :func:`~evservo.runs.fingerprint.run_key`; ``params`` label it in the results table."""
    version = package_version() if version is None else version
    key = run_key(scenario, scenario.duration_s, scenario.seed, speed_m_s, version)
    return RunSpec(key, params, scenario, speed_m_s, version, traces, None if trace_keys is None else tuple(trace_keys))


def _worker_address() -> str | None:
    try:
        from distributed import get_worker

        return get_worker().address
    except (ImportError, ValueError):
        return None


def failed_record(spec: RunSpec, exc: BaseException, worker: str | None) -> dict:
    return {
        "key": spec.key,
        "params": spec.params,
        "status": "failed",
        "error": f"{type(exc).__name__}: {exc}".splitlines()[0],
        "traceback": "".join(traceback.format_exception(type(exc), exc, exc.__traceback__)),
        "summary": None,
        "worker": worker,
        "version": spec.version,
    }


def execute_run(spec: RunSpec) -> tuple[dict, dict | None]:
    """The Dask task: run ``spec`` headless and return ``(record, trace arrays or None)``; an
    exception becomes a failed record (the sweep goes on)."""
    from .run import run_scenario

    worker, version = _worker_address(), package_version()
    try:
        if version != spec.version:
            raise RuntimeError(f"this worker has evservo {version}, the sweep was planned on {spec.version}")
        result = run_scenario(spec.scenario, speed_m_s=spec.speed_m_s)
    except Exception as exc:  # noqa: BLE001 (failures are data: the record says what was raised)
        return failed_record(spec, exc, worker), None
    record = {"key": spec.key, "params": spec.params, "status": "ok", "error": None, "summary": result.summary}
    record.update(worker=worker, version=version)
    if not spec.traces:
        return record, None
    arrays = result.trace.arrays
    return record, arrays if spec.trace_keys is None else {k: arrays[k] for k in spec.trace_keys}
