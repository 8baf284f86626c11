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

#include <cmath>
#include <cstdint>

#include "hd.h"

namespace hfao {

constexpr float kHalfPi = 1.57079632679489662f;

// One direction of a sweep as the accumulator sees it.
struct DirectionTerms {
    float east = 0.f, north = 0.f;  // world unit vector u of the azimuth
    float weight = 0.f;             // this direction's share of the azimuth integral
    float sun_low = 0.f;            // sun-disk chord in this azimuth: lowest elevation (rad)
    float sun_high = 0.f;           // highest elevation (rad); equal to sun_low for a point sun
    float sun_weight = 0.f;         // share of the disk area in this azimuth strip
    int index = 0;                  // plane of the horizon output
};

// Output planes, each rows*cols floats (bent: rows*cols*3, east/north/up interleaved).
// A null pointer means "not requested". Sums start at zero and are finished by
// finish_texel once every direction has been accumulated.
struct QuantityBuffers {
    float* horizon = nullptr;  // n_directions planes of g (rad)
    float* sky_view = nullptr;
    float* occlusion = nullptr;
    float* openness = nullptr;
    float* bent = nullptr;
    float* sun = nullptr;
    const float* grad_east = nullptr;   // dz/dx (east), per texel, height units per map unit
    const float* grad_north = nullptr;  // dz/dy (north)
    int64_t plane = 0;                  // rows * cols

    HFAO_HD bool needs_normal() const { return occlusion != nullptr || bent != nullptr; }
};

// Surface gradient at (row, col) by central differences, one-sided at the border
// and beside NaN cells, zero where neither neighbour exists. Height units per map unit.
HFAO_HD void surface_gradient(const float* z, int64_t rows, int64_t cols, double dx, double dy,
                              int64_t row, int64_t col, float* g_east, float* g_north) {
    const float* c = z + row * cols + col;
    auto diff = [](float lo, bool has_lo, float mid, float hi, bool has_hi, double h) -> float {
        has_lo = has_lo && lo == lo;
        has_hi = has_hi && hi == hi;
        if (has_lo && has_hi) return static_cast<float>((hi - lo) / (2.0 * h));
        if (has_hi) return static_cast<float>((hi - mid) / h);
        if (has_lo) return static_cast<float>((mid - lo) / h);
        return 0.0f;
    };
    const bool w = col > 0, e = col < cols - 1, n = row > 0, s = row < rows - 1;
    *g_east = diff(w ? c[-1] : 0.f, w, c[0], e ? c[1] : 0.f, e, dx);
    *g_north = diff(s ? c[cols] : 0.f, s, c[0], n ? c[-cols] : 0.f, n, dy);
}

// atan in float32 to within 2e-7 rad: an odd minimax polynomial on [0, 1] (fitted
// for hfao), with atan(x) = pi/2 - atan(1/x) beyond. atan(-inf) = -pi/2.
HFAO_HD float fast_atan(float m) {
    const float x = fabsf(m);
    const bool big = x > 1.0f;
    const float t = big ? 1.0f / x : x;
    const float u = t * t;
    float p = -0.00405455008149147f;
    p = p * u + 0.021862903609871864f;
    p = p * u - 0.055912263691425323f;
    p = p * u + 0.09642193466424942f;
    p = p * u - 0.1390862911939621f;
    p = p * u + 0.19946566224098206f;
    p = p * u - 0.33329859375953674f;
    p = p * u + 0.9999993443489075f;
    const float r = p * t;
    return copysignf(big ? kHalfPi - r : r, m);
}

HFAO_HD void accumulate(const QuantityBuffers& q, const DirectionTerms& d, int64_t texel,
                        float m) {
    const float g = fast_atan(m);  // -pi/2 for m = -inf
    if (q.horizon) q.horizon[d.index * q.plane + texel] = g;
    if (q.sky_view && m > 0.f) q.sky_view[texel] += d.weight * (m / sqrtf(1.f + m * m));
    if (q.openness) q.openness[texel] += d.weight * (kHalfPi - g);
    if (q.needs_normal()) {
        const float gx = q.grad_east[texel], gy = q.grad_north[texel];
        const float tangent = gx * d.east + gy * d.north;  // tangent-plane slope along u
        const float ma = fmaxf(m, tangent);
        const float inv = 1.f / (1.f + ma * ma);  // cos^2 a
        const float nz = 1.f / sqrtf(1.f + gx * gx + gy * gy);
        const float nhu = -tangent * nz;  // n_h . u
        if (q.occlusion) {
            const float a = fast_atan(ma);
            q.occlusion[texel] += d.weight * (nhu * (kHalfPi - a - ma * inv) + nz * inv);
        }
        if (q.bent) {
            const float ca = sqrtf(inv), sa = ma * ca;
            const float c3 = ca * ca * ca, s3 = sa * sa * sa;
            // integral over e in [a, pi/2] of w (n.w) cos e de, w the unit direction
            const float horiz = nhu * (2.f / 3.f - sa + s3 / 3.f) + nz * c3 / 3.f;
            const float up = nhu * c3 / 3.f + nz * (1.f - s3) / 3.f;
            float* b = q.bent + 3 * texel;
            b[0] += d.weight * d.east * horiz;
            b[1] += d.weight * d.north * horiz;
            b[2] += d.weight * up;
        }
    }
    if (q.sun) {
        float visible;
        if (d.sun_high > d.sun_low) {
            visible = (d.sun_high - fmaxf(g, d.sun_low)) / (d.sun_high - d.sun_low);
            visible = fminf(fmaxf(visible, 0.f), 1.f);
        } else {
            visible = d.sun_low > g ? 1.f : 0.f;
        }
        q.sun[texel] += d.sun_weight * visible;
    }
}

// Turns the sums of one texel into the quantities; NaN input texels give NaN.
HFAO_HD void finish_texel(const QuantityBuffers& q, int64_t texel, bool is_nodata,
                          int n_directions) {
    const float nan = NAN;
    if (is_nodata) {
        if (q.horizon)
            for (int d = 0; d < n_directions; ++d) q.horizon[d * q.plane + texel] = nan;
        if (q.sky_view) q.sky_view[texel] = nan;
        if (q.occlusion) q.occlusion[texel] = nan;
        if (q.openness) q.openness[texel] = nan;
        if (q.sun) q.sun[texel] = nan;
        if (q.bent) q.bent[3 * texel] = q.bent[3 * texel + 1] = q.bent[3 * texel + 2] = nan;
        return;
    }
    if (q.sky_view) q.sky_view[texel] = 1.f - q.sky_view[texel];
    if (q.bent) {
        float* b = q.bent + 3 * texel;
        const float len = sqrtf(b[0] * b[0] + b[1] * b[1] + b[2] * b[2]);
        if (len > 0.f) {
            b[0] /= len;
            b[1] /= len;
            b[2] /= len;
        }
    }
}

}  // namespace hfao
