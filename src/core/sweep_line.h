// The one sweep, per group of adjacent lines: samples along the lines, the exact
// near field of each texel, and the query of the nearer line's hull. Every backend
// calls these; backends differ only in how lines are scheduled, where the hulls
// live and how per-texel results are combined and accumulated.
//
// Lane l of a group works on line k0 + l (lanes.h): in a given column its sample,
// and the texel of its gap, sit at minor positions that grow by one per lane.
#pragma once

#include <math.h>
#include <stdint.h>

#include "hd.h"
#include "hull_stack.h"
#include "quantities.h"
#include "sweep_frame.h"

HFAO_CORE_BEGIN

// Column a of the sweep, shared by every line: s*a split into floor and fraction
// for the samples, and ceil(s*a) for the gap texels (gap k holds texel k + ceil(s*a),
// `above` minor texels above line k).
struct ColumnStep {
    Index floor_sa = 0;
    float frac_sa = 0.0f;
    Index ceil_sa = 0;
    float above = 0.0f;
};

// Positions within this of a texel centre are on it: rounding in s must not push a
// ray through texel centres off them (and a sample on the grid's edge off the grid).
constexpr double kOnTexel = 1e-9;

HFAO_HD ColumnStep column_step(const SweepFrame& f, Index a) {
    // Computed as the larger grid would (sweep_frame.h, anchor), then shifted by
    // whole lines: the same fractions, bit for bit.
    double sa = f.slope * static_cast<double>(a + f.anchor);
    const double nearest = floor(sa + 0.5);
    if (fabs(sa - nearest) < kOnTexel) sa = nearest;
    ColumnStep c;
    const double fl = floor(sa), cl = ceil(sa);
    c.floor_sa = static_cast<Index>(fl) - f.anchor_lines;
    c.frac_sa = static_cast<float>(sa - fl);
    c.ceil_sa = static_cast<Index>(cl) - f.anchor_lines;
    c.above = static_cast<float>(cl - sa);
    return c;
}

// Columns [*first, *last] in which line k is the lower line of a gap texel (gap k)
// or the upper one (gap k-1): where 0 <= k - 1 + ceil(s*a) and k + ceil(s*a) <= n_minor.
// Rounded outwards; callers check each texel anyway. Empty when *first > *last.
// Every sample of the line on the grid lies in these columns too.
HFAO_HD void line_columns(const SweepFrame& f, Index k, Index* first, Index* last) {
    const double s = f.slope;
    const Index n = f.n_major;
    if (s == 0.0) {
        const bool hit = k >= 0 && k <= f.n_minor;
        *first = hit ? 0 : n;
        *last = hit ? n - 1 : -1;
        return;
    }
    const double phase = f.phase();
    const double lo = floor((static_cast<double>(-k - 1) - phase) / s) - 1.0;
    const double hi = floor((static_cast<double>(f.n_minor - k) - phase) / s) + 1.0;
    *first = lo <= 0.0 ? 0 : (lo >= static_cast<double>(n) ? n : static_cast<Index>(lo));
    *last = hi >= static_cast<double>(n - 1) ? n - 1 : (hi < 0.0 ? -1 : static_cast<Index>(hi));
}

// Lanes whose minor position b0 + l lies in [lo, hi].
template <class L>
HFAO_HD typename L::M minor_range(Index b0, Index lo, Index hi) {
    return L::lane_range(lo - b0, hi - b0);
}

// Bilinear-surface heights at the minor positions b0 + l + frac of column a (linear
// between the two texels of the column that straddle them). Lanes off the grid or on
// NaN texels are invalid: such samples block nothing.
template <class L>
HFAO_HD typename L::F column_heights(const float* z, const SweepFrame& f, Index a, Index b0,
                                     float frac, typename L::M* valid) {
    const typename L::M inside = minor_range<L>(b0, 0, f.n_minor - 1 - (frac != 0.0f ? 1 : 0));
    const float* p = z + f.offset(a, b0);
    const typename L::F z0 = L::load(p, f.stride_minor, inside, 0.0f);
    if (frac == 0.0f) {
        *valid = L::mask_and(inside, L::is_valid(z0));
        return z0;
    }
    const typename L::F z1 = L::load(p + f.stride_minor, f.stride_minor, inside, 0.0f);
    const typename L::F v = z0 + L::splat(frac) * (z1 - z0);
    *valid = L::mask_and(inside, L::is_valid(v));
    return v;
}

// The samples of lines k0 + l in column a, pushed onto their hulls (less their
// fall on a sphere: SweepFrame::drop).
template <class L, Surface kSurface, class Hull>
HFAO_HD void push_samples(const float* z, const SweepFrame& f, Index k0, Index a,
                          const ColumnStep& c, Hull& hull) {
    typename L::M valid;
    typename L::F v = column_heights<L>(z, f, a, k0 + c.floor_sa, c.frac_sa, &valid);
    if constexpr (on_sphere(kSurface)) v = v - L::splat(f.drop(a));
    hull.push(static_cast<float>(a), v, valid);
}

// The exact near field of a direction: where the ray from any texel centre
// crosses a column or a minor grid line within `steps` major steps. The same for
// every texel of the direction, so it is planned once (make_near_field).
constexpr int kMaxNearField = 32;  // near_field steps at most

// Where a sample lies: its two texels and the weight of the second, as the loop
// over a texel's samples reads them, in one 16-byte record on the GPU. A sample on
// a texel reads it twice (weight 0, `second` 0): the same bits, and no branch.
struct alignas(16) NearRead {
    Index first = 0;            // element offset of the first texel from the centre
    Index second = 0;           // element offset of the second texel from the first
    float weight = 0.0f;        // weight of the second texel
    float inv_distance = 0.0f;  // 1 / major steps from the texel centre to the sample
};

// A planned sample: where it lies, how far it reaches from the texel (the
// bounds, folded into two integers that the loop's bounds are taken from), and how
// much the Earth's curvature lowers its rise.
struct NearSample {
    NearRead read;
    int32_t last_major = 0;  // columns from the texel to the farthest texel read
    int32_t top_minor = 0;   // minor texels from the texel to the highest texel read
    float bend = 0.0f;       // curvature * distance: the fall over the distance
};

// The stretch of the ray from the crossing before the radius to the radius, where
// the radius ends inside the near field: on the bilinear surface of its cell
// (texels (major, minor) .. (major+1, minor+1) from the centre) the height along
// the ray is a parabola z(t), so the steepest rise (z(t) - z0) / t over the stretch
// is at its end or where it turns (t* = sqrt(A / C) for z - z0 = A + B t + C t^2,
// A, C < 0). It counts up to the rise of the crossing after it: a longer radius
// sees the same stretch and more, or that crossing, so horizons stay nested as the
// radius grows (to float rounding).
struct RadiusEnd {
    bool present = false;
    NearSample after;                       // the crossing after the radius
    int32_t last_major = 0, top_minor = 0;  // as NearSample's, for the cell
    float from = 0.0f, to = 0.0f;           // the stretch, in major steps from the centre
    float major = 0.0f, minor = 0.0f;       // the cell's corner, in steps from the centre
    Index first = 0;                        // element offset of texel (major, minor)
    Index across = 0, along = 0;            // element steps to minor+1 and to major+1
};

struct NearField {
    int steps = 0;          // major steps covered (from the minimum distance on)
    int far_start = 1;      // major steps ahead where the far field begins
    bool at_centre = true;  // the limit just off the centre counts (no minimum distance)
    int count = 0;
    NearSample samples[2 * kMaxNearField];
    RadiusEnd end;
};

// Plans the near field of frame f: in order of distance, each minor-line crossing
// (on the row between two columns) and each column crossing (between two texels of
// the column) from `min_distance` to `max_distance` (map units) from the centre;
// crossings within kOnTexel of a texel centre are on it. Under a minimum distance
// the near field covers `steps` major steps from it: the annulus's inner edge is
// as exact as the centre's surroundings are without one. Where the radius ends
// inside the near field, the stretch from the last crossing to it closes the plan
// (RadiusEnd).
HFAO_HD NearField make_near_field(const SweepFrame& f, int steps, double max_distance = INFINITY,
                                  double min_distance = 0.0) {
    NearField nf;
    nf.steps = steps < 0 ? 0 : (steps > kMaxNearField ? kMaxNearField : steps);
    const double end = max_distance / f.step_length;  // the radius in major steps
    const double reach = end + kOnTexel;
    const double from = min_distance / f.step_length - kOnTexel;
    nf.at_centre = !(min_distance > 0.0);
    // The last column the near field covers; the far field starts after it.
    const double skipped = from > 0.0 ? floor(from) : 0.0;
    if (skipped > static_cast<double>(1 << 30)) {  // nothing in reach: no near field
        nf.steps = 0;
        nf.far_start = 1 << 30;
        return nf;
    }
    const int last = static_cast<int>(skipped) + nf.steps;
    nf.far_start = last + 1;
    if (nf.steps == 0) return nf;
    const double s = f.slope;
    // The crossings in order of distance: column j (t = j), and minor line m after
    // t = m / s, on the row between columns ceil(t) - 1 and ceil(t).
    int j = 1;
    Index m = 1;
    double t_minor = s > 0.0 ? 1.0 / s : INFINITY;
    double t_before = 0.0;               // distance of the sample before
    bool before_planned = nf.at_centre;  // ... and whether the plan reads it (or the centre)
    for (;;) {
        NearSample c;
        double t;
        if (t_minor < j - kOnTexel) {  // a minor line first
            t = t_minor;
            const int column = static_cast<int>(ceil(t - kOnTexel));  // the crossing's far column
            c.read.weight = static_cast<float>(t - (column - 1));
            c.last_major = column - 1 + (c.read.weight != 0.0f ? 1 : 0);
            c.top_minor = static_cast<int32_t>(m);
            c.read.first = (column - 1) * f.stride_major + m * f.stride_minor;
            c.read.second = c.read.weight != 0.0f ? f.stride_major : 0;
            c.read.inv_distance = static_cast<float>(1.0 / t);
            t_minor = static_cast<double>(++m) / s;
        } else {  // column j (a minor line through its texel centre is on it)
            t = j;
            if (t_minor <= j + kOnTexel) t_minor = static_cast<double>(++m) / s;
            double sj = s * j;
            const double on = floor(sj + 0.5);
            if (fabs(sj - on) < kOnTexel) sj = on;
            const Index minor = static_cast<Index>(floor(sj));
            c.read.weight = static_cast<float>(sj - floor(sj));
            c.last_major = j;
            c.top_minor = static_cast<int32_t>(minor) + (c.read.weight != 0.0f ? 1 : 0);
            c.read.first = j * f.stride_major + minor * f.stride_minor;
            c.read.second = c.read.weight != 0.0f ? f.stride_minor : 0;
            c.read.inv_distance = 1.0f / static_cast<float>(j);
            ++j;
        }
        c.bend = static_cast<float>(f.curvature * t);
        if (t > reach) {  // beyond the radius: the point at it, where it falls short
            // Where the crossing after it lies in the near field (before the far
            // field's first column, the point adds nothing that longer radii see).
            if (before_planned && end > t_before + kOnTexel && t <= last + kOnTexel) {
                const double major = floor(end), minor = floor(s * end);
                RadiusEnd& e = nf.end;
                e.present = true;
                e.after = c;
                e.last_major = static_cast<int32_t>(major) + 1;
                e.top_minor = static_cast<int32_t>(minor) + (s > 0.0 ? 1 : 0);
                e.from = static_cast<float>(t_before);
                e.to = static_cast<float>(end);
                e.major = static_cast<float>(major);
                e.minor = static_cast<float>(minor);
                e.first = static_cast<Index>(major) * f.stride_major +
                          static_cast<Index>(minor) * f.stride_minor;
                e.along = f.stride_major;
                e.across = s > 0.0 ? f.stride_minor : 0;  // along an axis: one texel wide
            }
            return nf;
        }
        if (t > last + kOnTexel) return nf;  // the far field takes over
        before_planned = t >= from;
        t_before = t;
        if (!before_planned) continue;
        nf.samples[nf.count++] = c;
    }
}

// The far field's window under a radius: a line's samples far_start .. floor(R /
// step) major steps ahead of the texel (0 columns: no far field at all). kUnlimited
// where there is no radius or the window is longer than any line.
constexpr Index kUnlimited = -1;

HFAO_HD Index far_window(const SweepFrame& f, const NearField& near, double max_distance) {
    const double reach = floor(max_distance / f.step_length + kOnTexel);
    if (!(reach < static_cast<double>(f.n_major + near.far_start - 1))) return kUnlimited;
    const Index columns = static_cast<Index>(reach) - (near.far_start - 1);
    return columns > 0 ? columns : 0;
}

// Steepest rise per major step from the centres of texels (a, b0 + l) at heights zt
// along their own rays over the near field, on the bilinear surface: just off the
// centre (where the slope tends to the derivative of the cell the ray enters, exact
// along that first cell, where the slope is linear), then at every planned crossing.
// This is the part of the horizon that the hulls of the neighbouring lines would
// get wrong. On a sphere, each sample's rise less its fall (NearSample::bend).
template <class L, Surface kSurface>
HFAO_HD typename L::F near_field_slope(const float* z, const SweepFrame& f, Index a, Index b0,
                                       typename L::F zt, typename L::M texels,
                                       const NearField& near) {
    using F = typename L::F;
    using M = typename L::M;
    F best = L::splat(kNoHorizon);
    // The limit just off the centre counts even without a near field: under a radius
    // shorter than a step it is all the ray sees.
    if ((near.steps <= 0 && !near.at_centre) || a + 1 >= f.n_major) return best;
    const double s = f.slope;
    const float* centre = z + f.offset(a, b0);
    if (near.at_centre) {
        const M ok = s == 0.0 ? texels : L::mask_and(texels, minor_range<L>(b0, 0, f.n_minor - 2));
        const F along = L::load(centre + f.stride_major, f.stride_minor, ok, 0.0f) - zt;
        const F across = s == 0.0 ? L::splat(0.0f)
                                  : L::load(centre + f.stride_minor, f.stride_minor, ok, 0.0f) - zt;
        F derivative = along + L::splat(static_cast<float>(s)) * across;
        if (s != 0.0) {
            // The surface is defined on the cell the ray enters only if its far
            // corner is too (it weighs in at once, however little).
            const F corner =
                L::load(centre + f.stride_major + f.stride_minor, f.stride_minor, ok, 0.0f);
            derivative = derivative + L::splat(0.0f) * corner;  // NaN corner -> NaN
        }
        best = L::select(L::mask_and(ok, L::is_valid(derivative)), derivative, best);
    }
    // Samples come in order of distance, and neither last_major nor top_minor ever
    // decreases along them (0 <= s <= 1): those that stay on the grid are a prefix,
    // counted once a column (one test each in the interior). Minor offsets are >= 0
    // and texel lanes lie on the grid, so only the top needs a test: samples before
    // `whole` stay below it in every lane, those after it lane by lane.
    const Index columns_left = f.n_major - a;
    const Index room = f.n_minor - 1 - b0;  // minor texels above lane 0's texel
    const Index at = f.offset(a, b0);       // the centre (Index arithmetic: 32-bit on a GPU)
    // The rise to sample r in the lanes `ok`, and the lanes where it counts.
    auto rise_to = [&](const NearSample& r, M ok, M* counts) {
        const NearRead& d = r.read;
        const Index first = at + d.first;
        const F v0 = L::load(z + first, f.stride_minor, ok, 0.0f);
        const F v1 = L::load(z + (first + d.second), f.stride_minor, ok, 0.0f);
        F rise = (v0 + L::splat(d.weight) * (v1 - v0) - zt) * L::splat(d.inv_distance);
        if constexpr (on_sphere(kSurface)) rise = rise - L::splat(r.bend);
        *counts = L::mask_and(ok, L::is_valid(rise));
        return rise;
    };
    auto below_top = [&](const NearSample& r) {
        return L::mask_and(texels, L::lane_range(0, room - r.top_minor));
    };
    int usable = near.count;
    while (usable > 0 && near.samples[usable - 1].last_major >= columns_left) --usable;
    int whole = usable;
    while (whole > 0 && near.samples[whole - 1].top_minor > room - (L::kWidth - 1)) --whole;
    auto count = [&](const NearSample& r, M ok) {
        M counts;
        const F rise = rise_to(r, ok, &counts);
        best = L::select(counts, L::max(best, rise), best);
    };
    for (int i = 0; i < whole; ++i) count(near.samples[i], texels);
    for (int i = whole; i < usable; ++i) count(near.samples[i], below_top(near.samples[i]));
    const RadiusEnd& e = near.end;
    if (e.present && e.last_major < columns_left && e.after.last_major < columns_left) {
        M counts;
        const F after = rise_to(e.after, below_top(e.after), &counts);
        const M ok = L::mask_and(counts, L::lane_range(0, room - e.top_minor));
        const float* p = centre + e.first;
        // Heights relative to the texel's: no cancellation at short radii.
        const F d00 = L::load(p, f.stride_minor, ok, 0.0f) - zt;
        const F d01 = L::load(p + e.across, f.stride_minor, ok, 0.0f) - zt;
        const F d10 = L::load(p + e.along, f.stride_minor, ok, 0.0f) - zt;
        const F d11 = L::load(p + e.along + e.across, f.stride_minor, ok, 0.0f) - zt;
        // z - z0 = A + B t + C t^2 along the ray (u = t - major, v = s t - minor),
        // less the curvature's fall.
        const F du = d10 - d00, dv = d01 - d00, twist = d00 - d10 - d01 + d11;
        const F M0 = L::splat(e.major), m0 = L::splat(e.minor);
        const F sl = L::splat(static_cast<float>(s));
        const F C = on_sphere(kSurface) ? twist * sl - L::splat(f.curvature) : twist * sl;
        const F B = du + dv * sl - twist * (sl * M0 + m0);
        const F A = d00 - du * M0 - dv * m0 + twist * M0 * m0;
        const F to = L::splat(e.to);
        const F rise_end = A / to + B + C * to;  // (z(to) - z0) / to
        const F zero = L::splat(0.0f);
        const M bends = L::mask_and(A < zero, C < zero);
        const F turn2 = L::select(bends, A / L::select(bends, C, L::splat(-1.0f)), zero);
        const M turns = L::mask_and(
            bends, L::mask_and(turn2 > L::splat(e.from * e.from), turn2 < L::splat(e.to * e.to)));
        const F rise_turn = B + L::splat(2.0f) * C * L::sqrt(turn2);
        const F rise = L::select(turns, L::max(rise_end, rise_turn), rise_end);
        best =
            L::select(L::mask_and(ok, L::is_valid(rise)), L::max(best, L::min(rise, after)), best);
    }
    return best;
}

// The height to query a line's hull with, for texels lying `offset` minor texels
// off that line (signed: + when the line is above): the texel moved onto the line
// along the slope between it and its neighbour on the line's side, limited to the
// magnitude of the slope on the other side. A parallel line then sees what the
// texel's own ray sees wherever the terrain between them is planar: exactly on
// planes; at a symmetric crease through the texel (a valley floor, a ridge crest)
// too, where the central slope would err high; and at a step (the rim of a roof,
// a terrace or a cliff) the texel keeps its own level instead of taking the
// step's, which would raise the horizon of a rim cell over the flat top behind it.
template <class L>
HFAO_HD typename L::F query_height(const float* z, const SweepFrame& f, Index a, Index b0,
                                   typename L::F zt, typename L::M texels, float offset) {
    using F = typename L::F;
    using M = typename L::M;
    if (offset == 0.0f) return zt;
    const Index side = offset > 0.0f ? 1 : -1;
    const float* centre = z + f.offset(a, b0);
    M toward = L::mask_and(texels, minor_range<L>(b0 + side, 0, f.n_minor - 1));
    M away = L::mask_and(texels, minor_range<L>(b0 - side, 0, f.n_minor - 1));
    const F next = L::load(centre + side * f.stride_minor, f.stride_minor, toward, 0.0f);
    const F prev = L::load(centre - side * f.stride_minor, f.stride_minor, away, 0.0f);
    toward = L::mask_and(toward, L::is_valid(next));
    away = L::mask_and(away, L::is_valid(prev));
    const F rise_toward = next - zt, rise_away = zt - prev;
    // Both sides: the line's side, no steeper than the other. Beside the edge or a
    // NaN, the slope on the other side stands in.
    const F limit = L::abs(rise_away);
    const F limited =
        L::select(L::abs(rise_toward) > limit, L::copysign(limit, rise_toward), rise_toward);
    const F rise = L::select(toward, L::select(away, limited, rise_toward),
                             L::select(away, rise_away, L::splat(0.0f)));
    return zt + L::splat(offset * static_cast<float>(side)) * rise;
}

// The slope along the ray of the tangent plane of texels (a, b0 + l) at heights zt
// (height units per map unit), from height_difference along the grid's axes. Taken
// from the heights the sweep reads anyway, not from stored planes: a texel-direction
// would otherwise read more bytes, most of them from memory.
template <class L>
HFAO_HD typename L::F tangent_slope(const float* z, const SweepFrame& f, Index a, Index b0,
                                    typename L::F zt, typename L::M texels) {
    using F = typename L::F;
    using M = typename L::M;
    const float* centre = z + f.offset(a, b0);
    auto difference = [&](Index step, M has_lo, M has_hi) {
        const F lo = L::load(centre - step, f.stride_minor, has_lo, 0.0f);
        const F hi = L::load(centre + step, f.stride_minor, has_hi, 0.0f);
        return height_difference<L>(lo, has_lo, zt, hi, has_hi);
    };
    const M none = L::lane_range(1, 0);
    const F along_a =
        difference(f.stride_major, a > 0 ? texels : none, a + 1 < f.n_major ? texels : none);
    const F along_b =
        difference(f.stride_minor, L::mask_and(texels, minor_range<L>(b0 - 1, 0, f.n_minor - 1)),
                   L::mask_and(texels, minor_range<L>(b0 + 1, 0, f.n_minor - 1)));
    // A ray moves one texel along a and s along b per step_length map units.
    return (along_a + L::splat(static_cast<float>(f.slope)) * along_b) *
           L::splat(static_cast<float>(1.0 / f.step_length));
}

// Horizon slope per major step of texels (a, b0 + l) at heights zt: the larger of
// the exact near field and `far`, the hull tangent of the nearer of the two lines
// between which each texel lies (at most half a texel off its own ray), queried
// from query_height.
template <class L, Surface kSurface>
HFAO_HD typename L::F texel_slope(const float* z, const SweepFrame& f, const NearField& near,
                                  Index a, Index b0, typename L::F zt, typename L::M texels,
                                  typename L::F far) {
    // A ray that has left the grid before the far field starts sees no far field,
    // whatever the neighbouring line (which may run on inside) holds. A ray that
    // reaches the edge's texel centre there is still inside: rounding in s (0.4 +
    // 1e-16 where dy/dx = 2.5) must not push it off, as column_step keeps it on.
    const Index reach = static_cast<Index>(ceil(f.slope * near.far_start - kOnTexel));
    const typename L::M inside = a + near.far_start < f.n_major
                                     ? minor_range<L>(b0, 0, f.n_minor - 1 - reach)
                                     : L::lane_range(1, 0);
    far = L::select(inside, far, L::splat(kNoHorizon));
    return L::max(far, near_field_slope<L, kSurface>(z, f, a, b0, zt, texels, near));
}

HFAO_CORE_END
