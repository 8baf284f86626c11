// The oracle: brute-force ray marching over the bilinear surface, in float64.
// Deliberately simple and independent of the sweep (shares none of its code), so
// that tests can hold the sweep against it.
#include <omp.h>

#include <cmath>
#include <limits>

#include "hfao/hfao.h"

namespace hfao {
namespace {

// Height of the bilinear surface at fractional (row, col); false outside the grid or
// where a corner with non-zero weight is NaN.
bool bilinear(const float* z, int64_t rows, int64_t cols, double r, double c, double* out) {
    const double eps = 1e-9;  // rounding at the last row/column is still inside
    if (r < -eps || c < -eps || r > rows - 1 + eps || c > cols - 1 + eps) return false;
    r = std::fmin(std::fmax(r, 0.0), static_cast<double>(rows - 1));
    c = std::fmin(std::fmax(c, 0.0), static_cast<double>(cols - 1));
    int64_t r0 = static_cast<int64_t>(std::floor(r)), c0 = static_cast<int64_t>(std::floor(c));
    if (r0 == rows - 1) --r0;
    if (c0 == cols - 1) --c0;
    const double wr = r - r0, wc = c - c0;
    double sum = 0.0;
    const double weights[4] = {(1 - wr) * (1 - wc), (1 - wr) * wc, wr * (1 - wc), wr * wc};
    const int64_t idx[4] = {r0 * cols + c0, r0 * cols + c0 + 1, (r0 + 1) * cols + c0,
                            (r0 + 1) * cols + c0 + 1};
    for (int i = 0; i < 4; ++i) {
        if (weights[i] == 0.0) continue;
        const double v = z[idx[i]];
        if (std::isnan(v)) return false;
        sum += weights[i] * v;
    }
    *out = sum;
    return true;
}

// An offset from a texel centre within rounding of a whole number of texels lies on
// that grid line: the texels beyond it then have weight 0, so a NaN among them does
// not invalidate the sample (a 45-degree ray reaches a texel centre 1e-16 off, as
// sin and cos of pi/4 differ by an ulp). Relative, so that the sample just off the
// centre stays off it.
double on_line(double offset) {
    const double whole = std::round(offset);
    return whole != 0.0 && std::fabs(offset - whole) < 1e-9 * std::fabs(whole) ? whole : offset;
}

}  // namespace

void horizon_reference(const HeightField& field, const double* azimuths, int n_directions,
                       int substeps, int threads, double max_distance, double min_distance,
                       double earth_radius, double* horizon) {
    const int64_t rows = field.rows, cols = field.cols, plane = rows * cols;
    const double nan = std::numeric_limits<double>::quiet_NaN();
    for (int d = 0; d < n_directions; ++d) {
        double east = std::sin(azimuths[d]), north = std::cos(azimuths[d]);
        if (std::fabs(east) < 1e-12) east = 0.0;
        if (std::fabs(north) < 1e-12) north = 0.0;
        const double dcol = east / field.dx, drow = -north / field.dy;  // texels per map unit
        const double step = 1.0 / (substeps * std::fmax(std::fabs(dcol), std::fabs(drow)));
        // A sample exactly at the radius counts (within rounding of a texel step).
        const double reach = max_distance + 1e-9 * step * substeps;
        double* out = horizon + d * plane;
#pragma omp parallel for schedule(dynamic, 16) \
    num_threads(threads > 0 ? threads : omp_get_max_threads())
        for (int64_t t = 0; t < plane; ++t) {
            const int64_t row = t / cols, col = t % cols;
            const double z0 = field.z[t];
            if (std::isnan(z0)) {
                out[t] = nan;
                continue;
            }
            double best = -std::numeric_limits<double>::infinity();
            // Where the ray leaves the grid (the outer texel centres' lines).
            double exit = std::numeric_limits<double>::infinity();
            if (drow != 0.0)
                exit = std::fmin(exit, (drow > 0 ? rows - 1 - row : row) / std::fabs(drow));
            if (dcol != 0.0)
                exit = std::fmin(exit, (dcol > 0 ? cols - 1 - col : col) / std::fabs(dcol));
            // The first sample sits just off the centre: there the slope tends to the
            // surface's own derivative in this direction, often the steepest of all.
            // The last one sits at the radius itself, or where the ray leaves the grid.
            double previous = 0.0;
            for (int64_t i = 0; exit > 0.0; ++i) {
                double dist = i == 0 ? std::fmin(1e-6 * step, max_distance) : i * step;
                if (dist > reach) {
                    if ((i - 1) * step >= max_distance - 1e-9 * step * substeps) break;
                    dist = max_distance;  // after the last whole step
                }
                const bool leaves = dist > exit;
                if (leaves) {
                    if (previous >= exit) break;
                    dist = exit;  // the last point on the grid
                }
                previous = dist;
                if (dist < min_distance - 1e-9 * step * substeps) {
                    if (leaves) break;
                    continue;
                }
                double v;
                const double r = row + on_line(drow * dist), c = col + on_line(dcol * dist);
                if (r < -1e-9 || c < -1e-9 || r > rows - 1 + 1e-9 || c > cols - 1 + 1e-9) break;
                // On a sphere the sample lies dist^2 / 2R below the tangent plane.
                if (bilinear(field.z, rows, cols, r, c, &v))
                    best = std::fmax(best, (v - dist * dist / (2.0 * earth_radius) - z0) / dist);
                if (leaves) break;
            }
            out[t] = std::atan(best);  // -pi/2 when nothing blocks
        }
    }
}

}  // namespace hfao
