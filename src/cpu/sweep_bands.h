// The CPU schedule of the sweep: bands of adjacent lines advance in lockstep, column
// by column from the far end, in groups of L::kWidth lanes. Each band finishes the
// texels of the gaps between its own lines, so every texel is finished by exactly
// one thread (no atomics; the result does not depend on the thread count).
#pragma once

#include <stdint.h>

#include <algorithm>
#include <vector>

#include "../core/hull_stack.h"
#include "../core/hull_window.h"
#include "../core/sweep_column.h"
#include "../core/sweep_frame.h"

namespace hfao {

// Lines per band: a band reads a longer run of each row per column step (which the
// hardware prefetcher follows) and wastes less (neighbouring bands share one line);
// narrower ones balance better. 256 AVX-512 lines measured 1.6x faster than 32 and
// no slower than 512 (benchmarks/NOTES.md).
template <class L>
constexpr int64_t lines_per_band() {
    return L::kWidth == 1 ? 65 : std::min<int64_t>(16 * L::kWidth, 256);
}

// Per-thread hull storage for one band: room for every sample of every line.
struct BandStorage {
    float* pos = nullptr;
    float* height = nullptr;
    int64_t capacity = 0;                      // slots per line: the longest line + 1, or 4 windows
    static constexpr int64_t kMaxLines = 256;  // the widest band (static_assert below)
};

// Slots a line's hull needs: every sample of the line, or four windows' worth
// (WindowedHull: near, far, the samples and the log).
inline int64_t hull_slots(int64_t n_major, Index window) {
    return window == kUnlimited ? n_major + 1 : 4 * window;
}

// One part of a lane group's hull: `slots` slots of its `width` lanes at pos and
// height (slot j of lane l at j * width + l).
template <class Store>
auto place_store(Store* st, float* pos, float* height, int64_t, int64_t)
    -> decltype(st->pos, void()) {
    st->pos = pos;
    st->height = height;
}
// (pos, height) pairs (lanes_avx512.h): the low lanes' pairs where the positions
// would go, the high lanes' where the heights would (the same room).
template <class Store>
auto place_store(Store* st, float* pos, float* height, int64_t, int64_t)
    -> decltype(st->low_lanes, void()) {
    st->low_lanes = pos;
    st->high_lanes = height;
}
// Paired lanes (lanes_pair.h): each half in a region of its own, one after the other.
template <class Store>
auto place_store(Store* st, float* pos, float* height, int64_t slots, int64_t width)
    -> decltype(st->lo, void()) {
    const int64_t half = slots * (width / 2);
    place_store(&st->lo, pos, height, slots, width / 2);
    place_store(&st->hi, pos + half, height + half, slots, width / 2);
}

// Lane group g's hull in the band's storage.
template <class L>
void place_hull(HullStack<L>* h, const BandStorage& s, int64_t g, Index /*window*/) {
    const int64_t at = g * s.capacity * L::kWidth;
    place_store(&h->store, s.pos + at, s.height + at, s.capacity, L::kWidth);
    h->clear();
}
template <class L>
void place_hull(WindowedHull<L>* h, const BandStorage& s, int64_t g, Index window) {
    typename L::HullStore* parts[4] = {&h->near.store, &h->far.store, &h->samples, &h->popped};
    for (int i = 0; i < 4; ++i) {
        const int64_t at = (g * s.capacity + i * window) * L::kWidth;
        place_store(parts[i], s.pos + at, s.height + at, window, L::kWidth);
    }
    h->length = window;
    h->clear();
}

// Sweeps lines line_begin .. line_begin + lines_per_band - 1 of frame `f` and
// finishes the texels of the gaps between them. Line k is the lower line of gap k
// and the upper line of gap k-1; lane l of group g is line line_begin + g*W + l.
// Hull is HullStack<L> (every sample ahead) or WindowedHull<L> (`window` columns);
// kFar says which lines' tangents the texels take (sweep_column.h), kSurface
// whether the field is flat or a sphere's (sweep_frame.h).
template <class L, class Hull, FarField kFar, Surface kSurface>
void sweep_band(const float* z, const SweepFrame& f, const DirectionTerms& terms,
                const QuantityBuffers& q, const NearField& near_field, Index window,
                int64_t line_begin, const BandStorage& storage) {
    using F = typename L::F;
    using M = typename L::M;
    constexpr int W = L::kWidth;
    constexpr int64_t kGroups = lines_per_band<L>() / W;
    static_assert(lines_per_band<L>() <= BandStorage::kMaxLines, "band storage too small");
    Hull hulls[kGroups];
    int64_t first = f.n_major, last = -1;  // the columns any line of the band visits
    for (int64_t g = 0; g < kGroups; ++g) place_hull<L>(&hulls[g], storage, g, window);
    for (int64_t i = 0; i < lines_per_band<L>(); ++i) {
        int64_t lo, hi;
        line_columns(f, line_begin + i, &lo, &hi);
        if (lo < first) first = lo;
        if (hi > last) last = hi;
    }
    if (first > last) return;
    // Only the output window's texels are finished (SweepOptions::outputs_within):
    // the sweep stops at its near edge, and a band with no texel in it is skipped.
    const int64_t nearest = std::max<int64_t>(first, f.out_a_lo);
    const int64_t farthest = std::min<int64_t>(last, f.out_a_hi);
    if (nearest > farthest) return;
    const int64_t lowest = line_begin - 1 + column_step(f, nearest).ceil_sa;
    const int64_t highest = line_begin + lines_per_band<L>() - 2 + column_step(f, farthest).ceil_sa;
    if (highest < f.out_b_lo || lowest > f.out_b_hi) return;
    const float per_step_to_slope = static_cast<float>(1.0 / f.step_length);
    const int64_t start = near_field.far_start;  // columns from a texel to its far field
    // A line has samples only in columns where it also has gap texels (<= last), so
    // the sweep starts where the last visited column's far field begins.
    for (int64_t a = last + start; a >= nearest + start; --a) {
        if (a <= f.n_major - 1) {
            const ColumnStep cs = column_step(f, a);
            for (int64_t g = 0; g < kGroups; ++g)
                push_samples<L, kSurface>(z, f, line_begin + g * W, a, cs, hulls[g]);
        }
        const int64_t ap = a - start;  // the column whose far field is now complete
        if (ap > last) continue;
        const ColumnStep ct = column_step(f, ap);
        float carried = kNoHorizon;  // the previous group's last line: its tangent
        auto from_lane_below = [&](F own) {
            const F shifted = L::shift_in(own, carried);
            carried = L::last(own);
            return shifted;
        };
        for (int64_t g = 0; g < kGroups; ++g) {
            // The band's first line has no gap of its own below it.
            const M owner = g == 0 ? L::lane_range(1, W - 1) : L::lane_range(0, W - 1);
            finish_column<L, kFar, kSurface>(z, f, terms, q, near_field, ap, ct, line_begin + g * W,
                                             owner, hulls[g], per_step_to_slope, from_lane_below);
        }
    }
}

// The bands that cover a direction's n_gaps gaps (neighbouring bands share a line).
template <class L>
int64_t band_count(int64_t n_gaps) {
    const int64_t step = lines_per_band<L>() - 1;
    return (n_gaps + step - 1) / step;
}

template <class L, FarField kFar, Surface kSurface>
void sweep_band_on(const float* z, const SweepFrame& f, const DirectionTerms& terms,
                   const QuantityBuffers& q, const NearField& near, Index window,
                   int64_t line_begin, const BandStorage& storage) {
    if (window == kUnlimited)
        sweep_band<L, HullStack<L>, kFar, kSurface>(z, f, terms, q, near, window, line_begin,
                                                    storage);
    else
        sweep_band<L, WindowedHull<L>, kFar, kSurface>(z, f, terms, q, near, window, line_begin,
                                                       storage);
}

template <class L, FarField kFar>
void sweep_band_with(const float* z, const SweepFrame& f, const DirectionTerms& terms,
                     const QuantityBuffers& q, const NearField& near, Index window,
                     int64_t line_begin, const BandStorage& storage) {
    if (f.curvature != 0.0f)
        sweep_band_on<L, kFar, Surface::kSphere>(z, f, terms, q, near, window, line_begin, storage);
    else
        sweep_band_on<L, kFar, Surface::kFlat>(z, f, terms, q, near, window, line_begin, storage);
}

// Band `band` of one direction, whose gaps start at first_gap. compute_cpu.cpp
// shares the bands of a wave of directions out over the threads.
template <class L>
void sweep_direction_band(const float* z, const SweepFrame& f, const DirectionTerms& terms,
                          const QuantityBuffers& q, const NearField& near, Index window,
                          int64_t first_gap, int64_t band, const BandStorage& storage) {
    const int64_t begin = first_gap + band * (lines_per_band<L>() - 1);
    if (far_field_for(terms) == FarField::kBothLines)
        sweep_band_with<L, FarField::kBothLines>(z, f, terms, q, near, window, begin, storage);
    else
        sweep_band_with<L, FarField::kNearerLine>(z, f, terms, q, near, window, begin, storage);
}

}  // namespace hfao
