// Host/device portability macro: every core header compiles for the CPU and for CUDA.
#pragma once

#if defined(__CUDACC__)
#define HFAO_HD __host__ __device__ __forceinline__
#else
#define HFAO_HD inline
#endif

#include <math.h>

// Texel indices and element offsets in the core are `Index`: 64-bit by default;
// a translation unit that defines HFAO_INDEX_BITS=32 (the CUDA kernels, for fields
// under 2^31 cells) gets 32-bit arithmetic. The core's names live in an inline
// namespace per width, so both can be linked into one module.
#ifndef HFAO_INDEX_BITS
#define HFAO_INDEX_BITS 64
#endif
#if HFAO_INDEX_BITS == 32
#define HFAO_CORE_BEGIN \
    namespace hfao {    \
    inline namespace index32 {
#else
#define HFAO_CORE_BEGIN \
    namespace hfao {    \
    inline namespace index64 {
#endif
#define HFAO_CORE_END \
    }                 \
    }

#include <stdint.h>

HFAO_CORE_BEGIN
#if HFAO_INDEX_BITS == 32
using Index = int32_t;
#else
using Index = int64_t;
#endif
HFAO_CORE_END

namespace hfao {
// Slope of "no occluder": the horizon angle is then -pi/2.
constexpr float kNoHorizon = -INFINITY;
}  // namespace hfao
