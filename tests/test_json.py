import json
import math

import numpy as np
import pytest

from heaparchive._json import clean, dumps, finite_or_none, json_default


def test_clean_gives_plain_values_and_none_for_non_finite():
    obj = {"a": np.float32(1.5), "b": [np.int64(4), np.bool_(True), (1, float("inf"))],
           "c": {"x": np.float64(-np.inf)}, "d": np.array([1.0, np.nan]), "e": "s", "f": None, 3: 2}
    out = clean(obj)
    assert out == {"a": 1.5, "b": [4, True, [1, None]], "c": {"x": None}, "d": [1.0, None], "e": "s", "f": None, "3": 2}
    assert type(out["a"]) is float and type(out["b"][0]) is int and type(out["b"][1]) is bool
    json.dumps(out, allow_nan=False)


def test_clean_reports_the_paths_it_replaced():
    bad: list[str] = []
    clean({"c": math.nan, "d": [1.0, [2.0, math.inf]], "e": {"x": np.float64(np.nan)}}, bad=bad)
    assert bad == [".c", ".d[1][1]", ".e.x"]


def test_dumps_is_strict_and_knows_numpy():
    assert dumps({"a": np.int32(2), "b": np.arange(2)}) == '{"a": 2, "b": [0, 1]}'
    with pytest.raises(ValueError):
        dumps({"a": math.nan})
    with pytest.raises(TypeError, match="not JSON serialisable: object"):
        dumps(object())
    assert dumps({"o": 1.0, "n": math.nan}, allow_nan=True) == '{"o": 1.0, "n": NaN}'


def test_json_default_fallback():
    assert json_default(object, fallback=lambda o: "x") == "x"
    assert finite_or_none(True) is None and finite_or_none("2") == 2.0 and finite_or_none(math.inf) is None
