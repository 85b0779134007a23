import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from articulation.checkpoint import dumps, loads
from articulation.errors import DataError

leaves = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(2**40), 2**40),
    st.text(max_size=8),
    st.floats(allow_nan=True, allow_infinity=True),
    hnp.arrays(np.float64, st.integers(0, 5)),
)
trees = st.recursive(
    leaves,
    lambda c: st.one_of(
        st.lists(c, max_size=4), st.dictionaries(st.text(max_size=5), c, max_size=4)
    ),
    max_leaves=12,
)


def _same(a, b):
    if isinstance(a, np.ndarray):
        return (
            isinstance(b, np.ndarray)
            and a.shape == b.shape
            and np.array_equal(a.view(np.uint64), b.view(np.uint64))
        )
    if isinstance(a, float):
        return isinstance(b, float) and (a == b or (math.isnan(a) and math.isnan(b)))
    if isinstance(a, dict):
        return set(a) == set(b) and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, list):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    return a == b and type(a) is type(b)


@given(trees)
def test_roundtrip_is_exact(tree):
    state = {"root": tree}
    assert _same(state, loads(dumps(state)))


def test_rejects_objects_and_garbage():
    with pytest.raises(DataError, match="type"):
        dumps({"x": object()})
    with pytest.raises(DataError, match="not a checkpoint"):
        loads(b"garbage")
