// The two storage layouts of a sweep (the field as given, and transposed, so that
// every direction finds its minor axis contiguous) and the per-texel step after
// the sweep that every backend shares: sums to outputs.
#pragma once

#include <math.h>
#include <stdint.h>

#include "hd.h"
#include "hfao/hfao.h"
#include "quantities.h"
#include "sweep_frame.h"

HFAO_CORE_BEGIN

// Per-texel sums a sweep accumulates, one plane each (null: not requested).
enum SumPlane { kSkyView, kOcclusion, kOpenness, kBentEast, kBentNorth, kBentUp, kSun, kSumPlanes };

// Which sums the requested outputs need.
HFAO_HD void wanted_sums(const Outputs& out, bool want[kSumPlanes]) {
    want[kSkyView] = out.sky_view_factor != nullptr;
    want[kOcclusion] = out.ambient_occlusion != nullptr;
    want[kOpenness] = out.openness != nullptr;
    want[kBentEast] = want[kBentNorth] = want[kBentUp] = out.bent_normals != nullptr;
    want[kSun] = out.sun_visibility != nullptr;
}

// Fractions are clamped to [0, 1] (rounding in the sums may cross them by an ulp).
HFAO_HD float unit_fraction(float v) { return v < 0.0f ? 0.0f : (v > 1.0f ? 1.0f : v); }

// Writes the outputs of texel (row, col) of a rows x cols field from the sums of both
// layouts (`transposed[s]` null when no direction used the transposed layout). NaN
// input texels give NaN everywhere. Fractions are clamped, except with `bent_sums`,
// where the outputs are one share's sums, added up later (bent normals unnormalised).
HFAO_HD void assemble_texel(const float* z, Index row, Index col, Index rows, Index cols, double dx,
                            double dy, const float* const given[kSumPlanes],
                            const float* const transposed[kSumPlanes], const Outputs& out,
                            int n_directions, bool bent_sums = false) {
    const Index t = row * cols + col, tt = col * rows + row;  // its index in each layout
    auto total = [&](int s) { return given[s][t] + (transposed[s] ? transposed[s][tt] : 0.0f); };
    const bool nodata = !(z[t] == z[t]);
    const float nan = NAN;
    const Index plane = rows * cols;
    if (out.horizon && nodata)
        for (int d = 0; d < n_directions; ++d) out.horizon[d * plane + t] = nan;
    auto fraction = [&](float v) { return nodata ? nan : (bent_sums ? v : unit_fraction(v)); };
    if (out.sky_view_factor) out.sky_view_factor[t] = fraction(1.0f - total(kSkyView));
    // The normal-weighted sums leave out n_z (accumulate).
    const float up = out.ambient_occlusion || out.bent_normals
                         ? normal_up(z, rows, cols, dx, dy, row, col)
                         : 1.0f;
    if (out.ambient_occlusion) out.ambient_occlusion[t] = fraction(up * total(kOcclusion));
    if (out.openness) out.openness[t] = nodata ? nan : total(kOpenness);
    if (out.sun_visibility) out.sun_visibility[t] = fraction(total(kSun));
    if (out.bent_normals) {
        const float b[3] = {up * total(kBentEast), up * total(kBentNorth), up * total(kBentUp)};
        const float len = sqrtf(b[0] * b[0] + b[1] * b[1] + b[2] * b[2]);
        for (int c = 0; c < 3; ++c)
            out.bent_normals[3 * t + c] =
                nodata ? nan : (len > 0.0f && !bent_sums ? b[c] / len : b[c]);
    }
}

// The sum planes of one layout as the accumulator sees them.
HFAO_HD QuantityBuffers sum_buffers(float* const sums[kSumPlanes]) {
    QuantityBuffers q;
    q.sky_view = sums[kSkyView];
    q.occlusion = sums[kOcclusion];
    q.openness = sums[kOpenness];
    q.bent_east = sums[kBentEast];
    q.bent_north = sums[kBentNorth];
    q.bent_up = sums[kBentUp];
    q.sun = sums[kSun];
    return q;
}

// The accumulator's view of one direction.
HFAO_HD DirectionTerms direction_terms(const SweepFrame& f, const Direction& dir) {
    DirectionTerms t;
    t.east = static_cast<float>(f.east);
    t.north = static_cast<float>(f.north);
    t.weight = dir.weight;
    t.sun_low = dir.sun_low;
    t.sun_high = dir.sun_high;
    // 1 - sin e = 2 sin^2(pi/4 - e/2): exact near the zenith too.
    auto drop = [](double e) {
        const double h = sin(0.78539816339744831 - 0.5 * e);
        return static_cast<float>(2.0 * h * h);
    };
    t.sun_drop_low = drop(dir.sun_low);
    t.sun_drop_high = drop(dir.sun_high);
    // A chord too narrow for float32 to tell its ends apart is a point.
    if (!(t.sun_drop_low > t.sun_drop_high)) t.sun_high = t.sun_low;
    t.sun_weight = dir.sun_weight;
    return t;
}

// Frame f of a field placed as the options say (SweepOptions::placement) on the
// sphere they give (SweepOptions::earth_radius), its outputs restricted to their
// window (SweepOptions::outputs_within).
inline void place(SweepFrame* f, const SweepOptions& options, int64_t rows, int64_t cols) {
    const SweepOptions::Placement& p = options.placement;
    place_frame(f, static_cast<Index>(p.row), static_cast<Index>(p.col),
                static_cast<Index>(p.rows > 0 ? p.rows : rows),
                static_cast<Index>(p.cols > 0 ? p.cols : cols));
    bend_frame(f, options.earth_radius);
    const SweepOptions::Window& w = options.outputs_within;
    if (w.rows > 0 && w.cols > 0)
        restrict_outputs(f, static_cast<Index>(w.row), static_cast<Index>(w.col),
                         static_cast<Index>(w.rows), static_cast<Index>(w.cols));
}

// Gap k holds texel k + ceil(s*a) of column a: gaps first_gap(f) .. n_minor-1 cover the grid.
HFAO_HD Index first_gap(const SweepFrame& f) {
    return -static_cast<Index>(ceil(f.slope * static_cast<double>(f.n_major - 1) + f.phase()));
}

HFAO_CORE_END
