"""Live viewer: a height field drawn as a displaced mesh, lit by hfao every frame.

Each frame updates the heights (``animate``: travelling waves; the mouse brush),
computes sky light (AO, SVF or openness) and the sun's soft shadow with hfao, and
draws. On the CUDA backend the results go from CuPy arrays straight into OpenGL
buffers (CUDA–GL interop); on the CPU they are uploaded. Needs the ``viewer``
extra (moderngl; glfw for a window). Entry points: `hfao view` on the command line,
`render_offscreen` and `run_window` here.
"""

from ._controls import MODES, Camera, ViewState, apply_key
from ._session import Viewer, render_offscreen, run_window

__all__ = ["MODES", "Camera", "ViewState", "Viewer", "apply_key", "render_offscreen", "run_window"]
