"""CUDA–OpenGL interop: OpenGL pixel buffers that CuPy arrays are copied into on the
device, so the CUDA backend's results reach the textures without touching host
memory. The mapping itself is hfao's C++ (`_core.gl_*`, src/cuda/gl_interop.cu)."""

from __future__ import annotations

from contextlib import contextmanager

from .. import _core


class DeviceBuffer:
    """A moderngl buffer registered with CUDA; `mapped` gives it as a CuPy array."""

    def __init__(self, buffer):
        self.buffer = buffer
        self.handle = _core.gl_register_buffer(buffer.glo)

    @contextmanager
    def mapped(self, shape: tuple):
        """The buffer as a float32 CuPy array of `shape` on the current stream; unmapped
        (and so handed back to OpenGL, after the stream's work) on leaving."""
        import cupy

        stream = cupy.cuda.get_current_stream().ptr
        ptr, size = _core.gl_map_buffer(self.handle, stream)
        try:
            memory = cupy.cuda.UnownedMemory(ptr, size, self)
            yield cupy.ndarray(shape, cupy.float32, cupy.cuda.MemoryPointer(memory, 0))
        finally:
            _core.gl_unmap_buffer(self.handle, stream)

    def release(self) -> None:
        if self.handle:
            _core.gl_unregister_buffer(self.handle)
            self.handle = 0
