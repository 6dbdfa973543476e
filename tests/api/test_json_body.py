"""The API's JSON text: member by member, yet the same text as one json.dumps call."""

from __future__ import annotations

import json
import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from app.api.deps import dumps

_scalars = (
    st.none() | st.booleans() | st.integers() | st.floats(allow_nan=False, allow_infinity=False) | st.text()
)
_values = st.recursive(
    _scalars,
    lambda kids: st.lists(kids, max_size=4) | st.dictionaries(st.text(), kids, max_size=4),
    max_leaves=20,
)


@given(st.dictionaries(st.text(), _values, max_size=8) | _values)
def test_the_text_is_json_dumps_with_compact_separators(obj: object) -> None:
    assert dumps(obj) == json.dumps(obj, separators=(",", ":"), ensure_ascii=False)


def test_non_string_keys_are_encoded_as_json_does() -> None:
    obj = {1: "a", False: "b", None: "c", 2.5: "d"}
    assert dumps(obj) == json.dumps(obj, separators=(",", ":"), ensure_ascii=False)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_a_value_json_has_not_is_refused(bad: float) -> None:
    with pytest.raises(ValueError):
        dumps({"t_s": [0.0, bad]})
