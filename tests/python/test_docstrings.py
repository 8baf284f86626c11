"""The examples in the docstrings run, and say what they print."""

from __future__ import annotations

import doctest
import importlib

import pytest

MODULES = ["hfao.api", "hfao.io", "hfao._xarray", "hfao.preview"]


@pytest.mark.parametrize("name", MODULES)
def test_the_examples_in_the_docstrings_hold(name):
    if name == "hfao._xarray":
        pytest.importorskip("xarray")
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert result.attempted > 0, f"{name} has no examples"
    assert result.failed == 0, f"{result.failed} of {result.attempted} examples in {name} fail"
