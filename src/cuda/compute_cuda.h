// The CUDA backend's entry points (compute_cuda.cu), and their stub when hfao is
// built without a CUDA toolkit (compute_cuda_stub.cpp).
#pragma once

#include <stddef.h>

#include "hfao/hfao.h"

namespace hfao {

struct CudaStats {
    int direction_batch = 0;   // directions per launch
    int line_bands = 0;        // launches per direction batch (1 unless memory is short)
    int line_segments = 0;     // pieces each line was cut into (the sky directions')
    size_t scratch_bytes = 0;  // device memory the call allocated besides its inputs/outputs
};

// True when this build has the CUDA backend and a GPU is usable.
bool cuda_device_available();
// GPUs usable (0 without the CUDA backend).
int cuda_device_count();
// Makes `device` current on the calling thread: the next calls on it run there.
void cuda_set_device(int device);
// Free and total memory of `device`, bytes.
void cuda_memory(int device, size_t* free_bytes, size_t* total_bytes);

// The sweep on the GPU. `field.z` and every output pointer are device pointers;
// runs on `stream` (a cudaStream_t; null: the default stream) and returns when done.
// Throws std::runtime_error naming the failing CUDA call.
void compute_cuda(const HeightField& field, const Direction* directions, int n_directions,
                  const SweepOptions& options, const Outputs& outputs, void* stream,
                  CudaStats* stats);

// Same, from and to host memory (copies in, computes, copies out).
void compute_cuda_host(const HeightField& field, const Direction* directions, int n_directions,
                       const SweepOptions& options, const Outputs& outputs, CudaStats* stats);

// CUDA–OpenGL interop (gl_interop.cu): a GL buffer object registered with CUDA and
// mapped to a device pointer while CUDA writes into it. The GL context that owns the
// buffer must be current on the calling thread; handles are cudaGraphicsResource*.
void* gl_register_buffer(unsigned int gl_buffer);
void* gl_map_buffer(void* resource, void* stream, size_t* bytes);  // the device pointer
void gl_unmap_buffer(void* resource, void* stream);
void gl_unregister_buffer(void* resource);

}  // namespace hfao
