"""CUDA–OpenGL interop: OpenGL pixel buffers that CuPy arrays are copied into on the
device, so the CUDA backend's results reach the textures without touching host
memory. The mapping itself is hfao's C++ (`_core.gl_*`, src/cuda/gl_interop.cu)."""

from __future__ import annotations

from contextlib import contextmanager

from .. import _core


class DeviceBuffer:
    """A moderngl buffer registered with CUDA (`mapped` gives it to CuPy)."""

    def __init__(self, buffer):
        self.buffer = buffer
        self.handle = _core.gl_register_buffer(buffer.glo)

    def release(self) -> None:
        if self.handle:
            _core.gl_unregister_buffer(self.handle)
            self.handle = 0


@contextmanager
def mapped(buffers: dict, shapes: dict):
    """Each DeviceBuffer of `buffers` as a float32 CuPy array of its shape in `shapes`,
    on the current stream; all mapped in one call and unmapped in one on leaving (and
    so handed back to OpenGL, after the stream's work): each call waits on OpenGL."""
    import cupy

    stream = cupy.cuda.get_current_stream().ptr
    names = list(buffers)
    handles = [buffers[n].handle for n in names]
    pointers = _core.gl_map_buffers(handles, stream)
    try:
        arrays = {}
        for name, (ptr, size) in zip(names, pointers):
            memory = cupy.cuda.UnownedMemory(ptr, size, buffers[name])
            pointer = cupy.cuda.MemoryPointer(memory, 0)
            arrays[name] = cupy.ndarray(shapes[name], cupy.float32, pointer)
        yield arrays
    finally:
        _core.gl_unmap_buffers(handles, stream)
