"""hfao: exact, fast horizon-based lighting of height fields.

Sky-view factor, ambient occlusion, openness, bent normals, horizon angles and sun
shadows from one convex-hull line sweep per azimuth, on the CPU (OpenMP) and on
CUDA GPUs.
"""

from ._backends import cuda_available
from ._xarray import open_dataarray as open  # noqa: F401  (hfao.open; not in __all__: a builtin)
from ._xarray import save
from .api import (
    DEFAULT_NEAR_FIELD,
    QUANTITIES,
    ambient_occlusion,
    bent_normals,
    compute,
    horizon_angles,
    openness,
    sky_view_factor,
    sun_shadow,
)

__version__ = "0.1.0"

__all__ = [
    "DEFAULT_NEAR_FIELD",
    "QUANTITIES",
    "ambient_occlusion",
    "bent_normals",
    "compute",
    "cuda_available",
    "horizon_angles",
    "save",
    "openness",
    "sky_view_factor",
    "sun_shadow",
]
