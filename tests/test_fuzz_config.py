"""Property-based tests of the study loader (`graindem.studies.config`): malformed TOML and
random values anywhere in a valid study.

The contract is the one of the rest of the API: ``Study.from_toml`` / ``Study.from_dict`` either
return a Study or raise ``ValueError`` whose message starts with the key path (``study.sweep.
friction[2]: ...``, or the file name for a syntax error); nothing else escapes. A study that
loads round-trips through ``to_dict``.
"""

from __future__ import annotations

import datetime
import json
import math
import os

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from graindem.studies.config import Study

EXAMPLES = int(os.environ.get("GRAINDEM_FUZZ_EXAMPLES", "300"))
FUZZ = settings(
    max_examples=EXAMPLES,
    deadline=None,
    database=None,
    derandomize=os.environ.get("GRAINDEM_FUZZ_RANDOM") is None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)


def valid_table() -> dict:
    """A small valid study as plain tables."""
    return Study(name="fuzz", materials={"glass": "glass", "rubber": "rubber_1"},
                 composition={"fractions": {"glass": 0.7, "rubber": 0.3}},
                 contact={"law": "hertz", "tangential": "mindlin"},
                 sweep={"volume_fraction": [0.7, 0.65], "friction": [0.0, 0.3]}).to_dict()


# ---- a TOML writer for the values TOML has ---------------------------------------------------

def toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, datetime.datetime | datetime.date | datetime.time):
        return v.isoformat()
    if isinstance(v, list | tuple):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{json.dumps(str(k))} = {toml_value(x)}"
                               for k, x in v.items()) + "}"
    raise TypeError(v)


def to_toml(table: dict) -> str:
    return "\n".join(f"{json.dumps(str(k))} = {toml_value(v)}" for k, v in table.items()) + "\n"


# ---- the contract -----------------------------------------------------------------------------

def load(call):
    """Runs ``call()``: a Study, or a ValueError naming the study key (or the source)."""
    try:
        study = call()
    except ValueError as e:
        msg = str(e)
        assert msg.startswith("study"), f"the message names no study key: {msg!r}"
        return e
    except (KeyboardInterrupt, SystemExit):
        raise
    except BaseException as e:  # noqa: BLE001 - whatever escapes is a bug
        pytest.fail(f"{type(e).__module__}.{type(e).__name__} escaped: {e}")
    assert isinstance(study, Study)
    assert Study.from_dict(study.to_dict()) == study
    return study


def leaves(table, path=()):
    """Every (path, value) of the nested tables and arrays."""
    if isinstance(table, dict):
        for k, v in table.items():
            yield from leaves(v, (*path, k))
    elif isinstance(table, list):
        for i, v in enumerate(table):
            yield from leaves(v, (*path, i))
    yield path, table


def replaced(table, path, value):
    if not path:
        return value
    out = dict(table) if isinstance(table, dict) else list(table)
    out[path[0]] = replaced(out[path[0]], path[1:], value)
    return out


SCALARS = st.one_of(
    st.booleans(),
    st.integers(),
    st.sampled_from([2**63, -(2**63) - 1, 10**400, -(10**400)]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0, -1, 1e-300, 1e300, -0.0, 0.5, 1.0, 2, 10**6]),
    st.text(max_size=12),
    st.sampled_from(["linear", "hertz", "glass", "rubber", "none", "", "preset", "volume"]),
    st.dates(),
    st.times(),
    st.datetimes(),
)
VALUES = st.recursive(SCALARS, lambda inner: st.one_of(
    st.lists(inner, max_size=4),
    st.dictionaries(st.sampled_from(["name", "steps", "glass", "x", "preset", "density"]),
                    inner, max_size=3)), max_leaves=8)


@FUZZ
@given(data=st.data())
def test_any_value_anywhere_loads_or_is_refused_by_key(data):
    table = valid_table()
    paths = [p for p, _ in leaves(table) if p]
    path = data.draw(st.sampled_from(paths), label="path")
    value = data.draw(VALUES, label="value")
    mutated = replaced(table, path, value)
    load(lambda: Study.from_dict(mutated))
    load(lambda: Study.from_toml(to_toml(mutated)))


@FUZZ
@given(data=st.data())
def test_a_wrong_type_is_refused_at_its_key(data):
    table = valid_table()
    numeric = [p for p, v in leaves(table)
               if isinstance(v, int | float) and not isinstance(v, bool)]
    path = data.draw(st.sampled_from(numeric), label="path")
    value = data.draw(st.sampled_from(
        ["1.0", datetime.date(2020, 1, 1), {"a": 1}, [1.0], True]), label="value")
    result = load(lambda: Study.from_dict(replaced(table, path, value)))
    assert isinstance(result, ValueError), f"{path} = {value!r} was accepted"
    key = str(path[-1]) if not isinstance(path[-1], int) else f"[{path[-1]}]"
    assert key in str(result), (path, str(result))


@FUZZ
@given(data=st.data())
def test_unknown_and_missing_keys(data):
    table = valid_table()
    tables = [p for p, v in leaves(table) if isinstance(v, dict)]
    path = data.draw(st.sampled_from(tables), label="table")
    node = table
    for k in path:
        node = node[k]
    if data.draw(st.booleans(), label="drop") and node:
        key = data.draw(st.sampled_from(sorted(node)), label="key")
        node = {k: v for k, v in node.items() if k != key}
    else:
        node = {**node, data.draw(st.text(min_size=1, max_size=8), label="new key"): 1.0}
    load(lambda: Study.from_dict(replaced(table, path, node)))


@FUZZ
@given(data=st.data())
def test_malformed_toml_text(data):
    text = to_toml(valid_table())
    cut = data.draw(st.integers(0, len(text)), label="at")
    how = data.draw(st.sampled_from(["truncate", "delete", "insert", "duplicate", "garbage"]),
                    label="how")
    if how == "truncate":
        text = text[:cut]
    elif how == "delete":
        text = text[:cut] + text[cut + data.draw(st.integers(1, 20), label="span"):]
    elif how == "insert":
        text = text[:cut] + data.draw(st.text(max_size=8), label="chars") + text[cut:]
    elif how == "duplicate":
        lines = text.splitlines(keepends=True)
        k = cut % len(lines)
        text = "".join(lines[: k + 1] + lines[k:])
    else:
        text = data.draw(st.text(max_size=200), label="text")
    load(lambda: Study.from_toml(text))


def test_a_valid_study_round_trips_through_toml():
    table = valid_table()
    study = load(lambda: Study.from_toml(to_toml(table)))
    assert isinstance(study, Study)
    assert study.to_dict() == table


def test_an_integer_beyond_the_float_range_is_refused_by_key():
    """TOML integers have no bound in Python's parser; 10^400 used to raise OverflowError."""
    table = replaced(valid_table(), ("packing", "mean_radius"), 10**400)
    result = load(lambda: Study.from_toml(to_toml(table)))
    assert isinstance(result, ValueError)
    assert "packing.mean_radius" in str(result)
