"""The corpus of bad inputs (tests/bad_input_cases.py, run by tests/bad_inputs.py): every case gets a
clear refusal (or, for the few valid ones, finishes), with no traceback, no hang and no file left behind."""

from __future__ import annotations

import pytest
from bad_inputs import counts, differences, run_corpus

pytestmark = [pytest.mark.slow, pytest.mark.timeout(900)]


def test_every_bad_input_gets_a_clear_error_and_leaves_nothing(tmp_path):
    results = run_corpus(tmp_path)
    c = counts(results)
    print({k: v for k, v in c.items() if k != "wrong"})
    assert differences(results) == []
    assert (c["traceback"], c["hang"], c["leftovers"]) == (0, 0, 0)
    assert c["tried"] >= 100 and c["clear"] == c["tried"] - c["accepted"]
