// Entry points between the CPU backend's translation units.
#pragma once

#include <stdint.h>

#include "../core/quantities.h"
#include "../core/sweep_frame.h"
#include "sweep_bands.h"

namespace hfao {

// The widest lanes this processor runs, up to `limit` (0 scalar, 1 AVX2, 2 AVX-512).
int cpu_lanes(int limit);

// sweep_direction_band and band_count for <Avx512Lanes> and <Avx2Lanes>, each
// compiled in its own translation unit with that instruction set enabled
// (compute_cpu_avx512.cpp, _avx2.cpp); stubs, never called, where the compiler lacks it.
void sweep_direction_band_avx512(const float* z, const SweepFrame& f, const DirectionTerms& terms,
                                 const QuantityBuffers& q, const NearField& near, Index window,
                                 int64_t first_gap, int64_t band, const BandStorage& storage);
int64_t band_count_avx512(int64_t n_gaps);
void sweep_direction_band_avx2(const float* z, const SweepFrame& f, const DirectionTerms& terms,
                               const QuantityBuffers& q, const NearField& near, Index window,
                               int64_t first_gap, int64_t band, const BandStorage& storage);
int64_t band_count_avx2(int64_t n_gaps);

}  // namespace hfao
