// CPU backend: schedules the sweep's lines over OpenMP threads in bands of adjacent
// lines, so that each texel is finished by exactly one thread (no atomics, and the
// result does not depend on the thread count).
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "../core/hull_stack.h"
#include "../core/quantities.h"
#include "../core/sweep_frame.h"
#include "../core/sweep_line.h"
#include "hfao/hfao.h"

namespace hfao {
namespace {

// Gaps (texel rows between two lines) per band. A band sweeps one line more than it
// has gaps, so wider bands waste less; narrower ones balance better and keep the
// band's hulls in cache.
constexpr int64_t kGapsPerBand = 32;

// Per-thread scratch, allocated once per call, never inside the line loop.
struct Scratch {
    int64_t capacity;                // samples per line, at most
    std::vector<float> pos, height;  // hull storage: `capacity` slots per line of a band
    std::vector<HullStack> hulls;
    explicit Scratch(int64_t n_major)
        : capacity(n_major + 1),
          pos(capacity * (kGapsPerBand + 1)),
          height(capacity * (kGapsPerBand + 1)),
          hulls(kGapsPerBand + 1) {
        for (int64_t i = 0; i <= kGapsPerBand; ++i)
            hulls[i] = HullStack{&pos[i * capacity], &height[i * capacity], 0,
                                 static_cast<int>(capacity)};
    }
};

// One band of gaps [gap_begin, gap_end) of one direction. Its lines gap_begin ..
// gap_end advance in lockstep, column by column from the far end: consecutive lines
// touch neighbouring texels, and the slope the lower line of a gap leaves for the
// upper one is handed over in a register. Line k is the lower line of gap k and the
// upper line of gap k-1.
void sweep_band(const float* z, const SweepFrame& f, const DirectionTerms& terms,
                const QuantityBuffers& q, int near, int64_t gap_begin, int64_t gap_end,
                Scratch& scratch) {
    const int64_t n_lines = gap_end - gap_begin + 1;
    HullStack* hulls = scratch.hulls.data();
    int64_t first = f.n_major, last = -1;  // the columns any line of the band visits
    for (int64_t i = 0; i < n_lines; ++i) {
        hulls[i].clear();
        int64_t lo, hi;
        line_columns(f, gap_begin + i, &lo, &hi);
        if (lo < first) first = lo;
        if (hi > last) last = hi;
    }
    if (first > last) return;
    const float per_step_to_slope = static_cast<float>(1.0 / f.step_length);
    const double s = f.slope;
    for (int64_t a = f.n_major - 1 + near + 1; a >= first + near + 1; --a) {
        if (a <= f.n_major - 1) {
            const double sa = s * static_cast<double>(a);
            const double fl = std::floor(sa);
            const int64_t floor_sa = static_cast<int64_t>(fl);
            const float frac_sa = static_cast<float>(sa - fl);
            for (int64_t i = 0; i < n_lines; ++i)
                push_sample(z, f, gap_begin + i, a, floor_sa, frac_sa, hulls[i]);
        }
        const int64_t ap = a - near - 1;  // the column whose far field is now complete
        if (ap > last) continue;
        const float pa = static_cast<float>(ap);
        float above_k;
        const int64_t c = gap_texel(f, 0, ap, &above_k);  // texel of gap k: b = k + c
        float carried = kNoHorizon;  // lower line's slope for the current gap's texel
        for (int64_t i = 0; i < n_lines; ++i) {
            const int64_t k = gap_begin + i;
            if (i > 0) {  // upper line of gap k-1: finish its texel
                const int64_t b = k - 1 + c;
                if (b >= 0 && b < f.n_minor) {
                    const int64_t texel = f.offset(ap, b);
                    const float zt = z[texel];
                    if (zt == zt) {
                        const float m = texel_slope(z, f, near, ap, b, zt, carried,
                                                    hulls[i].horizon_slope(pa, zt), above_k);
                        accumulate(q, terms, texel, m * per_step_to_slope);
                    }
                }
            }
            carried = kNoHorizon;
            if (i < n_lines - 1) {  // lower line of gap k
                const int64_t b = k + c;
                if (b >= 0 && b < f.n_minor) {
                    const float zt = z[f.offset(ap, b)];
                    if (zt == zt) carried = hulls[i].horizon_slope(pa, zt);
                }
            }
        }
    }
}

}  // namespace

void compute_cpu(const HeightField& field, const Direction* directions, int n_directions,
                 const SweepOptions& options, const Outputs& out) {
    const int64_t rows = field.rows, cols = field.cols, plane = rows * cols;
    const float* z = field.z;
    const int near = std::max(0, options.near_field);
    const int threads = options.threads > 0 ? options.threads : omp_get_max_threads();

    std::vector<float> grad;
    QuantityBuffers q;
    q.horizon = out.horizon;
    q.sky_view = out.sky_view_factor;
    q.occlusion = out.ambient_occlusion;
    q.openness = out.openness;
    q.bent = out.bent_normals;
    q.sun = out.sun_visibility;
    q.plane = plane;
    if (q.needs_normal()) {
        grad.resize(2 * plane);
        q.grad_east = grad.data();
        q.grad_north = grad.data() + plane;
    }

#pragma omp parallel num_threads(threads)
    {
        // Sums start at zero; gradients once per texel.
#pragma omp for schedule(static)
        for (int64_t t = 0; t < plane; ++t) {
            for (float* p : {q.sky_view, q.occlusion, q.openness, q.sun})
                if (p) p[t] = 0.f;
            if (q.bent) q.bent[3 * t] = q.bent[3 * t + 1] = q.bent[3 * t + 2] = 0.f;
            if (q.needs_normal())
                surface_gradient(z, rows, cols, field.dx, field.dy, t / cols, t % cols,
                                 &grad[t], &grad[plane + t]);
        }

        Scratch scratch(std::max(rows, cols));
        for (int d = 0; d < n_directions; ++d) {
            const Direction& dir = directions[d];
            const SweepFrame f = make_sweep_frame(dir.azimuth, rows, cols, field.dx, field.dy);
            DirectionTerms terms;
            terms.east = static_cast<float>(f.east);
            terms.north = static_cast<float>(f.north);
            terms.weight = dir.weight;
            terms.sun_low = dir.sun_low;
            terms.sun_high = dir.sun_high;
            terms.sun_weight = dir.sun_weight;
            terms.index = d;
            // Gap k holds texel b = k + ceil(s*a) in column a; these k cover the grid.
            const int64_t first_gap =
                -static_cast<int64_t>(std::ceil(f.slope * static_cast<double>(f.n_major - 1)));
            const int64_t n_gaps = f.n_minor - first_gap;
            const int64_t n_bands = (n_gaps + kGapsPerBand - 1) / kGapsPerBand;
#pragma omp for schedule(dynamic, 1)
            for (int64_t band = 0; band < n_bands; ++band) {
                const int64_t g0 = first_gap + band * kGapsPerBand;
                const int64_t g1 = std::min(g0 + kGapsPerBand, first_gap + n_gaps);
                sweep_band(z, f, terms, q, near, g0, g1, scratch);
            }
        }

#pragma omp for schedule(static)
        for (int64_t t = 0; t < plane; ++t) finish_texel(q, t, !(z[t] == z[t]), n_directions);
    }
}

}  // namespace hfao
