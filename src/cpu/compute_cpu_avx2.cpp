// The CPU sweep with 8 lanes per AVX2 register, for processors without AVX-512.
// This file alone is compiled with AVX2 enabled (CMakeLists.txt); compute_cpu.cpp
// calls it only on processors that have it.
#include "sweep_cpu.h"

#if HFAO_HAVE_AVX2
#include "lanes_avx2.h"
#endif

namespace hfao {

void sweep_direction_band_avx2(const float* z, const SweepFrame& f, const DirectionTerms& terms,
                               const QuantityBuffers& q, const NearField& near, Index window,
                               int64_t first_gap, int64_t band, const BandStorage& storage) {
#if HFAO_HAVE_AVX2
    sweep_direction_band<Avx2Lanes>(z, f, terms, q, near, window, first_gap, band, storage);
#else
    (void)z, (void)f, (void)terms, (void)q, (void)near, (void)window, (void)first_gap, (void)band,
        (void)storage;
#endif
}

int64_t band_count_avx2(int64_t n_gaps) {
#if HFAO_HAVE_AVX2
    return band_count<Avx2Lanes>(n_gaps);
#else
    return n_gaps;
#endif
}

}  // namespace hfao
