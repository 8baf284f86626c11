"""Progress reports and stopping a computation from the callback."""

import numpy as np
import pytest

import hfao


def test_progress_counts_every_direction_of_every_sweep():
    rng = np.random.default_rng(1)
    z = rng.random((40, 50)).astype(np.float32)
    calls = []
    hfao.compute(
        z,
        ("svf", "negative_openness", "shadow"),
        directions=8,
        sun_azimuth=1.0,
        sun_elevation=0.3,
        progress=lambda done, total: calls.append((done, total)),
    )
    # 8 + 1 (the sky's and the point sun's azimuths, one sweep) and 8 (of -z):
    # reported as they finish, a wave of up to two directions at a time (one of each
    # storage layout), ending at the total.
    done = [d for d, _ in calls]
    assert all(t == 17 for _, t in calls) and done[-1] == 17
    assert all(1 <= b - a <= 2 for a, b in zip([0, *done], done))


@pytest.mark.parametrize("threads", [1, 2])
def test_an_exception_in_the_callback_stops_and_propagates(threads):
    rng = np.random.default_rng(2)
    z = rng.random((60, 60)).astype(np.float32)
    seen = []

    def stop_at_three(done, total):
        seen.append(done)
        if done >= 3:
            raise KeyboardInterrupt

    before = hfao.compute(z, "svf", directions=16, threads=threads)["svf"]
    with pytest.raises(KeyboardInterrupt):
        hfao.compute(z, "svf", directions=16, threads=threads, progress=stop_at_three)
    assert seen[-1] in (3, 4) and len(seen) <= 3  # nothing ran after the stop
    # The core is usable afterwards and gives the same answer as before.
    after = hfao.compute(z, "svf", directions=16, threads=threads)["svf"]
    np.testing.assert_array_equal(after, before)


def test_progress_must_be_callable():
    with pytest.raises(TypeError, match="progress"):
        hfao.compute(np.zeros((4, 4)), "svf", progress=3)


def test_the_reference_reports_each_direction_as_it_finishes():
    # It reported once, after every direction (and Ctrl-C waited for all of them).
    z = np.random.default_rng(2).random((12, 14)).astype(np.float32)
    calls = []
    hfao.compute(z, "svf", directions=5, backend="reference",
                 progress=lambda done, total: calls.append((done, total)))  # fmt: skip
    assert calls == [(d, 5) for d in range(1, 6)]
