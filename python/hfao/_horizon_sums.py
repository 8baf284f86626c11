"""Quantities from horizon angles, summed a batch of directions at a time, float32.

For the out-of-core scheme (``_dask``), which takes each texel's horizon as the
larger of an exact near one and a coarse far one and then needs the quantities
the core would have accumulated. The formulas are the core's (`quantities.h`,
DESIGN.md "Quantities"); numpy or CuPy arrays alike.
"""

from __future__ import annotations

import math

import numpy as np

#: Quantities that are fractions, clamped to [0, 1] once a texel's sums are complete
#: (float32 sums cross 1 by an ulp), as the core's assembly does (layouts.h).
FRACTIONS = frozenset({"svf", "ao", "shadow"})


def one_minus_sin(e, xp=np):
    """1 - sin e as 2 sin^2(pi/4 - e/2): its digits kept near the zenith, where the
    plain difference cancels (quantities.h does the same)."""
    return 2 * xp.sin(np.float32(math.pi / 4) - e / 2) ** 2


def gradient(z, dx: float, dy: float, xp=np):
    """(dz/d east, dz/d north) in float32: central differences, one-sided at the
    borders and beside NaN, as the core's normals."""
    pad = xp.pad(z, 1, constant_values=xp.nan)

    def along(minus, plus, mid, h):
        lo, hi = xp.isfinite(minus), xp.isfinite(plus)
        central = (plus - minus) / (2 * h)
        forward, backward = (plus - mid) / h, (mid - minus) / h
        out = xp.where(lo & hi, central, xp.where(hi, forward, xp.where(lo, backward, 0)))
        return out.astype(xp.float32)

    with np.errstate(invalid="ignore"):
        east = along(pad[1:-1, :-2], pad[1:-1, 2:], z, dx)
        north = along(pad[2:, 1:-1], pad[:-2, 1:-1], z, dy)
    return east, north


class HorizonSums:
    """The quantities of `outputs` over the texels `inner` of a window of heights,
    fed horizon angles (directions, rows, cols) of `sweep`'s azimuths in batches."""

    def __init__(self, window, inner: tuple, dx, dy, outputs: set, sweep, xp=np):
        self.xp, self.sweep, self.outputs = xp, sweep, set(outputs)
        self.nodata = xp.isnan(window[inner])
        shape = self.nodata.shape
        self.sums = {}
        for name in self.outputs - {"horizon"}:
            self.sums[name] = xp.zeros((*shape, 3) if name == "bent_normals" else shape, xp.float32)
        if "horizon" in self.outputs:
            self.sums["horizon"] = xp.empty((len(sweep.azimuths), *shape), xp.float32)
        if self.outputs & {"ao", "bent_normals"}:
            gx, gy = gradient(window, dx, dy, xp)
            self.gx, self.gy = gx[inner], gy[inner]
            self.nz = 1 / xp.sqrt(1 + self.gx**2 + self.gy**2)

    def add(self, g, first: int) -> None:
        """Horizons g of azimuths first, first + 1, ... of the sweep."""
        xp, s = self.xp, self.sweep
        for k in range(g.shape[0]):
            d = first + k
            self._add_direction(g[k], d, float(s.weights[d]), float(s.azimuths[d]))
        if "horizon" in self.sums:
            self.sums["horizon"][first : first + g.shape[0]] = g
        if "sun" in self.sums:
            stop = first + g.shape[0]
            low, high, weight = (
                xp.asarray(v[first:stop, None, None]) for v in (s.sun_low, s.sun_high, s.sun_weight)
            )
            # The solid angle of each strip's chord above the horizon, in 1 - sin e.
            lo, hi = one_minus_sin(low, xp), one_minus_sin(high, xp)
            span = lo - hi
            with np.errstate(invalid="ignore", divide="ignore"):
                chord = xp.clip(
                    (xp.minimum(one_minus_sin(g, xp), lo) - hi) / xp.where(span > 0, span, 1), 0, 1
                )
            visible = xp.where(span > 0, chord, (low > g).astype(xp.float32))
            self.sums["sun"] += (weight * visible).sum(axis=0)

    def _add_direction(self, g, d: int, weight: float, azimuth: float) -> None:
        xp, sums = self.xp, self.sums
        w = np.float32(weight)
        if "svf" in sums:
            sums["svf"] += w * xp.sin(xp.maximum(g, 0))
        if "openness" in sums:
            sums["openness"] += w * (np.float32(math.pi / 2) - g)
        if not (self.outputs & {"ao", "bent_normals"}):
            return
        east, north = np.float32(math.sin(azimuth)), np.float32(math.cos(azimuth))
        tangent = self.gx * east + self.gy * north
        a = xp.maximum(g, xp.arctan(tangent))
        nhu = -tangent * self.nz
        if "ao" in sums:
            term = (
                nhu * (np.float32(math.pi / 2) - a - xp.sin(2 * a) / 2) + self.nz * xp.cos(a) ** 2
            )
            sums["ao"] += w * term
        if "bent_normals" in sums:
            sa, ca = xp.sin(a), xp.cos(a)
            # The sums in powers of 1 - sin a: no cancellation near the zenith.
            drop = one_minus_sin(a, xp)
            horizontal = nhu * (drop**2 * (2 + sa) / 3) + self.nz * ca**3 / 3
            up = nhu * ca**3 / 3 + self.nz * drop * (1 + sa + sa**2) / 3
            v = sums["bent_normals"]
            v[..., 0] += w * east * horizontal
            v[..., 1] += w * north * horizontal
            v[..., 2] += w * up

    def result(self) -> dict:
        xp, out = self.xp, dict(self.sums)
        if "svf" in out:
            out["svf"] = 1 - out["svf"]
        for name in FRACTIONS & out.keys():
            out[name] = xp.clip(out[name], 0, 1)
        if "bent_normals" in out:
            v = out["bent_normals"]
            out["bent_normals"] = v / xp.linalg.norm(v, axis=-1, keepdims=True)
        for name, value in out.items():
            if name == "horizon":
                value[:, self.nodata] = xp.nan
            else:
                value[self.nodata] = xp.nan
        return out


class FarHorizons:
    """Bilinear interpolation of coarse horizons at fine texels: `shape` texels from
    fine (row, col) `first`, from coarse planes that start at coarse (row, col)
    `far_origin` of a coarse field of `coarse_shape` in blocks of f x f cells.
    NaN (all-nodata blocks) is left out of the weights; -pi/2 where all four are."""

    def __init__(self, first: tuple, shape: tuple, far_origin: tuple, f: int,
                 coarse_shape: tuple, xp=np):  # fmt: skip
        def axis(start, count, origin, size):
            u = (start + np.arange(count) + 0.5) / f - 0.5  # coarse coordinate of the centres
            lo = np.clip(np.floor(u), 0, size - 1).astype(np.int64)
            hi = np.minimum(lo + 1, size - 1)
            t = np.clip(u - lo, 0, 1).astype(np.float32)
            return xp.asarray(lo - origin), xp.asarray(hi - origin), xp.asarray(t)

        self.xp = xp
        self.rows = axis(first[0], shape[0], far_origin[0], coarse_shape[0])
        self.cols = axis(first[1], shape[1], far_origin[1], coarse_shape[1])

    def __call__(self, plane):
        """The coarse horizons `plane` (coarse rows, cols) at the fine texels."""
        xp = self.xp
        (r0, r1, tr), (c0, c1, tc) = self.rows, self.cols
        valid = xp.isfinite(plane)
        # Bilinear is separable and linear: interpolate the valid values and their
        # weights, along the few coarse rows first, then between them.
        out = []
        for values in (xp.where(valid, plane, 0).astype(xp.float32), valid.astype(xp.float32)):
            across = values[:, c0] * (1 - tc) + values[:, c1] * tc
            out.append(across[r0] * (1 - tr)[:, None] + across[r1] * tr[:, None])
        num, den = out
        with np.errstate(invalid="ignore", divide="ignore"):
            return xp.where(den > 0, num / den, np.float32(-math.pi / 2)).astype(xp.float32)
