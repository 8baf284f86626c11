"""Shared helpers for the hfao tests: the real-DEM crops and their reference results."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import hfao

DATA = Path(__file__).resolve().parents[1] / "data"

#: The crops in tests/data (see tests/data/README.md for sources and licences).
CROPS = (
    "slovenia_lidar",
    "slovenia_lidar_nanholes",
    "minnesota_lidar",
    "swisstopo_heightmap",
    "srtm_rainier_voids",
)

#: Directions of the reference comparisons (the reference is slow).
REFERENCE_DIRECTIONS = 32

#: Quantities the reference comparisons look at (one reference sweep gives all).
REFERENCE_QUANTITIES = ("svf", "ao", "openness", "bent_normals", "horizon")


@pytest.fixture
def run(tmp_path, monkeypatch):
    """run(*args) -> click's Result of ``hfao ARGS`` in `tmp_path`."""
    from click.testing import CliRunner

    from hfao.cli import cli

    monkeypatch.chdir(tmp_path)

    def invoke(*args):
        return CliRunner().invoke(cli, [str(a) for a in args], catch_exceptions=False)

    return invoke


@pytest.fixture(autouse=True)
def _auto_means_cpu(request, monkeypatch):
    """backend="auto" runs the CPU outside test_cuda.py. Many tests compare results
    bit for bit; on a machine with a GPU "auto" would pick CUDA, whose atomic sums
    vary in the last bit from run to run. The GPU is tested, explicitly, there."""
    if request.module.__name__ != "test_cuda":
        monkeypatch.setattr(hfao._backends, "auto_backend", lambda: "cpu")


def load_crop(name: str) -> tuple[np.ndarray, tuple[float, float]]:
    """Heights (float32, NaN = nodata) and (dx, dy) in metres of one crop."""
    with np.load(DATA / f"{name}.npz", allow_pickle=False) as f:
        z = f["z"]
        cell = (float(f["dx"]), float(f["dy"]))
    assert z.dtype == np.float32 and z.ndim == 2
    return z, cell


@pytest.fixture(scope="session")
def crop():
    """crop(name) -> (z, (dx, dy)); each file read once per session."""
    cache: dict = {}

    def get(name: str):
        if name not in cache:
            cache[name] = load_crop(name)
        z, cell = cache[name]
        return z.copy(), cell

    return get


def _cached_results(crop, backend: str):
    """name -> dict of `backend`'s quantities for that crop, computed once."""
    cache: dict = {}

    def get(name: str) -> dict:
        if name not in cache:
            z, cell = crop(name)
            cache[name] = hfao.compute(
                z,
                REFERENCE_QUANTITIES,
                cell_size=cell,
                directions=REFERENCE_DIRECTIONS,
                backend=backend,
            )
        return cache[name]

    return get


@pytest.fixture(scope="session")
def reference_result(crop):
    """reference_result(name) -> dict of the brute-force reference's quantities.

    Computed once per crop per session: the float64 ray march is slow.
    """
    return _cached_results(crop, "reference")


@pytest.fixture(scope="session")
def cpu_result(crop):
    """cpu_result(name) -> dict of the CPU backend's quantities, same settings."""
    return _cached_results(crop, "cpu")
