"""json_ready: numpy to plain data; a non-finite float becomes null or an error naming its place,
as the caller says."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from articulation.jsondata import json_ready


def test_numpy_values_become_plain_json_data():
    doc = {"a": np.float64(1.5), 2: (np.int32(3), np.bool_(True)), "arr": np.arange(3.0)}
    assert json_ready(doc, nonfinite="error") == {"a": 1.5, "2": [3, True], "arr": [0.0, 1.0, 2.0]}


def test_null_turns_every_non_finite_float_into_none():
    doc = {"ratio": math.inf, "values": np.array([1.0, np.nan, -np.inf]), "n": np.float32("nan")}
    out = json_ready(doc, nonfinite="null")
    assert out == {"ratio": None, "values": [1.0, None, None], "n": None}
    json.dumps(out, allow_nan=False)


@pytest.mark.parametrize(
    "doc, where",
    [
        (math.nan, "/"),
        ({"run": {"wall_s": math.inf}}, "/run/wall_s"),
        ({"cases": [{"x": 1.0}, {"x": np.float64(-np.inf)}]}, "/cases/1/x"),
        ({"a": np.array([[0.0], [np.nan]])}, "/a/1/0"),
    ],
)
def test_error_names_where_the_non_finite_float_is(doc, where):
    with pytest.raises(ValueError, match=f"at {where} has no JSON form"):
        json_ready(doc, nonfinite="error")


def test_the_choice_is_required_and_checked():
    with pytest.raises(TypeError):
        json_ready({"x": 1.0})  # type: ignore[call-arg]
    with pytest.raises(ValueError, match="nonfinite must be 'null' or 'error', was 'zero'"):
        json_ready(1.0, nonfinite="zero")  # type: ignore[arg-type]
