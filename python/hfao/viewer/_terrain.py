"""The height field on show: the input plus brush strokes (the base), and on top of
it, when animated, travelling waves. numpy or CuPy arrays alike (`xp`), so on the
CUDA backend the heights never leave the GPU."""

from __future__ import annotations

import math

import numpy as np

#: Waves as (cycles across the field east, south, radians per second, share).
WAVES = ((3.0, 2.0, 1.3, 0.6), (-2.0, 5.0, 0.9, 0.4))
#: Wave height as a share of the field's relief.
WAVE_HEIGHT = 0.06


class Terrain:
    def __init__(self, z, xp=np):
        self.xp = xp
        self.base = xp.array(z, dtype=xp.float32)  # a copy: the caller's array is never changed
        finite = self.base[xp.isfinite(self.base)]
        if finite.size == 0:
            raise ValueError("the height field has no finite cell")
        self.low, self.high = float(finite.min()), float(finite.max())
        self.relief = max(self.high - self.low, 1e-6)
        rows, cols = self.base.shape
        self._east = xp.linspace(0.0, 2.0 * math.pi, cols, dtype=xp.float32)[None, :]
        self._south = xp.linspace(0.0, 2.0 * math.pi, rows, dtype=xp.float32)[:, None]
        self.heights = self.base

    @property
    def shape(self) -> tuple:
        return self.base.shape

    def update(self, seconds: float | None) -> None:
        """Heights at animation time `seconds` (None: the base, still)."""
        if seconds is None:
            self.heights = self.base
            return
        waves = 0.0
        for east, south, speed, share in WAVES:
            waves = waves + share * self.xp.sin(
                east * self._east + south * self._south - speed * seconds
            )
        self.heights = self.base + (WAVE_HEIGHT * self.relief) * waves

    def brush(self, row: float, col: float, radius: float, amount: float) -> None:
        """Raise the base by `amount` (height units; negative lowers) at (row, col),
        tapering as a Gaussian of sigma radius/2, cut at `radius` cells."""
        rows, cols = self.base.shape
        r0, r1 = max(int(row - radius), 0), min(int(row + radius) + 2, rows)
        c0, c1 = max(int(col - radius), 0), min(int(col + radius) + 2, cols)
        if r0 >= r1 or c0 >= c1 or radius <= 0:
            return
        xp = self.xp
        rr = xp.arange(r0, r1, dtype=xp.float32)[:, None] - row
        cc = xp.arange(c0, c1, dtype=xp.float32)[None, :] - col
        d2 = rr * rr + cc * cc
        bump = xp.where(d2 <= radius * radius, xp.exp(-2.0 * d2 / (radius * radius)), 0.0)
        self.base[r0:r1, c0:c1] += (amount * bump).astype(xp.float32)
        if self.heights is not self.base:  # the still field shows the stroke at once
            self.heights = self.base
