// CUDA–OpenGL interop for the viewer: a GL buffer object mapped into CUDA's address
// space, so results are copied on the device into the buffer OpenGL draws from.
//
// The one GL-specific runtime call is declared here rather than by including
// cuda_gl_interop.h, which needs the GL headers (absent where hfao is built for
// servers); the rest of the graphics API is in cuda_runtime_api.h.
#include <cuda_runtime_api.h>

#include <stdexcept>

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

void* gl_map_buffer(void* handle, void* stream, size_t* bytes) {
    cudaGraphicsResource* resource = as_resource(handle);
    const auto s = static_cast<cudaStream_t>(stream);
    check(cudaGraphicsMapResources(1, &resource, s), "cudaGraphicsMapResources");
    void* ptr = nullptr;
    size_t size = 0;
    const cudaError_t e = cudaGraphicsResourceGetMappedPointer(&ptr, &size, resource);
    if (e != cudaSuccess) cudaGraphicsUnmapResources(1, &resource, s);
    check(e, "cudaGraphicsResourceGetMappedPointer");
    *bytes = size;
    return ptr;
}

void gl_unmap_buffer(void* handle, void* stream) {
    cudaGraphicsResource* resource = as_resource(handle);
    check(cudaGraphicsUnmapResources(1, &resource, static_cast<cudaStream_t>(stream)),
          "cudaGraphicsUnmapResources");
}

void gl_unregister_buffer(void* handle) {
    check(cudaGraphicsUnregisterResource(as_resource(handle)), "cudaGraphicsUnregisterResource");
}

}  // namespace hfao
