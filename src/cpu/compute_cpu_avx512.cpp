// The CPU sweep with 16 lanes per AVX-512 register. This file alone is compiled
// with AVX-512 enabled (CMakeLists.txt); compute_cpu.cpp calls it only on
// processors that have it.
#include "sweep_cpu.h"

#if HFAO_HAVE_AVX512
#include "lanes_avx512.h"
#include "lanes_pair.h"
#endif

namespace hfao {

#if HFAO_HAVE_AVX512
// Two registers of 16 lines each per group: two independent chains (lanes_pair.h).
using Avx512Pair = PairLanes<Avx512Lanes>;
#endif

void sweep_direction_band_avx512(const float* z, const SweepFrame& f, const DirectionTerms& terms,
                                 const QuantityBuffers& q, const NearField& near, Index window,
                                 int64_t first_gap, int64_t band, const BandStorage& storage) {
#if HFAO_HAVE_AVX512
    sweep_direction_band<Avx512Pair>(z, f, terms, q, near, window, first_gap, band, storage);
#else
    (void)z, (void)f, (void)terms, (void)q, (void)near, (void)window, (void)first_gap, (void)band,
        (void)storage;
#endif
}

int64_t band_count_avx512(int64_t n_gaps) {
#if HFAO_HAVE_AVX512
    return band_count<Avx512Pair>(n_gaps);
#else
    return n_gaps;
#endif
}

}  // namespace hfao
