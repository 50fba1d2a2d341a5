"""Plans of runs on one Dask client: the one place evservo submits work to its workers.

``evservo sweep`` (one plan of one batch: :func:`evservo.runs.sweep.run_sweep`) and ``evservo
reproduce`` (a plan per section of the report) both go through :func:`run_plans`.

A *plan* is a generator: it yields a list of items (a batch) and receives, for that list, the dict
``item key → result`` in the batch's order, so a later batch may depend on an earlier one (the
report's sudden start picks its gains from a λ sweep, then runs its grid at them); what it returns
(``StopIteration.value``) is the plan's result. Items are:

- :class:`~evservo.runs.spec.RunSpec`: a closed-loop run of the sweep engine, identified by its
  fingerprint (:func:`evservo.runs.fingerprint.run_key`), run by
  :func:`~evservo.runs.spec.execute_run` and kept in the :class:`~evservo.runs.store.SweepStore`.
  A run whose record says it finished (and whose trace is there when it keeps one) is not run
  again. Its result is its record, with ``trace_path`` (the stored trace) when it keeps a trace.
  A run that several plans ask for at once runs once.
- :class:`Task`: a module-level function called with keyword arguments, for work that is not a
  closed-loop run of a scenario (a replay of a recording, a figure's own per-step recording). Its
  result is what it returns; it is not stored, so it runs every time.

Plans advance independently: while one waits for the rest of its batch, the others' items keep the
workers busy. Dask schedules, retries the tasks of a worker that died and hands results back as they
finish (``as_completed``); nothing here schedules. A task's exception propagates; a run that raised
is a failed record (``failures="record"``, the sweep's way) or a ``RuntimeError`` naming it
(``failures="raise"``, the report's: it cannot be written without the run); its record is kept
either way, and it runs again next time.
"""

from __future__ import annotations

import importlib
import itertools
import time
from collections.abc import Callable, Generator
from contextlib import ExitStack
from dataclasses import dataclass, field
from typing import Any

from .engine import CONNECT_TIMEOUT_S, DASHBOARD_ADDRESS, dask_client
from .spec import RunSpec, execute_run, failed_record
from .store import SweepStore

Plan = Generator[list, dict, Any]
FAILURES = ("raise", "record")


@dataclass(frozen=True)
class Task:
    """Work that is not a closed-loop run: ``func`` is ``"module:function"``, called as ``func(**kwargs)``."""

    key: str
    func: str
    kwargs: dict = field(default_factory=dict)


def execute_task(task: Task) -> tuple[Any, float]:
    """The Dask task of a :class:`Task`: ``(what it returned, wall seconds)``."""
    module, name = task.func.split(":")
    fn = getattr(importlib.import_module(module), name)
    t0 = time.perf_counter()
    return fn(**task.kwargs), time.perf_counter() - t0


class RunFailed(RuntimeError):
    """A run of a plan raised (``failures="raise"``); its record, with the traceback, is in the store."""


class _PlanState:
    def __init__(self, name: str, plan: Plan) -> None:
        self.name, self.plan = name, plan
        self.order: list[str] = []
        self.results: dict[str, Any] = {}
        self.waiting: set[str] = set()
        self.value: Any = None
        self.done = False

    def next_batch(self, answer: dict | None) -> list:
        try:
            batch = next(self.plan) if answer is None else self.plan.send(answer)
        except StopIteration as stop:
            self.value, self.done = stop.value, True
            return []
        tasks = [item.key for item in batch if isinstance(item, Task)]
        if len(set(tasks)) != len(tasks):
            raise ValueError(f"plan {self.name!r}: two tasks of one batch have the same key")
        bad = [item for item in batch if not isinstance(item, (Task, RunSpec))]
        if bad:
            raise TypeError(f"plan {self.name!r} yielded a {type(bad[0]).__name__}; give RunSpec or Task items")
        self.order = list(dict.fromkeys(item.key for item in batch))
        self.results, self.waiting = {}, set()
        return batch

    def answer(self) -> dict[str, Any]:
        return {k: self.results[k] for k in self.order}


class _Driver:
    def __init__(self, store, open_client, force, failures, on_submit, on_done) -> None:
        self.store, self.open_client, self.force, self.failures = store, open_client, force, failures
        self.on_submit, self.on_done = on_submit, on_done
        self.client = None
        self.running = None
        self.pending: dict[str, tuple[object, list[_PlanState]]] = {}
        self.serial = itertools.count()

    def _delivered(self, spec: RunSpec, record: dict) -> dict:
        if record["status"] != "ok" and self.failures == "raise":
            raise RunFailed(
                f"run {spec.key} ({spec.params}) failed: {record['error']} "
                f"(traceback in {self.store.records / (spec.key + '.json')})"
            )
        if spec.traces and record["status"] == "ok":
            return {**record, "trace_path": str(self.store.traces / f"{spec.key}.npz")}
        return record

    def advance(self, st: _PlanState, answer: dict | None) -> None:
        """Send ``answer`` to the plan and queue its next batch; stored runs answer at once."""
        while True:
            batch = st.next_batch(answer)
            if st.done:
                return
            queued = 0
            for item in batch:
                if item.key in st.results or item.key in st.waiting:
                    continue
                rec = None
                if isinstance(item, RunSpec) and not self.force:
                    rec = self.store.finished(item.key, item.traces)
                if rec is not None:
                    st.results[item.key] = self._delivered(item, rec)
                    if self.on_done is not None:
                        self.on_done(st.name, item, st.results[item.key], True, 0.0)
                    continue
                st.waiting.add(item.key)
                queued += self._submit(st, item)
            if queued and self.on_submit is not None:
                self.on_submit(queued)
            if st.waiting:
                return
            answer = st.answer()

    def _submit(self, st: _PlanState, item) -> int:
        """Submit ``item`` for ``st`` (or join the same run already on its way); 1 when submitted."""
        if isinstance(item, RunSpec):
            dkey = f"evservo-run-{item.key}"
            if dkey in self.pending:
                self.pending[dkey][1].append(st)
                return 0
        else:  # a task that recurs in a later batch gets a task of its own
            dkey = f"evservo-task-{st.name}-{item.key}-{next(self.serial)}"
        if self.client is None:
            from distributed import as_completed

            self.client = self.open_client()
            self.running = as_completed()
        fn = execute_run if isinstance(item, RunSpec) else execute_task
        fut = self.client.submit(fn, item, key=dkey)
        self.pending[fut.key] = (item, [st])
        self.running.add(fut)
        return 1

    def drain(self) -> None:
        if self.running is None:
            return
        for fut in self.running:
            item, states = self.pending.pop(fut.key)
            if isinstance(item, RunSpec):
                try:
                    record, trace = fut.result()
                except Exception as exc:  # noqa: BLE001 (a task Dask gave up on, e.g. KilledWorker)
                    record, trace = failed_record(item, exc, None), None
                self.store.save(record, trace)
                wall = (record.get("summary") or {}).get("wall_time_s") or 0.0
            else:
                result, wall = fut.result()
            fut.release()
            for st in states:
                st.results[item.key] = self._delivered(item, record) if isinstance(item, RunSpec) else result
                if self.on_done is not None:
                    self.on_done(st.name, item, st.results[item.key], False, wall)
                st.waiting.discard(item.key)
                if not st.waiting:
                    self.advance(st, st.answer())


def run_plans(
    plans: dict[str, Plan],
    store: SweepStore | str,
    *,
    client=None,
    workers: int | None = None,
    scheduler: str | None = None,
    connect_timeout_s: float = CONNECT_TIMEOUT_S,
    dashboard_address: str = DASHBOARD_ADDRESS,
    force: bool = False,
    failures: str = "raise",
    on_submit: Callable[[int], None] | None = None,
    on_done: Callable[[str, object, Any, bool, float], None] | None = None,
    on_client: Callable[[object], None] | None = None,
) -> dict[str, Any]:
    """Drive every plan to its end; each plan's result by name.

    Runs are kept in ``store`` (a :class:`SweepStore` or its folder) and taken from it when they
    finished before (never with ``force``). Work goes to ``client`` if given, else to
    :func:`evservo.runs.engine.dask_client` (``workers`` local processes, their dashboard at
    ``dashboard_address``, or the ``scheduler`` address), opened only when something must run.
    ``on_submit(n)`` when n items are sent to the workers, ``on_done(plan, item, result, stored,
    wall_s)`` for each item's result (``stored``: taken from the store, not run now),
    ``on_client(client)`` once the client is open.
    """
    if failures not in FAILURES:
        raise ValueError(f"failures must be one of {FAILURES}, got {failures!r}")
    store = store if isinstance(store, SweepStore) else SweepStore(store)
    with ExitStack() as stack:

        def open_client():
            c = (
                client
                if client is not None
                else stack.enter_context(dask_client(workers, scheduler, connect_timeout_s, dashboard_address))
            )
            if on_client is not None:
                on_client(c)
            return c

        driver = _Driver(store, open_client, force, failures, on_submit, on_done)
        states = {name: _PlanState(name, plan) for name, plan in plans.items()}
        for st in states.values():
            driver.advance(st, None)
        driver.drain()
    unfinished = [n for n, st in states.items() if not st.done]
    if unfinished:
        raise RuntimeError(f"plans {unfinished} did not finish")
    return {name: st.value for name, st in states.items()}
