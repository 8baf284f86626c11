// CUDA–OpenGL interop for the viewer: a GL buffer object mapped into CUDA's address
// space, so results are copied on the device into the buffer OpenGL draws from.
//
// The one GL-specific runtime call is declared here rather than by including
// cuda_gl_interop.h, which needs the GL headers (absent where hfao is built for
// servers); the rest of the graphics API is in cuda_runtime_api.h.
#include <cuda_runtime_api.h>

#include <stdexcept>
#include <vector>

#include "compute_cuda.h"
#include "cuda_check.h"

extern "C" cudaError_t CUDARTAPI cudaGraphicsGLRegisterBuffer(cudaGraphicsResource** resource,
                                                              unsigned int buffer,
                                                              unsigned int flags);

namespace hfao {
namespace {

cudaGraphicsResource* as_resource(void* handle) {
    if (!handle) throw std::invalid_argument("GL buffer is not registered (null handle)");
    return static_cast<cudaGraphicsResource*>(handle);
}

}  // namespace

void* gl_register_buffer(unsigned int gl_buffer) {
    cudaGraphicsResource* resource = nullptr;
    // Write-discard: CUDA overwrites the whole buffer each frame and never reads it.
    check(cudaGraphicsGLRegisterBuffer(&resource, gl_buffer, cudaGraphicsRegisterFlagsWriteDiscard),
          "cudaGraphicsGLRegisterBuffer (is the GL context current, and on this GPU?)");
    return resource;
}

// All of a frame's buffers in one call: each call waits on OpenGL's work.
void gl_map_buffers(void* const* handles, int n, void* stream, void** ptrs, size_t* bytes) {
    std::vector<cudaGraphicsResource*> resources(n);
    for (int i = 0; i < n; ++i) resources[i] = as_resource(handles[i]);
    const auto s = static_cast<cudaStream_t>(stream);
    check(cudaGraphicsMapResources(n, resources.data(), s), "cudaGraphicsMapResources");
    cudaError_t e = cudaSuccess;
    for (int i = 0; i < n && e == cudaSuccess; ++i)
        e = cudaGraphicsResourceGetMappedPointer(&ptrs[i], &bytes[i], resources[i]);
    if (e != cudaSuccess) cudaGraphicsUnmapResources(n, resources.data(), s);
    check(e, "cudaGraphicsResourceGetMappedPointer");
}

void gl_unmap_buffers(void* const* handles, int n, void* stream) {
    std::vector<cudaGraphicsResource*> resources(n);
    for (int i = 0; i < n; ++i) resources[i] = as_resource(handles[i]);
    check(cudaGraphicsUnmapResources(n, resources.data(), static_cast<cudaStream_t>(stream)),
          "cudaGraphicsUnmapResources");
}

void gl_unregister_buffer(void* handle) {
    check(cudaGraphicsUnregisterResource(as_resource(handle)), "cudaGraphicsUnregisterResource");
}

}  // namespace hfao
