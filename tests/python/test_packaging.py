"""What a source distribution and an install carry beside the code."""

from __future__ import annotations

import importlib.metadata
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _pyproject() -> str:
    path = ROOT / "pyproject.toml"
    if not path.is_file():
        pytest.skip("pyproject.toml is not in this checkout")
    return path.read_text(encoding="utf-8")


def test_the_licence_the_project_declares_ships_as_a_file():
    # README: "hfao is licensed under Apache-2.0", pyproject the same, but no licence
    # text was in the repository, so none went into the sdist or the wheel.
    assert re.search(r'license\s*=\s*\{\s*text\s*=\s*"Apache-2.0"', _pyproject())
    text = (ROOT / "LICENSE").read_text(encoding="utf-8")
    assert "Apache License" in text and "Version 2.0, January 2004" in text
    assert "TERMS AND CONDITIONS FOR USE, REPRODUCTION, AND DISTRIBUTION" in text


def test_the_installed_package_carries_its_licence():
    files = importlib.metadata.distribution("hfao").files or []
    assert "LICENSE" in {Path(str(f)).name for f in files}
