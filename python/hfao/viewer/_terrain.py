"""The height field on show: the input plus brush strokes (the base), and on top of
it, when animated, travelling waves. numpy or CuPy arrays alike (`xp`), so on the
CUDA backend the heights never leave the GPU."""

from __future__ import annotations

import math

import numpy as np

#: Waves as (cycles across the field east, south, radians per second, share).
WAVES = ((3.0, 2.0, 1.3, 0.6), (-2.0, 5.0, 0.9, 0.4))
#: Wave height as a share of the field's `scale`.
WAVE_HEIGHT = 0.06
#: The least `scale`, as a share of the field's longer side: on a flat field the
#: relief is 0, and strokes and waves measured by it did nothing.
FLAT_SCALE = 0.01


class Terrain:
    def __init__(self, z, xp=np, extent: float | None = None):
        """`extent`: the field's longer side in height units (cells times cell size
        over z_scale) [default: cells of one height unit]."""
        self.xp = xp
        self.base = xp.array(z, dtype=xp.float32)  # a copy: the caller's array is never changed
        finite = self.base[xp.isfinite(self.base)]
        if finite.size == 0:
            raise ValueError("the height field has no finite cell")
        self.low, self.high = float(finite.min()), float(finite.max())
        rows, cols = self.base.shape
        self.extent = float(max(rows, cols) if extent is None else extent)
        self._east = xp.linspace(0.0, 2.0 * math.pi, cols, dtype=xp.float32)[None, :]
        self._south = xp.linspace(0.0, 2.0 * math.pi, rows, dtype=xp.float32)[:, None]
        self.heights = self.base
        self._animated = None  # the animated heights, allocated at the first frame

    @property
    def shape(self) -> tuple:
        return self.base.shape

    @property
    def relief(self) -> float:
        """The highest less the lowest height, strokes included (1e-6 at least)."""
        return max(self.high - self.low, 1e-6)

    @property
    def scale(self) -> float:
        """The height the brush and waves are measured in: the relief, or on a flat
        (or nearly flat) field a share of its longer side, so that they still show."""
        return max(self.relief, FLAT_SCALE * self.extent)

    def update(self, seconds: float | None) -> None:
        """Heights at animation time `seconds` (None: the base, still), written into
        one array kept for the purpose (on the GPU by one kernel, no temporaries)."""
        if seconds is None:
            self.heights = self.base
            return
        if self._animated is None:
            self._animated = self.xp.empty_like(self.base)
        shifts = [np.float32(speed * seconds) for _, _, speed, _ in WAVES]
        amplitude = np.float32(WAVE_HEIGHT * self.scale)
        if self.xp is np:
            waves = np.zeros_like(self.base)
            for (east, south, _, share), shift in zip(WAVES, shifts):
                phase = east * self._east + south * self._south
                phase -= shift
                np.sin(phase, out=phase)
                phase *= share
                waves += phase
            np.multiply(waves, amplitude, out=self._animated)
            self._animated += self.base
        else:  # one kernel, not a dozen (each a launch and a pass over the field)
            _wave_kernel()(self.base, self._east, self._south, *shifts, amplitude,
                           self._animated)  # fmt: skip
        self.heights = self._animated

    def brush(self, row: float, col: float, radius: float, amount: float) -> None:
        """Raise the base by `amount` (height units; negative lowers) at (row, col),
        tapering as a Gaussian of sigma radius/2, cut at `radius` cells. A stroke with
        a non-finite value is ignored (a NaN amount made cells NaN for good)."""
        if not all(math.isfinite(v) for v in (row, col, radius, amount)):
            return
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
        patch = self.base[r0:r1, c0:c1]
        patch += (amount * bump).astype(xp.float32)
        finite = patch[xp.isfinite(patch)]
        if finite.size:  # the span the field has reached (a lowered peak keeps its high)
            self.low = min(self.low, float(finite.min()))
            self.high = max(self.high, float(finite.max()))
        if self.heights is not self.base:  # the still field shows the stroke at once
            self.heights = self.base


_WAVE_KERNEL = None


def _wave_kernel():
    """The heights of `Terrain.update` as one CuPy kernel: the base plus WAVES, in
    the same float32 operations as the numpy path."""
    global _WAVE_KERNEL
    if _WAVE_KERNEL is None:
        import cupy

        shifts = [f"float32 shift{i}" for i in range(len(WAVES))]
        terms = "".join(
            f"w += {share!r}f * sinf({east!r}f * e + {south!r}f * s - shift{i});\n"
            for i, (east, south, _, share) in enumerate(WAVES)
        )
        _WAVE_KERNEL = cupy.ElementwiseKernel(
            "float32 base, float32 e, float32 s, " + ", ".join(shifts) + ", float32 amplitude",
            "float32 heights",
            "float w = 0.0f;\n" + terms + "heights = base + amplitude * w;",
            "hfao_viewer_waves",
        )
    return _WAVE_KERNEL
