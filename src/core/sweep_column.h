// One column step of a group of lines: finish the texels between them. Shared by
// the CPU bands (groups of SIMD lanes) and the CUDA warps (one line per thread);
// they differ only in how a lane reads its neighbour's value (`from_lane_below`).
#pragma once

#include <stdint.h>

#include "hd.h"
#include "hull_stack.h"
#include "quantities.h"
#include "sweep_frame.h"
#include "sweep_line.h"

HFAO_CORE_BEGIN

// Which lines' tangents a texel's far field takes: the nearer line's, from its
// query height (query_height), or both lines' blended by the texel's offset. A
// shadow's edge is a step in the horizon across the lines, and the nearer line
// alone flips whole texels along it: the sun's strips take both. A strip adds to
// the sun's sum alone (its share of the sky is 0), so that path has no sky sums.
enum class FarField { kNearerLine, kBothLines };

HFAO_HD FarField far_field_for(const DirectionTerms& terms) {
    const bool sun_strip = terms.sun_weight > 0.0f && terms.weight == 0.0f;
    return sun_strip ? FarField::kBothLines : FarField::kNearerLine;
}

// Lanes l of the group sweep lines k0 + l, whose hulls now hold every sample beyond
// the near field of column `ap`. Lane l finishes the texel of gap k0+l-1 (between
// its line and the one below) where `owner` holds: its horizon slope from the
// nearer of the two lines or both (kFar), the exact near field, and the
// accumulated quantities; on a flat field or a sphere's (kSurface).
// `from_lane_below(v)` returns, in lane l, lane l-1's value of v (every lane must
// call it: on a GPU it is a warp shuffle).
template <class L, FarField kFar, Surface kSurface, class Hull, class FromLaneBelow>
HFAO_HD void finish_column(const float* z, const SweepFrame& f, const DirectionTerms& terms,
                           const QuantityBuffers& q, const NearField& near, Index ap,
                           const ColumnStep& ct, Index k0, typename L::M owner, const Hull& hull,
                           float per_step_to_slope, FromLaneBelow&& from_lane_below) {
    using F = typename L::F;
    using M = typename L::M;
    // Outside the output window nothing is finished (the same for every lane).
    if (ap < f.out_a_lo || ap > f.out_a_hi) return;
    const float pa = static_cast<float>(ap);
    const Index b = k0 - 1 + ct.ceil_sa;  // lane 0's texel
    M texels = L::mask_and(owner, minor_range<L>(b, f.out_b_lo, f.out_b_hi));
    const F zt = L::load(z + f.offset(ap, b), f.stride_minor, texels, 0.0f);
    texels = L::mask_and(texels, L::is_valid(zt));
    // On a sphere the hulls hold heights less their fall (SweepFrame::drop).
    auto lowered = [&](F zq) {
        if constexpr (on_sphere(kSurface)) zq = zq - L::splat(f.drop(ap));
        return zq;
    };
    // In this column every texel lies `above` texels above its lower line. Line k0+l
    // is the upper line of lane l's texel and the lower line of the texel above it,
    // whose tangent moves up a lane.
    auto lower_far = [&]() {
        M next = minor_range<L>(b + 1, f.out_b_lo, f.out_b_hi);
        const F zn = L::load(z + f.offset(ap, b + 1), f.stride_minor, next, 0.0f);
        next = L::mask_and(next, L::is_valid(zn));
        const F zq = query_height<L>(z, f, ap, b + 1, zn, next, -ct.above);
        return from_lane_below(hull.horizon_slope(pa, lowered(zq), next));
    };
    auto upper_far = [&]() {
        const F zq = query_height<L>(z, f, ap, b, zt, texels, 1.0f - ct.above);
        return hull.horizon_slope(pa, lowered(zq), texels);
    };
    F far;
    if constexpr (kFar == FarField::kBothLines) {
        // The ray runs between the two lines; where the terrain between them is
        // planar across, its heights ahead are theirs blended by its offset, and the
        // blend of their horizons bounds that blend's from above. Where a line sees
        // nothing ahead (off the grid), the nearer one alone.
        const F lo = lower_far(), hi = upper_far();
        const F none = L::splat(kNoHorizon);
        const F blend = L::splat(1.0f - ct.above) * lo + L::splat(ct.above) * hi;
        far = L::select(L::mask_and(lo > none, hi > none), blend, ct.above < 0.5f ? lo : hi);
    } else if (ct.above < 0.5f) {
        far = lower_far();
    } else {
        far = upper_far();
    }
    if (!L::any(texels)) return;
    if constexpr (on_sphere(kSurface))
        far = far + L::splat(f.tilt(ap));  // the sphere's (SweepFrame::drop); none stays none
    const F m = texel_slope<L, kSurface>(z, f, near, ap, b, zt, texels, far);
    const F slope = m * L::splat(per_step_to_slope);
    if constexpr (kFar == FarField::kBothLines) {  // a sun strip: no sky sums, no normal
        accumulate<L>(q.without_sky(), terms, f.offset(ap, b), f.stride_minor, texels, slope,
                      L::splat(0.0f));
    } else {
        const F tangent =
            q.needs_normal() ? tangent_slope<L>(z, f, ap, b, zt, texels) : L::splat(0.0f);
        accumulate<L>(q, terms, f.offset(ap, b), f.stride_minor, texels, slope, tangent);
    }
}

HFAO_CORE_END
