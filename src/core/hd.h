// Host/device portability macro: every core header compiles for the CPU and for CUDA.
#pragma once

#if defined(__CUDACC__)
#define HFAO_HD __host__ __device__ __forceinline__
#else
#define HFAO_HD inline
#endif

#include <math.h>

namespace hfao {
// Slope of "no occluder": the horizon angle is then -pi/2.
constexpr float kNoHorizon = -INFINITY;
}  // namespace hfao
