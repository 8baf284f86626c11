"""The examples in the docstrings run, and say what they print."""

from __future__ import annotations

import doctest
import importlib
import importlib.util

import pytest

MODULES = ["hfao.api", "hfao.io", "hfao._xarray", "hfao.preview"]
# Extras an example may use: without them installed, its docstring's examples are
# left out (the extras' own tests skip likewise).
EXTRAS = ("xarray", "zarr", "dask")


def _installed(module: str) -> bool:
    try:
        return importlib.util.find_spec(module) is not None
    except ImportError:
        return False


def _missing_extras(test: doctest.DocTest) -> list:
    source = "".join(example.source for example in test.examples)
    return [m for m in EXTRAS if m in source and not _installed(m)]


@pytest.mark.parametrize("name", MODULES)
def test_the_examples_in_the_docstrings_hold(name):
    if name == "hfao._xarray":
        pytest.importorskip("xarray")
    module = importlib.import_module(name)
    flags = doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE
    runner = doctest.DocTestRunner(optionflags=flags)
    tests = [t for t in doctest.DocTestFinder().find(module) if t.examples]
    assert tests, f"{name} has no examples"
    for test in tests:
        if not _missing_extras(test):
            runner.run(test)
    result = runner.summarize(verbose=False)
    assert result.failed == 0, f"{result.failed} of {result.attempted} examples in {name} fail"
    if result.attempted == 0:
        pytest.skip(f"every example of {name} needs an extra that is not installed")
