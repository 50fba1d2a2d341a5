"""Plans on the sweep engine (:func:`evservo.runs.plans.run_plans`): batches that depend on the last,
runs taken from the store, one run asked for twice runs once, a failed run named."""

from __future__ import annotations

from dataclasses import replace

import pytest

from evservo.runs.engine import dask_client
from evservo.runs.grid import Grid
from evservo.runs.plans import RunFailed, Task, run_plans
from evservo.runs.store import SweepStore
from evservo.runs.sweep import plan_runs

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def client():
    with dask_client(workers=2) as c:
        yield c


def _specs(**fixed):
    return plan_runs(Grid("arm-still", axes={"lambda_per_s": [10.0, 20.0]}, duration_s=0.1, fixed=fixed), traces=True)


def test_batches_follow_their_answers_and_stored_runs_do_not_run_again(tmp_path, client):
    specs = _specs()

    def plan():
        res = yield [Task("x", "json:dumps", {"obj": [1, 2]}), specs[0]]
        assert res["x"] == "[1, 2]" and res[specs[0].key]["status"] == "ok"
        res = yield [specs[0], specs[1]]  # the first is in the store by now
        return sorted(r["summary"]["lambda_per_s"] for r in res.values())

    def other():  # asks for a run the first plan runs at the same time
        res = yield [specs[0]]
        return res[specs[0].key]["key"]

    submitted, stored = [], []
    out = run_plans(
        {"a": plan(), "b": other()},
        tmp_path,
        client=client,
        on_submit=submitted.append,
        on_done=lambda plan, item, result, was_stored, wall: stored.append((plan, item.key, was_stored)),
    )
    assert out == {"a": [10.0, 20.0], "b": specs[0].key}
    assert sum(submitted) == 3  # the task, run 0 (once for both plans), run 1
    assert ("a", specs[0].key, True) in stored  # the second batch took run 0 from the store

    def again():
        res = yield [specs[1], specs[0]]
        return list(res)

    opened = lambda c: pytest.fail("a client was opened although both runs were in the store")  # noqa: E731
    assert run_plans({"c": again()}, tmp_path, on_client=opened) == {"c": [specs[1].key, specs[0].key]}
    rec = SweepStore(tmp_path).finished(specs[1].key, traces=True)
    assert rec is not None and (tmp_path / "traces" / f"{specs[1].key}.npz").is_file()


def test_a_failed_run_is_named_or_recorded(tmp_path, client):
    spec = replace(_specs()[0], version="0+elsewhere")  # the worker refuses a run planned on another version

    def plan():
        res = yield [spec]
        return res[spec.key]["status"]

    with pytest.raises(RunFailed, match=f"run {spec.key} .*planned on 0\\+elsewhere"):
        run_plans({"p": plan()}, tmp_path, client=client)
    assert SweepStore(tmp_path).record(spec.key)["status"] == "failed"
    assert run_plans({"p": plan()}, tmp_path, client=client, failures="record") == {"p": "failed"}
