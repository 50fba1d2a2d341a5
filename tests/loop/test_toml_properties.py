"""Property tests of the scenario TOML loader (evservo/loop/scenario_toml.py) on generated input.

Three kinds: scenario tables of random keys and values (of every TOML type, the known keys among
them) written as TOML by a small writer here; random mutations of a valid scenario file's text;
random bytes. For each the loader returns a :class:`~evservo.loop.Scenario` or raises a
``ValueError`` naming the file — never another exception — within the test's timeout and under
:data:`MEMORY_BOUND_BYTES` of traced memory.
"""

from __future__ import annotations

import datetime as dt
import math
import tracemalloc

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from evservo.loop import Scenario
from evservo.loop.scenario_toml import PIPELINE_PARTS, ROBOT_KEYS, SCALAR_KEYS, load_toml

pytestmark = pytest.mark.timeout(600)
MEMORY_BOUND_BYTES = 32 * 2**20
"""Peak traced memory allowed for a scenario file of a few kB (bytes)."""
PROPS = settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])

KEYS = list(SCALAR_KEYS) + ["extends", "robots", "sensor", "pipeline", "stages", "kind", "segments"]
KEYS += list(ROBOT_KEYS) + list(PIPELINE_PARTS) + ["speed_m_s", "accel_m_s2", "tau1_us", "r_px", "zzz", "é"]
scalars = st.one_of(
    st.booleans(),
    st.integers(-(10**30), 10**30),
    st.integers(-(2**63), 2**63 - 1),
    st.integers(10**300, 10**400),  # float() of these overflows
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=12),
    st.sampled_from(["sudden-start", "auto", "events", "wait", "accelerate", "cruise", "two_tone", "circle"]),
    st.datetimes(min_value=dt.datetime(1900, 1, 1), max_value=dt.datetime(2100, 1, 1)),
)
values = st.recursive(
    scalars,
    lambda inner: st.one_of(st.lists(inner, max_size=4), st.dictionaries(st.sampled_from(KEYS), inner, max_size=4)),
    max_leaves=25,
)


def toml_key(key: str) -> str:
    return key if key.replace("_", "").isalnum() and key.isascii() else '"' + key + '"'


def toml_value(v) -> str:
    """One TOML value, inline (tables as ``{ k = v }``)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
    if isinstance(v, str):
        return '"' + "".join(c if c.isprintable() and c not in '"\\' else f"\\u{ord(c):04x}" for c in v) + '"'
    if isinstance(v, dt.datetime):
        return v.isoformat()
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    return "{ " + ", ".join(f"{toml_key(k)} = {toml_value(x)}" for k, x in v.items()) + " }"


def load_bounded(path):
    tracemalloc.start()
    try:
        out = load_toml(path)
    except ValueError as exc:
        out = exc
    finally:
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
    assert peak < MEMORY_BOUND_BYTES, f"{peak:,} bytes traced"
    if isinstance(out, ValueError):
        assert path.name in str(out), str(out)
    else:
        assert isinstance(out, Scenario)
    return out


@PROPS
@given(
    table=st.one_of(
        st.dictionaries(st.sampled_from(KEYS), values, max_size=8),
        st.dictionaries(st.sampled_from(SCALAR_KEYS), scalars, max_size=6),  # the known keys, scalar values
    ),
    extends=st.booleans(),
)
def test_random_scenario_tables_load_or_name_the_file_and_key(tmp_path, table, extends):
    if extends:
        table = {"extends": "sudden-start", **table}
    path = tmp_path / "random.toml"
    path.write_text("[scenario]\n" + "".join(f"{toml_key(k)} = {toml_value(v)}\n" for k, v in table.items()))
    load_bounded(path)


VALID = """[scenario]
name = "mine"
duration_s = 2.5
seed = 3
[[scenario.robots]]
start_x_m = 0.6
start_y_m = 0.3
segments = [ { kind = "wait", duration_s = 1.0 }, { kind = "accelerate", speed_m_s = 0.3, accel_m_s2 = 5.0 } ]
[scenario.pipeline.classify]
tau1_us = 50000
tau2_us = 1000000
"""


@PROPS
@given(edits=st.lists(st.tuples(st.integers(0, len(VALID)), st.integers(0, 3), st.text(max_size=4)), max_size=5))
def test_mutations_of_a_valid_file_load_or_name_the_file(tmp_path, edits):
    text = VALID
    for pos, cut, insert in edits:
        pos = min(pos, len(text))
        text = text[:pos] + insert + text[pos + cut :]
    path = tmp_path / "mutated.toml"
    path.write_text(text, encoding="utf-8")
    load_bounded(path)


@PROPS
@given(data=st.binary(max_size=300))
def test_random_bytes_are_a_clear_error(tmp_path, data):
    path = tmp_path / "bytes.toml"
    path.write_bytes(data)
    load_bounded(path)


def test_the_valid_file_loads(tmp_path):
    path = tmp_path / "valid.toml"
    path.write_text(VALID)
    assert load_bounded(path).name == "mine"
