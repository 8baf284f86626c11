// The CPU sweep with 8 lanes per AVX2 register, for processors without AVX-512.
// This file alone is compiled with AVX2 enabled (CMakeLists.txt); compute_cpu.cpp
// calls it only on processors that have it.
#include "sweep_cpu.h"

#if HFAO_HAVE_AVX2
#include "lanes_avx2.h"
#endif

namespace hfao {

void sweep_direction_avx2(const float* z, const SweepFrame& f, const DirectionTerms& terms,
                          const QuantityBuffers& q, const NearField& near, Index window,
                          int64_t first_gap, int64_t n_gaps, const BandStorage& storage) {
#if HFAO_HAVE_AVX2
    sweep_direction<Avx2Lanes>(z, f, terms, q, near, window, first_gap, n_gaps, storage);
#else
    (void)z, (void)f, (void)terms, (void)q, (void)near, (void)window, (void)first_gap, (void)n_gaps,
        (void)storage;
#endif
}

}  // namespace hfao
