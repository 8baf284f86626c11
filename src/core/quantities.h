// Per-texel lighting quantities, accumulated one direction at a time from the
// horizon slope m = tan(g) (g the horizon elevation angle; m = -inf: nothing blocks).
//
// Definitions (D directions phi, weights w summing to 1, here 1/D):
//   sky-view factor        1 - sum w sin(max(g, 0))                  (Zaksek et al. 2011)
//   ambient occlusion      sum w [(n_h.u)(pi/2 - a - sin(2a)/2) + n_z cos^2 a],
//                          a = max(g, tangent-plane elevation), n from central differences
//   openness               sum w (pi/2 - g)                           (Yokoyama et al. 2002)
//   bent normal            normalised sum w of the cosine-weighted visible direction
//   sun visibility         sum over sun-disk strips of the visible chord fraction
#pragma once

#include <math.h>
#include <stdint.h>

#include "hd.h"
#include "lanes.h"

HFAO_CORE_BEGIN

constexpr float kHalfPi = 1.57079632679489662f;

// One direction of a sweep as the accumulator sees it.
struct DirectionTerms {
    float east = 0.f, north = 0.f;  // world unit vector u of the azimuth
    float weight = 0.f;             // this direction's share of the azimuth integral
    float sun_low = 0.f;            // sun-disk chord in this azimuth: lowest elevation (rad)
    float sun_high = 0.f;           // highest elevation (rad); equal to sun_low for a point sun
    float sun_drop_low = 0.f;       // 1 - sin of each: the chord's solid angle runs with
    float sun_drop_high = 0.f;      //   sin e, and near the zenith 1 - sin keeps its digits
    float sun_weight = 0.f;         // share of the disk area in this azimuth strip
};

// Per-texel planes in the layout of the sweep frame (so that a group of lanes finds
// its texels side by side). A null pointer means "not requested". Sums start at zero.
struct QuantityBuffers {
    float* horizon = nullptr;   // this direction's plane of g (rad)
    float* sky_view = nullptr;  // sum of w sin(max(g, 0))
    float* occlusion = nullptr;
    float* openness = nullptr;
    float* bent_east = nullptr;  // bent-normal sums, one plane per component
    float* bent_north = nullptr;
    float* bent_up = nullptr;
    float* sun = nullptr;

    HFAO_HD bool needs_normal() const { return occlusion != nullptr || bent_east != nullptr; }
    // The planes a direction with no share of the sky (a sun strip) adds to.
    HFAO_HD QuantityBuffers without_sky() const {
        QuantityBuffers q;
        q.horizon = horizon;
        q.sun = sun;
        return q;
    }
    HFAO_HD bool needs_angle() const {
        return horizon != nullptr || openness != nullptr || sun != nullptr;
    }
};

// atan in float32 to within 2e-7 rad: an odd minimax polynomial on [0, 1] (fitted
// for hfao), with atan(x) = pi/2 - atan(1/x) beyond. atan(-inf) = -pi/2.
template <class L>
HFAO_HD typename L::F fast_atan(typename L::F m) {
    using F = typename L::F;
    const F x = L::abs(m);
    const typename L::M big = x > L::splat(1.0f);
    const F t = L::select(big, L::splat(1.0f) / x, x);
    const F u = t * t;
    F p = L::splat(-0.00405455008149147f);
    p = p * u + L::splat(0.021862903609871864f);
    p = p * u - L::splat(0.055912263691425323f);
    p = p * u + L::splat(0.09642193466424942f);
    p = p * u - L::splat(0.1390862911939621f);
    p = p * u + L::splat(0.19946566224098206f);
    p = p * u - L::splat(0.33329859375953674f);
    p = p * u + L::splat(0.9999993443489075f);
    const F r = p * t;
    return L::copysign(L::select(big, L::splat(kHalfPi) - r, r), m);
}

// Height change per texel at `mid` along one grid axis, from its neighbours lo and hi
// (present where has_lo / has_hi): central, one-sided at the border and beside NaN
// cells, zero where neither neighbour exists.
template <class L>
HFAO_HD typename L::F height_difference(typename L::F lo, typename L::M has_lo, typename L::F mid,
                                        typename L::F hi, typename L::M has_hi) {
    has_lo = L::mask_and(has_lo, L::is_valid(lo));
    has_hi = L::mask_and(has_hi, L::is_valid(hi));
    const typename L::F one_sided =
        L::select(has_hi, hi - mid, L::select(has_lo, mid - lo, L::splat(0.0f)));
    return L::select(L::mask_and(has_lo, has_hi), (hi - lo) * L::splat(0.5f), one_sided);
}

// n_z of the unit surface normal at texel (row, col), from height_difference along
// the rows and the columns (cells dx by dy). Direction-independent: the sweep's sums
// leave it out (accumulate) and the texel's outputs take it once (assemble_texel).
HFAO_HD float normal_up(const float* z, Index rows, Index cols, double dx, double dy, Index row,
                        Index col) {
    using S = ScalarLanes;
    const float* c = z + row * cols + col;
    const bool w = col > 0, e = col < cols - 1, n = row > 0, s = row < rows - 1;
    const float along_row = height_difference<S>(w ? c[-1] : 0.f, w, c[0], e ? c[1] : 0.f, e);
    const float along_col = height_difference<S>(n ? c[-cols] : 0.f, n, c[0], s ? c[cols] : 0.f, s);
    const float gx = along_row * static_cast<float>(1.0 / dx);
    const float gy = along_col * static_cast<float>(1.0 / dy);
    return 1.0f / sqrtf(1.0f + gx * gx + gy * gy);
}

// Visible fraction of direction d's sun-disk chord above the horizon of slope m
// (g = atan m, read only for a point sun).
template <class L>
HFAO_HD typename L::F sun_visible(const DirectionTerms& d, typename L::F m, typename L::F g) {
    using F = typename L::F;
    const F zero = L::splat(0.0f), one = L::splat(1.0f);
    if (!(d.sun_high > d.sun_low)) return L::select(L::splat(d.sun_low) > g, one, zero);
    // Of the chord's solid angle (cos e de), the part above the horizon, in
    // 1 - sin e (which falls as e rises).
    const F lo = L::splat(d.sun_drop_low), hi = L::splat(d.sun_drop_high);
    const F root = L::sqrt(one + L::min(m * m, L::splat(1e30f)));
    // 1 - sin g: for m > 0 as 1 / (root (root + m)), without cancellation.
    F drop = L::select(m > zero, one / (root * (root + m)), one - m / root);
    drop =
        L::select(m > L::splat(1e15f), zero, L::select(m < L::splat(-1e15f), L::splat(2.0f), drop));
    const F visible = (L::min(drop, lo) - hi) / (lo - hi);
    return L::min(L::max(visible, zero), one);
}

// Adds one direction's contribution at the texels texel + l * step (lanes `valid`),
// m = tan(g) the horizon slope (kNoHorizon: nothing blocks). `tangent` is the slope
// of the tangent plane along u (height units per map unit), read only where
// q.needs_normal(). The normal-weighted sums (AO, bent normal) are those of the
// normal (-grad, 1), i.e. divided by n_z: assemble_texel multiplies n_z back in.
template <class L>
HFAO_HD void accumulate(const QuantityBuffers& q, const DirectionTerms& d, Index texel, Index step,
                        typename L::M valid, typename L::F m, typename L::F tangent) {
    using F = typename L::F;
    const F zero = L::splat(0.0f), one = L::splat(1.0f), w = L::splat(d.weight);
    auto add = [&](float* plane, F v) { L::add(plane + texel, step, valid, v); };
    F g = zero;
    if (q.needs_angle()) g = fast_atan<L>(m);  // -pi/2 for m = -inf
    if (q.horizon) L::store(q.horizon + texel, step, valid, g);
    if (q.sky_view) {
        const F mp = L::max(m, zero);
        add(q.sky_view, w * (mp / L::sqrt(one + mp * mp)));
    }
    if (q.openness) add(q.openness, w * (L::splat(kHalfPi) - g));
    if (q.needs_normal()) {
        const F ma = L::max(m, tangent);
        const F inv = one / (one + ma * ma);  // cos^2 a
        const F nhu = -tangent;               // n_h . u / n_z
        if (q.occlusion) {
            const F a = fast_atan<L>(ma);
            add(q.occlusion, w * (nhu * (L::splat(kHalfPi) - a - ma * inv) + inv));
        }
        if (q.bent_east) {
            const F ca = L::sqrt(inv), sa = ma * ca;
            const F c3 = ca * ca * ca;
            const F third = L::splat(1.0f / 3.0f);
            // 1 - sin a, for a > 0 as cos^2 a / (1 + sin a): without cancellation near
            // the zenith, where 2/3 - sin a + sin^3 a / 3 and 1 - sin^3 a lost every
            // digit and a deep pit's bent normal came out lying on its side.
            const F drop = L::select(ma > zero, inv / (one + sa), one - sa);
            // integral over e in [a, pi/2] of omega (n.omega) cos e de:
            // 2/3 - s + s^3/3 = (1 - s)^2 (2 + s) / 3 and 1 - s^3 = (1 - s)(1 + s + s^2)
            const F horiz = nhu * (drop * drop * (L::splat(2.0f) + sa) * third) + c3 * third;
            const F up = nhu * c3 * third + drop * (one + sa + sa * sa) * third;
            add(q.bent_east, w * L::splat(d.east) * horiz);
            add(q.bent_north, w * L::splat(d.north) * horiz);
            add(q.bent_up, w * up);
        }
    }
    if (q.sun) add(q.sun, L::splat(d.sun_weight) * sun_visible<L>(d, m, g));
}

HFAO_CORE_END
