// Built instead of compute_cuda.cu when no CUDA toolkit is found: the backend is
// absent, and says so.
#include <stdexcept>

#include "compute_cuda.h"

namespace hfao {

bool cuda_device_available() { return false; }
int cuda_device_count() { return 0; }

static void absent() {
    throw std::runtime_error("hfao was built without CUDA (no nvcc found at build time)");
}

void compute_cuda(const HeightField&, const Direction*, int, const SweepOptions&, const Outputs&,
                  void*, CudaStats*) {
    absent();
}

void compute_cuda_host(const HeightField&, const Direction*, int, const SweepOptions&,
                       const Outputs&, CudaStats*) {
    absent();
}

void cuda_set_device(int) { absent(); }
void cuda_memory(int, size_t*, size_t*) { absent(); }

void* gl_register_buffer(unsigned int) {
    absent();
    return nullptr;
}
void* gl_map_buffer(void*, void*, size_t*) {
    absent();
    return nullptr;
}
void gl_unmap_buffer(void*, void*) { absent(); }
void gl_unregister_buffer(void*) { absent(); }

}  // namespace hfao
