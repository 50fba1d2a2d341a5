"""Run the experiments' independent jobs on a process pool, in the order their plans allow.

A :class:`Job` names a module-level function (``"package.module:function"``) and its keyword
arguments; it runs in a worker process and returns picklable data. An experiment describes its
work as a *plan*: a generator that yields lists of jobs and receives, for each list, the dict
``key → result`` of those jobs, so a later list may depend on an earlier one (the sudden start
picks its gains from the λ sweep first). :func:`run_plans` drives several plans at once on
``jobs`` processes (in-process when ``jobs == 1``) and returns each plan's value
(``StopIteration.value``) by name.
"""

from __future__ import annotations

import importlib
import time
from collections.abc import Callable, Generator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from typing import Any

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
        self.waiting, self.results = set(keys), {}
        return batch


def run_plans(
    plans: dict[str, Plan],
    jobs: int = 2,
    on_submit: Callable[[int], None] | None = None,
    on_done: Callable[[str, str, float], None] | None = None,
) -> dict[str, Any]:
    """Drive every plan to its end; ``on_submit(n)`` when n jobs are queued, ``on_done(plan, key, wall_s)``
    when one finishes (a progress bar). A job's exception propagates (the pool is shut down)."""
    if jobs < 1:
        raise ValueError(f"jobs must be >= 1 (worker processes), got {jobs}")
    states = {name: _PlanState(name, plan) for name, plan in plans.items()}
    queue: list[tuple[str, Job]] = []

    def enqueue(state: _PlanState, batch: list[Job]) -> None:
        queue.extend((state.name, j) for j in batch)
        if batch and on_submit is not None:
            on_submit(len(batch))

    for st in states.values():
        enqueue(st, st.next_batch(None))

    def finish(name: str, job: Job, result: Any, wall_s: float) -> None:
        st = states[name]
        st.results[job.key] = result
        st.waiting.discard(job.key)
        if on_done is not None:
            on_done(name, job.key, wall_s)
        if not st.waiting:
            enqueue(st, st.next_batch(st.results))

    if jobs == 1:
        while queue:
            name, job = queue.pop(0)
            result, wall = execute(job)
            finish(name, job, result, wall)
    else:
        running: dict[Future, tuple[str, Job]] = {}
        with ProcessPoolExecutor(jobs) as pool:
            while queue or running:
                while queue:
                    name, job = queue.pop(0)
                    running[pool.submit(execute, job)] = (name, job)
                done, _ = wait(running, return_when=FIRST_COMPLETED)
                for fut in done:
                    name, job = running.pop(fut)
                    result, wall = fut.result()
                    finish(name, job, result, wall)
    unfinished = [n for n, st in states.items() if not st.done]
    if unfinished:
        raise RuntimeError(f"plans {unfinished} did not finish")
    return {name: st.value for name, st in states.items()}
