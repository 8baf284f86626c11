// The one sweep: samples along a line, the exact near field of a texel, and the loop
// that walks one line from far to near keeping the hull of the samples ahead.
// Every backend calls these; they differ only in how lines are scheduled, where the
// hull lives and how per-texel results are combined and accumulated.
#pragma once

#include <cmath>
#include <cstdint>

#include "hd.h"
#include "hull_stack.h"
#include "sweep_frame.h"

namespace hfao {

// Height of the bilinear surface at integer major index `a` and minor position `b`
// (linear between the two texels of column `a` that straddle `b`). Returns false
// outside the grid or where a contributing texel is NaN: such samples block nothing.
HFAO_HD bool sample_at(const float* z, const SweepFrame& f, int64_t a, double b, float* out) {
    if (!(b >= 0.0) || b > static_cast<double>(f.n_minor - 1)) return false;
    const double fb = std::floor(b);
    const int64_t b0 = static_cast<int64_t>(fb);
    const float w = static_cast<float>(b - fb);
    const float* p = z + f.offset(a, b0);
    const float z0 = p[0];
    const float v = (w == 0.0f) ? z0 : z0 + w * (p[f.stride_minor] - z0);
    *out = v;
    return v == v;
}

// Same, along minor row `b` between major indices a0 and a0+1 at fraction w.
HFAO_HD bool sample_row(const float* z, const SweepFrame& f, int64_t a0, int64_t b, float w,
                        float* out) {
    const float* p = z + f.offset(a0, b);
    const float z0 = p[0];
    const float v = (w == 0.0f) ? z0 : z0 + w * (p[f.stride_major] - z0);
    *out = v;
    return v == v;
}

// Steepest rise per major step from the centre of texel (a, b) at height zt along
// its own ray over the first `near` major steps, sampling the bilinear surface
// exactly where the ray crosses a grid line (column lines and minor lines). This is
// the part of the horizon the hulls of the neighbouring lines would get wrong.
HFAO_HD float near_field_slope(const float* z, const SweepFrame& f, int64_t a, int64_t b,
                               float zt, int near) {
    float best = kNoHorizon;
    const double s = f.slope;
    // Just off the centre the slope tends to the derivative of the cell the ray enters;
    // along that first cell it changes linearly, so this and the first column sample
    // bound it exactly.
    if (near > 0 && a + 1 < f.n_major && (s == 0.0 || b + 1 < f.n_minor)) {
        const float* p = z + f.offset(a, b);
        const float along = p[f.stride_major] - zt;
        const float across = s == 0.0 ? 0.0f : p[f.stride_minor] - zt;
        const float derivative = along + static_cast<float>(s) * across;
        if (derivative == derivative) best = derivative;
    }
    int64_t m = 1;  // the next minor line to cross lies at b + m, after m / s major steps
    double t_cross = s > 0.0 ? 1.0 / s : INFINITY;
    for (int j = 1; j <= near; ++j) {
        const int64_t aj = a + j;
        if (aj >= f.n_major) break;
        for (; t_cross < static_cast<double>(j); t_cross = static_cast<double>(++m) / s) {
            if (b + m > f.n_minor - 1) return best;  // the ray has left the grid
            float v;
            if (sample_row(z, f, aj - 1, b + m, static_cast<float>(t_cross - (j - 1)), &v))
                best = fmaxf(best, (v - zt) / static_cast<float>(t_cross));
        }
        if (t_cross == static_cast<double>(j)) t_cross = static_cast<double>(++m) / s;
        const double bj = static_cast<double>(b) + s * j;
        if (bj > static_cast<double>(f.n_minor - 1)) break;
        float v;
        if (sample_at(z, f, aj, bj, &v)) best = fmaxf(best, (v - zt) / static_cast<float>(j));
    }
    return best;
}

// The texel of gap k (between lines k and k+1) in column a, and its distance above
// line k in minor texels (0 when it lies on line k).
HFAO_HD int64_t gap_texel(const SweepFrame& f, int64_t k, int64_t a, float* above_k) {
    const double sa = f.slope * static_cast<double>(a);
    const double c = std::ceil(sa);
    *above_k = static_cast<float>(c - sa);
    return k + static_cast<int64_t>(c);
}

// Far-field horizon of a texel between two lines from each line's tangent slope:
// interpolated by the texel's position. Where one line has no samples, the other
// stands in only when the texel's own ray is still inside the grid.
HFAO_HD float blend_far(float slope_below, float slope_above, float above_k, bool ray_inside) {
    const bool has_below = slope_below != kNoHorizon;
    const bool has_above = slope_above != kNoHorizon;
    if (has_below && has_above) return slope_below + above_k * (slope_above - slope_below);
    if (!ray_inside) return kNoHorizon;
    return has_below ? slope_below : slope_above;
}

// Columns [*first, *last] in which line k is the lower line of a gap texel (gap k)
// or the upper one (gap k-1): where 0 <= k - 1 + ceil(s*a) and k + ceil(s*a) <= n_minor.
// Rounded outwards; callers check each texel anyway. Empty when *first > *last.
HFAO_HD void line_columns(const SweepFrame& f, int64_t k, int64_t* first, int64_t* last) {
    const double s = f.slope;
    const int64_t n = f.n_major;
    if (s == 0.0) {
        const bool hit = k >= 0 && k <= f.n_minor;
        *first = hit ? 0 : n;
        *last = hit ? n - 1 : -1;
        return;
    }
    const double lo = std::floor(static_cast<double>(-k - 1) / s);
    const double hi = std::floor(static_cast<double>(f.n_minor - k) / s) + 1.0;
    *first = lo <= 0.0 ? 0 : (lo >= static_cast<double>(n) ? n : static_cast<int64_t>(lo));
    *last = hi >= static_cast<double>(n - 1) ? n - 1 : (hi < 0.0 ? -1 : static_cast<int64_t>(hi));
}

// Adds the sample of line k in column a to the line's hull, if it lies on the grid
// and on valid data. `floor_sa` and `frac_sa` split s*a, shared by every line.
HFAO_HD void push_sample(const float* z, const SweepFrame& f, int64_t k, int64_t a,
                         int64_t floor_sa, float frac_sa, HullStack& hull) {
    const int64_t b0 = k + floor_sa;
    if (b0 < 0 || b0 > f.n_minor - 1 || (frac_sa != 0.0f && b0 == f.n_minor - 1)) return;
    const float* p = z + f.offset(a, b0);
    const float v = frac_sa == 0.0f ? p[0] : p[0] + frac_sa * (p[f.stride_minor] - p[0]);
    if (v == v) hull.push(static_cast<float>(a), v);
}

// Horizon slope, per major step, of the texel (a, b) at height zt that lies `above_k`
// minor texels above the lower of its two lines: the exact near field, then the
// lines' hull tangents blended by position.
HFAO_HD float texel_slope(const float* z, const SweepFrame& f, int near, int64_t a, int64_t b,
                          float zt, float slope_below, float slope_above, float above_k) {
    const bool ray_inside =
        a + near + 1 < f.n_major &&
        static_cast<double>(b) + f.slope * (near + 1) <= static_cast<double>(f.n_minor - 1);
    const float far = blend_far(slope_below, slope_above, above_k, ray_inside);
    return fmaxf(far, near_field_slope(z, f, a, b, zt, near));
}

}  // namespace hfao
