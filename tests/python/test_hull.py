"""The hulls on their own (hfao._core.hull_horizons) against a scan of every sample:
the plain stack (everything ahead) and the windowed hull (radius-limited)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from hfao import _core

F32_EPS = float(np.finfo(np.float32).eps)


def scan_horizons(profile: np.ndarray, query: np.ndarray, skip: int, window: int = 0):
    """Steepest (profile[j] - query[i]) / (j - i) over i + 1 + skip <= j, and
    j <= i + skip + window when window > 0, in float64: O(n * window)."""
    p = profile.astype(np.float64)
    q = query.astype(np.float64)
    n = len(p)
    out = np.full(n, -np.inf)
    j = np.arange(n)
    for i in range(n):
        ahead = (j >= i + 1 + skip) & ~np.isnan(p)
        if window:
            ahead &= j <= i + skip + window
        if ahead.any():
            out[i] = np.max((p[ahead] - q[i]) / (j[ahead] - i))
    return out


def assert_matches_scan(profile, query, skip: int, window: int = 0) -> None:
    profile = np.ascontiguousarray(profile, np.float32)
    query = np.ascontiguousarray(query, np.float32)
    got = np.asarray(_core.hull_horizons(profile, query, skip, window))
    want = scan_horizons(profile, query, skip, window)
    assert got.shape == want.shape and got.dtype == np.float32
    none = np.isneginf(want)
    np.testing.assert_array_equal(np.isneginf(got), none, err_msg="-inf (nothing ahead) differs")
    assert np.isfinite(got[~none]).all()
    # float32 rounding: of each slope (relative) and of the heights the hull compares
    # (absolute, a few ulps of the largest height per unit position).
    finite = np.concatenate([profile[np.isfinite(profile)], query[np.isfinite(query)]])
    scale = float(np.abs(finite).max()) if finite.size else 0.0
    # A slope below float32's smallest subnormal rounds to zero.
    tiny = float(np.finfo(np.float32).smallest_subnormal)
    np.testing.assert_allclose(
        got[~none],
        want[~none],
        rtol=1e-5,
        atol=8 * F32_EPS * scale + tiny,
        err_msg=f"skip={skip} window={window}",
    )


heights = st.floats(-1000, 1000, allow_nan=False, width=32)


@st.composite
def profiles(draw):
    n = draw(st.integers(0, 300))
    base = draw(hnp.arrays(np.float32, n, elements=heights))
    kind = draw(st.sampled_from(["raw", "walk", "coarse"]))
    if kind == "walk":  # terrain-like: a random walk (deep, long hulls)
        base = np.cumsum(base / 100, dtype=np.float64).astype(np.float32)
    elif kind == "coarse":  # few distinct values: ties and collinear runs
        base = np.round(base / 250).astype(np.float32)
    nan_share = draw(st.sampled_from([0.0, 0.1, 0.5, 0.95]))
    holes = draw(hnp.arrays(np.float64, n, elements=st.floats(0, 1))) < nan_share
    profile = np.where(holes, np.float32(np.nan), base).astype(np.float32)
    lift = draw(st.sampled_from(["same", "above", "random"]))
    if lift == "same":  # the sweep's own case: each texel looks from its sample
        query = np.where(np.isnan(base), 0, base).astype(np.float32)
    elif lift == "above":
        query = (np.where(np.isnan(base), 0, base) + draw(st.floats(0, 50))).astype(np.float32)
    else:
        query = draw(hnp.arrays(np.float32, n, elements=heights))
    skip = draw(st.integers(0, max(0, n + 2)) | st.integers(0, 5))
    return profile, query, skip


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(profiles())
def test_hull_horizon_equals_brute_force_scan(case):
    profile, query, skip = case
    assert_matches_scan(profile, query, skip)


def dome_then_plain(n_dome: int, n_plain: int) -> np.ndarray:
    # Positions 0..n_plain-1 are a plain, then a convex dome: every dome sample is a
    # hull vertex, so the stack is deep when the plain looks at it.
    x = np.linspace(-1, 1, n_dome)
    dome = 50 * np.sqrt(1 - x**2)
    return np.concatenate([np.zeros(n_plain), dome]).astype(np.float32)


TARGETED = {
    "dome_then_plain": dome_then_plain(400, 300),
    "plain_then_dome": dome_then_plain(400, 300)[::-1].copy(),
    "dome_on_plateau": np.concatenate([np.full(200, 10.0), dome_then_plain(300, 50)]),
    "ramp_up": np.arange(500, dtype=np.float32) * 0.7,
    "ramp_down": np.arange(500, dtype=np.float32)[::-1] * 0.7,
    "concave_up": (np.arange(400, dtype=np.float32) ** 2) / 400,
    "convex_up": np.sqrt(np.arange(400, dtype=np.float32)) * 5,
    "constant": np.full(300, 123.25, np.float32),
    "single": np.array([1.0], np.float32),
    "spikes": np.where(np.arange(600) % 37 == 0, 30.0, 0.0).astype(np.float32),
    "rising_spikes": np.where(np.arange(600) % 23 == 0, np.arange(600) / 10, 0.0),
    "sawtooth": (np.arange(500) % 17).astype(np.float32),
    "alternating": np.where(np.arange(301) % 2 == 0, 1.0, -1.0),
    "nan_between": np.where(np.arange(200) % 3 == 0, np.nan, np.sin(np.arange(200) / 7)),
}


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(profiles(), st.integers(1, 40) | st.integers(1, 400))
def test_windowed_hull_horizon_equals_scan_of_the_window(case, window):
    profile, query, skip = case
    assert_matches_scan(profile, query, skip, window)


def test_windowed_hull_sees_a_popped_vertex_again_once_its_occluder_leaves():
    # From position 0 (window 6 beyond skip 0: positions 1..6) the peak at 3 is the
    # horizon; the tower at 7 hides it from every query that reaches 7, and drops
    # out of reach again, so the peak must come back.
    profile = np.zeros(12, np.float32)
    profile[3], profile[7] = 2.0, 40.0
    query = np.zeros(12, np.float32)
    got = np.asarray(_core.hull_horizons(profile, query, 0, 6))
    np.testing.assert_allclose(got[0], 2.0 / 3)  # the tower is 7 away: out of reach
    np.testing.assert_allclose(got[1], 40.0 / 6)  # now it is in reach and hides the peak
    assert_matches_scan(profile, query, 0, 6)


@pytest.mark.parametrize("window", [0, 1, 2, 5, 64, 1000])
@pytest.mark.parametrize("skip", [0, 1, 3, 17])
@pytest.mark.parametrize("name", sorted(TARGETED))
def test_hull_horizon_equals_scan_on_shaped_profiles(name, skip, window):
    profile = np.asarray(TARGETED[name], np.float32)
    queries = {
        "same": np.nan_to_num(profile, nan=0.0),
        "above": np.nan_to_num(profile, nan=0.0) + 5.0,
        "below": np.nan_to_num(profile, nan=0.0) - 5.0,
    }
    for query in queries.values():
        assert_matches_scan(profile, query, skip, window)


def test_hull_horizon_is_minus_inf_where_nothing_lies_ahead():
    profile = np.arange(10, dtype=np.float32)
    got = np.asarray(_core.hull_horizons(profile, profile.copy(), 3))
    assert np.isneginf(got[6:]).all()  # i + 1 + 3 >= 10
    assert np.isfinite(got[:6]).all()
    nan_profile = np.full(10, np.nan, np.float32)
    assert np.isneginf(np.asarray(_core.hull_horizons(nan_profile, profile, 0))).all()


def test_hull_horizon_of_a_ramp_is_its_slope():
    profile = (np.arange(64, dtype=np.float32) * 0.5).astype(np.float32)
    got = np.asarray(_core.hull_horizons(profile, profile.copy(), 0))
    np.testing.assert_array_equal(got[:-1], np.float32(0.5))
    assert np.isneginf(got[-1])


def test_hull_horizons_rejects_mismatched_lengths_and_negative_skip():
    with pytest.raises(ValueError, match="length"):
        _core.hull_horizons(np.zeros(5, np.float32), np.zeros(4, np.float32), 0)
    with pytest.raises(ValueError, match="skip"):
        _core.hull_horizons(np.zeros(5, np.float32), np.zeros(5, np.float32), -1)
    with pytest.raises(ValueError, match="window"):
        _core.hull_horizons(np.zeros(5, np.float32), np.zeros(5, np.float32), 0, -2)
