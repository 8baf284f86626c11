// CUDA lanes: one line per thread, as ScalarLanes, but sums are added atomically
// (directions run concurrently) and a warp's hulls are interleaved, so that threads
// reading the same depth of their stacks share a memory transaction.
#pragma once

#include "../core/lanes.h"

namespace hfao {

struct CudaLanes : ScalarLanes {
    static constexpr int kWarp = 32;
    static __device__ __forceinline__ void add(float* base, int64_t, M m, F v) {
        if (m) atomicAdd(base, v);
    }
    // Each thread's hull pointers start at its lane; slot j sits a warp further on.
    static __host__ __device__ __forceinline__ I slot(I j) { return j * kWarp; }
};

}  // namespace hfao
