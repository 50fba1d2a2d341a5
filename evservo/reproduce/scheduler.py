"""Run the experiments' independent jobs on the sweep engine's Dask cluster, in the order their plans allow.

A :class:`Job` names a module-level function (``"package.module:function"``) and its keyword
arguments; it runs as one Dask task on a worker and returns picklable data. An experiment describes
its work as a *plan*: a generator that yields lists of jobs and receives, for each list, the dict
``key → result`` of those jobs, so a later list may depend on an earlier one (the sudden start
picks its gains from the λ sweep first). :func:`run_plans` drives several plans at once on the
client of :func:`evservo.runs.engine.dask_client` (a LocalCluster of ``jobs`` worker processes, as
``evservo sweep --workers``) and returns each plan's value (``StopIteration.value``) by name. Dask's own
``as_completed`` hands back the results as they finish (a plan's next batch joins it); a job's
exception propagates; a worker that dies has its tasks run again elsewhere by the scheduler.
"""

from __future__ import annotations

import importlib
import itertools
import time
from collections.abc import Callable, Generator
from dataclasses import dataclass, field
from typing import Any

from ..runs.engine import dask_client

Plan = Generator[list, dict, Any]


@dataclass(frozen=True)
class Job:
    """One independent unit of work: ``func`` is ``"module:function"``, called as ``func(**kwargs)``."""

    key: str
    func: str
    kwargs: dict = field(default_factory=dict)


def execute(job: Job) -> tuple[Any, float]:
    """Run ``job`` here; returns ``(result, wall seconds)``."""
    module, name = job.func.split(":")
    fn = getattr(importlib.import_module(module), name)
    t0 = time.perf_counter()
    return fn(**job.kwargs), time.perf_counter() - t0


class _PlanState:
    def __init__(self, name: str, plan: Plan) -> None:
        self.name, self.plan = name, plan
        self.waiting: set[str] = set()
        self.order: list[str] = []
        self.results: dict[str, Any] = {}
        self.value: Any = None
        self.done = False

    def next_batch(self, sent: dict | None) -> list[Job]:
        try:
            batch = self.plan.send(sent) if sent is not None else next(self.plan)
        except StopIteration as stop:
            self.value, self.done = stop.value, True
            return []
        keys = [j.key for j in batch]
        if len(set(keys)) != len(keys):
            raise ValueError(f"plan {self.name!r}: duplicate job keys in one batch")
        if not batch:  # an empty batch: answer at once
            return self.next_batch({})
        self.waiting, self.order, self.results = set(keys), keys, {}
        return batch

    def answer(self) -> dict[str, Any]:
        """The finished batch's results in the batch's own order (not the order they came back in)."""
        return {k: self.results[k] for k in self.order}


def run_plans(
    plans: dict[str, Plan],
    jobs: int = 2,
    on_submit: Callable[[int], None] | None = None,
    on_done: Callable[[str, str, float], None] | None = None,
) -> dict[str, Any]:
    """Drive every plan to its end on a LocalCluster of ``jobs`` worker processes (none is started
    when no plan has a job); ``on_submit(n)`` when n jobs are queued, ``on_done(plan, key, wall_s)``
    when one finishes (a progress bar). A job's exception propagates (the cluster is shut down)."""
    if not isinstance(jobs, int) or jobs < 1:
        raise ValueError(f"jobs must be >= 1 (worker processes), got {jobs}")
    states = {name: _PlanState(name, plan) for name, plan in plans.items()}
    first = [(st, st.next_batch(None)) for st in states.values()]
    if any(batch for _, batch in first):
        with dask_client(workers=jobs) as client:
            _drive(client, states, first, on_submit, on_done)
    unfinished = [n for n, st in states.items() if not st.done]
    if unfinished:
        raise RuntimeError(f"plans {unfinished} did not finish")
    return {name: st.value for name, st in states.items()}


def _drive(client, states: dict[str, _PlanState], first, on_submit, on_done) -> None:
    """Submit the first batches, then each plan's next batch once its current one is all back."""
    from distributed import as_completed

    running = as_completed()
    pending: dict[str, tuple[str, Job]] = {}
    serial = itertools.count()

    def enqueue(state: _PlanState, batch: list[Job]) -> None:
        for job in batch:  # the serial number gives a job that recurs in a later batch its own task
            fut = client.submit(execute, job, key=f"evservo-{state.name}-{job.key}-{next(serial)}")
            pending[fut.key] = (state.name, job)
            running.add(fut)
        if batch and on_submit is not None:
            on_submit(len(batch))

    for st, batch in first:
        enqueue(st, batch)
    for fut in running:
        name, job = pending.pop(fut.key)
        result, wall_s = fut.result()
        fut.release()
        st = states[name]
        st.results[job.key] = result
        st.waiting.discard(job.key)
        if on_done is not None:
            on_done(name, job.key, wall_s)
        if not st.waiting:
            enqueue(st, st.next_batch(st.answer()))
