"""Input checks shared by every public function: one place, one wording."""

from __future__ import annotations

import math
import numbers
import os
import sys
import warnings

import numpy as np


def height_field(z, z_scale: float, cell_size: tuple | None = None):
    """Return a new C-contiguous float32 copy of `z` times `z_scale`, or raise.

    numpy in, numpy out; a CuPy array is checked and copied on its device. With
    `cell_size` (dx, dy), slopes beyond float32 are refused too (`steepness`).
    """
    if type(z).__module__.split(".")[0] == "cupy":
        import cupy as xp
    else:
        xp = np
    arr = xp.asarray(z)
    if isinstance(z, np.ma.MaskedArray) and arr.dtype.kind in "iuf":
        arr = nodata_filled(z)
    if arr.dtype.kind not in "iuf":
        raise TypeError(f"height field must be a real numeric array, got dtype {arr.dtype}")
    if arr.ndim != 2:
        raise ValueError(f"height field must be 2-D (rows, cols), got shape {arr.shape}")
    if arr.size == 0:
        raise ValueError(f"height field is empty (shape {arr.shape})")
    if arr.shape[0] < 2 or arr.shape[1] < 2:
        raise ValueError(f"height field must be at least 2x2 texels, got shape {arr.shape}")
    # One float32 copy, scaled in place: no float64 temporaries of a large field.
    with np.errstate(over="ignore", invalid="ignore"):
        out = xp.array(arr, dtype=xp.float32, order="C", copy=True)
        if z_scale != 1.0:
            out *= xp.float32(z_scale)
    # One reduction for every check below, read back at once (on a GPU: one wait,
    # not four): an infinity is the lowest or the highest, all NaN leaves NaN.
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN: reported below
        low, high = xp.stack((xp.nanmin(out), xp.nanmax(out))).tolist()
    if math.isinf(low) or math.isinf(high):
        if arr.dtype.kind == "f" and bool(xp.isinf(arr).any()):
            raise ValueError("height field contains infinite values (use NaN for nodata)")
        if z_scale != 1.0:
            raise ValueError(f"height field values times z_scale {z_scale:g} overflow float32")
        raise ValueError("height field values overflow float32 (undeclared nodata value?)")
    if math.isnan(low):
        raise ValueError("height field has no valid cells (all NaN)")
    plausible(low, high, z_scale)
    if cell_size is not None:
        steepness(high - low, *cell_size)
    return out


def nodata_filled(z):
    """A masked array as float32 with NaN in its masked cells (nodata: rasterio's
    read(masked=True) gives such arrays); anything else as it is."""
    if isinstance(z, np.ma.MaskedArray):
        return np.ma.masked_array(z, dtype=np.float32).filled(np.nan)
    return z


def caller_stacklevel() -> int:
    """The stacklevel, for a warning issued by the function that calls this, of the
    first frame outside hfao's library modules: the user's line, however many of
    hfao's wrappers (the per-quantity functions, DataArrays) lie between. The CLI
    and the viewer (hfao.viewer) count as callers."""
    package = os.path.dirname(__file__)
    frame, level = sys._getframe(1), 1
    while frame is not None:
        path = frame.f_code.co_filename
        if os.path.dirname(path) != package or os.path.basename(path) == "cli.py":
            break
        frame, level = frame.f_back, level + 1
    return level


def plausible(low: float, high: float, z_scale: float = 1.0) -> None:
    """Raise if the lowest and highest heights (times `z_scale`) reach beyond 1e30: an
    undeclared nodata fill (-3.4e38), not terrain."""
    if max(-low, high) > 1e30:
        if z_scale != 1.0 and max(-low, high) / z_scale <= 1e30:  # large only once scaled
            raise ValueError(
                f"height field values times z_scale {z_scale:g} are implausibly large, > 1e30"
            )
        raise ValueError("height field values are implausibly large, > 1e30 (undeclared nodata?)")


#: The steepest slope (rise over run) a field may hold: a float32 horizon resolves
#: no finer angle next to the vertical (pi/2 - atan(1e12) = 1e-12 rad), and squares
#: of steeper slopes in the sums would overflow float32.
MAX_SLOPE = 1e12


def steepness(relief: float, dx: float, dy: float) -> None:
    """Raise if `relief` (a field's highest less its lowest height, map units) over
    its smallest cell could make slopes steeper than MAX_SLOPE: a z_scale or cell
    size off by many orders of magnitude, which float32 would turn into silently
    wrong results."""
    if relief / min(dx, dy) > MAX_SLOPE:
        raise ValueError(
            f"heights span {relief:.3g} map units over cells of {min(dx, dy):.3g}: slopes up to "
            f"{relief / min(dx, dy):.3g} are beyond float32 (at most {MAX_SLOPE:.0e}); "
            "check z_scale and cell_size"
        )


def positive_number(
    value, name: str, unlimited: bool = False, inf_means: str = "no limit"
) -> float:
    """A positive finite float; with `unlimited`, inf too (meaning `inf_means`, as
    the message says)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a number, got {value!r}")
    value = float(value)
    if unlimited and value == np.inf:
        return value
    if not np.isfinite(value) or value <= 0:
        what = f"positive (inf or None: {inf_means})" if unlimited else "positive and finite"
        raise ValueError(f"{name} must be {what}, got {value!r}")
    return value


def finite_number(value, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a number, got {value!r}")
    value = float(value)
    if not np.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return value


#: The largest cell size: the core works in float32, where the reciprocal of a cell
#: of 1e45 underflows to 0 and the edges' outputs came out NaN; 1e30 leaves room.
MAX_CELL_SIZE = 1e30


def _one_cell_size(value, name: str) -> float:
    size = positive_number(value, name)
    if size > MAX_CELL_SIZE:
        raise ValueError(f"{name} must be at most {MAX_CELL_SIZE:.0e} map units (float32 "
                         f"arithmetic), got {size!r}")  # fmt: skip
    return size


def cell_size(value) -> tuple[float, float]:
    """(dx, dy) in map units from a number or a pair."""
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value[()]  # a 0-d array is a number, not a pair
    if isinstance(value, (tuple, list, np.ndarray)):
        if len(value) != 2:
            raise ValueError(f"cell_size must be a number or a pair (dx, dy), got {value!r}")
        return _one_cell_size(value[0], "cell_size dx"), _one_cell_size(value[1], "cell_size dy")
    size = _one_cell_size(value, "cell_size")
    return size, size


#: float32's largest and smallest normal magnitudes.
_FLOAT32 = np.finfo(np.float32)


def z_scale(value) -> float:
    """A positive z_scale that float32 holds as a normal number: heights are scaled in
    float32, where 1e40 is inf (every cell NaN) and 1e-50 is 0 (a flat field)."""
    value = positive_number(value, "z_scale")
    if not (float(_FLOAT32.tiny) <= value <= float(_FLOAT32.max)):
        raise ValueError(
            f"z_scale must lie within float32's normal range ({float(_FLOAT32.tiny):.3g} .. "
            f"{float(_FLOAT32.max):.3g}), got {value!r}"
        )
    return value


def value_range(value) -> tuple[float, float]:
    """(low, high) that 8/16-bit formats map onto their lowest and highest codes: two
    finite numbers, low < high (equal ends divided by zero, NaN wrote zeros)."""
    if isinstance(value, np.ndarray) and value.ndim == 1:
        value = tuple(value)
    ends = value if isinstance(value, (tuple, list)) and len(value) == 2 else ()
    if not ends or any(isinstance(v, bool) or not isinstance(v, numbers.Real) for v in ends):
        raise ValueError(f"value_range must be two numbers (low, high), got {value!r}")
    low, high = float(ends[0]), float(ends[1])
    if not (math.isfinite(low) and math.isfinite(high) and low < high):
        raise ValueError(f"value_range must be finite with low < high, got {value!r}")
    return low, high


def count(value, name: str, minimum: int = 1, maximum: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise TypeError(f"{name} must be an integer, got {value!r}")
    if value < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {value}")
    if maximum is not None and value > maximum:
        raise ValueError(f"{name} must be <= {maximum}, got {value}")
    return int(value)


def angle(value, name: str, low: float, high: float) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a number (radians), got {value!r}")
    value = float(value)
    if not (low <= value <= high):
        raise ValueError(f"{name} must lie in [{low:.6g}, {high:.6g}] radians, got {value!r}")
    return value


def outputs(out, names: tuple, shapes: dict, xp) -> dict:
    """`compute`'s ``out=``: a dict of some of `names` to float32 C-contiguous arrays
    of the shape `shapes` gives each, of module `xp`; {} for None."""
    if out is None:
        return {}
    if not isinstance(out, dict):
        raise TypeError(f"out must be a dict of quantity names to arrays, got {type(out).__name__}")
    checked = {}
    for key, array in out.items():
        name = key.replace("-", "_") if isinstance(key, str) else key  # as in quantities
        if name not in names:
            raise ValueError(f"out[{name!r}]: not a quantity of this call ({', '.join(names)})")
        want = shapes[name]
        module = type(array).__module__.split(".")[0]
        if module != xp.__name__:
            raise TypeError(f"out[{name!r}]: a {module} array for a {xp.__name__} field; "
                            "no silent copies")  # fmt: skip
        if array.dtype != xp.float32 or tuple(array.shape) != want:
            raise ValueError(
                f"out[{name!r}]: needs float32 {want}, got {array.dtype} {tuple(array.shape)}"
            )
        if not array.flags.c_contiguous:
            raise ValueError(f"out[{name!r}]: must be C-contiguous")
        if not getattr(array.flags, "writeable", True):
            raise ValueError(f"out[{name!r}]: is read-only")
        for other, taken in checked.items():
            if xp.may_share_memory(array, taken):
                raise ValueError(f"out[{name!r}] and out[{other!r}]: share memory; "
                                 "each quantity needs an array of its own")  # fmt: skip
        checked[name] = array
    return checked
