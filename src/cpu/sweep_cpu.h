// Entry points between the CPU backend's translation units.
#pragma once

#include <stdint.h>

#include "../core/quantities.h"
#include "../core/sweep_frame.h"
#include "sweep_bands.h"

namespace hfao {

// True when this processor runs the AVX-512 lanes (checked once per call).
bool cpu_has_wide_lanes();

// sweep_direction<Avx512Lanes>, compiled in its own translation unit with AVX-512
// enabled (compute_cpu_avx512.cpp); a stub that is never called where that is absent.
void sweep_direction_wide(const float* z, const SweepFrame& f, const DirectionTerms& terms,
                          const QuantityBuffers& q, const NearField& near, int64_t first_gap,
                          int64_t n_gaps, const BandStorage& storage);

}  // namespace hfao
