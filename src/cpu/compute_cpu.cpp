// CPU backend: lays the field out so that every direction finds its minor axis
// contiguous (the field as given, or transposed), runs the band schedule over
// OpenMP threads with the widest lanes the processor has, and assembles the sums
// of both layouts into the outputs.
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <vector>

#if defined(__linux__)
#include <sys/mman.h>
#endif

#include "../core/quantities.h"
#include "../core/sweep_frame.h"
#include "hfao/hfao.h"
#include "sweep_bands.h"
#include "sweep_cpu.h"

namespace hfao {
namespace {

// A plane of floats on huge pages where the system offers them: every column step
// of a sweep lands on a new row of each plane, a page apart, and with 4 KiB pages
// the address translations (not the data) become the bottleneck.
class Plane {
  public:
    Plane() = default;
    explicit Plane(int64_t n) : size_(n) {
        constexpr size_t kHuge = size_t(2) << 20;
        const size_t bytes = ((static_cast<size_t>(n) * sizeof(float) + kHuge - 1) / kHuge) * kHuge;
        data_.reset(static_cast<float*>(std::aligned_alloc(kHuge, bytes)));
        if (!data_) throw std::bad_alloc();
#if defined(__linux__) && defined(MADV_HUGEPAGE)
        madvise(data_.get(), bytes, MADV_HUGEPAGE);
#endif
    }
    float* data() { return data_.get(); }
    const float* data() const { return data_.get(); }
    float& operator[](int64_t i) { return data_.get()[i]; }
    float operator[](int64_t i) const { return data_.get()[i]; }
    bool empty() const { return size_ == 0; }

  private:
    struct Free {
        void operator()(float* p) const { std::free(p); }
    };
    std::unique_ptr<float, Free> data_;
    int64_t size_ = 0;
};

// The per-texel planes of one storage layout.
struct LayoutPlanes {
    Plane z, grad_east, grad_north, normal_up;
    Plane sums[7];  // sky, occlusion, openness, bent e/n/u, sun
};

enum Sum { kSky, kOcclusion, kOpenness, kBentEast, kBentNorth, kBentUp, kSun };

void transpose(const float* src, int64_t rows, int64_t cols, float* dst) {
    // Tiles keep both sides in cache.
    constexpr int64_t kTile = 32;
#pragma omp for schedule(static) collapse(2)
    for (int64_t r0 = 0; r0 < rows; r0 += kTile)
        for (int64_t c0 = 0; c0 < cols; c0 += kTile)
            for (int64_t r = r0; r < std::min(r0 + kTile, rows); ++r)
                for (int64_t c = c0; c < std::min(c0 + kTile, cols); ++c)
                    dst[c * rows + r] = src[r * cols + c];
}

}  // namespace

bool cpu_has_wide_lanes() {
#if HFAO_HAVE_AVX512
    return __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512dq") &&
           __builtin_cpu_supports("avx512bw") && __builtin_cpu_supports("avx512vl");
#else
    return false;
#endif
}

void compute_cpu(const HeightField& field, const Direction* directions, int n_directions,
                 const SweepOptions& options, const Outputs& out) {
    const int64_t rows = field.rows, cols = field.cols, plane = rows * cols;
    const float* z = field.z;
    const int near = std::max(0, options.near_field);
    const int threads = options.threads > 0 ? options.threads : omp_get_max_threads();
    const bool wide = options.simd && cpu_has_wide_lanes();

    bool any_transposed = false;
    for (int d = 0; d < n_directions; ++d)
        any_transposed |= make_sweep_frame(directions[d].azimuth, rows, cols, field.dx, field.dy)
                              .major_is_col;
    const bool want[7] = {out.sky_view_factor != nullptr, out.ambient_occlusion != nullptr,
                          out.openness != nullptr,        out.bent_normals != nullptr,
                          out.bent_normals != nullptr,    out.bent_normals != nullptr,
                          out.sun_visibility != nullptr};
    const bool normals = want[kOcclusion] || want[kBentEast];

    // layout 0: as given (major axis = rows); layout 1: transposed (major axis = cols).
    LayoutPlanes layout[2];
    for (int l = 0; l < (any_transposed ? 2 : 1); ++l) {
        layout[l].z = Plane(plane);
        if (normals)
            for (Plane* v : {&layout[l].grad_east, &layout[l].grad_north, &layout[l].normal_up})
                *v = Plane(plane);
        for (int s = 0; s < 7; ++s)
            if (want[s]) layout[l].sums[s] = Plane(plane);
    }
    Plane horizon_transposed(out.horizon && any_transposed ? plane : 0);

#pragma omp parallel num_threads(threads)
    {
        // First touch by the threads that will use them; sums start at zero.
#pragma omp for schedule(static)
        for (int64_t t = 0; t < plane; ++t) {
            layout[0].z[t] = z[t];
            for (int s = 0; s < 7; ++s)
                if (want[s]) {
                    layout[0].sums[s][t] = 0.0f;
                    if (any_transposed) layout[1].sums[s][t] = 0.0f;
                }
        }
        if (normals) {
#pragma omp for schedule(static)
            for (int64_t t = 0; t < plane; ++t) {
                float gx, gy;
                surface_gradient(z, rows, cols, field.dx, field.dy, t / cols, t % cols, &gx, &gy);
                layout[0].grad_east[t] = gx;
                layout[0].grad_north[t] = gy;
                layout[0].normal_up[t] = 1.0f / std::sqrt(1.0f + gx * gx + gy * gy);
            }
        }
        if (any_transposed) {
            transpose(z, rows, cols, layout[1].z.data());
            if (normals) {
                transpose(layout[0].grad_east.data(), rows, cols, layout[1].grad_east.data());
                transpose(layout[0].grad_north.data(), rows, cols, layout[1].grad_north.data());
                transpose(layout[0].normal_up.data(), rows, cols, layout[1].normal_up.data());
            }
        }
#pragma omp barrier

        // Hull storage for one band, per thread, for the whole call.
        BandStorage storage;
        storage.capacity = std::max(rows, cols) + 1;
        std::vector<float> hull_pos(storage.capacity * BandStorage::kMaxLines),
            hull_height(hull_pos.size());
        storage.pos = hull_pos.data();
        storage.height = hull_height.data();

        for (int d = 0; d < n_directions; ++d) {
            const Direction& dir = directions[d];
            SweepFrame f = make_sweep_frame(dir.azimuth, rows, cols, field.dx, field.dy);
            const int l = f.major_is_col ? 1 : 0;
            if (l == 1) f = f.over_transposed(rows, cols);
            LayoutPlanes& lp = layout[l];
            QuantityBuffers q;
            auto sum = [&](int s) { return want[s] ? lp.sums[s].data() : nullptr; };
            q.sky_view = sum(kSky);
            q.occlusion = sum(kOcclusion);
            q.openness = sum(kOpenness);
            q.bent_east = sum(kBentEast);
            q.bent_north = sum(kBentNorth);
            q.bent_up = sum(kBentUp);
            q.sun = sum(kSun);
            if (normals) {
                q.grad_east = lp.grad_east.data();
                q.grad_north = lp.grad_north.data();
                q.normal_up = lp.normal_up.data();
            }
            if (out.horizon) q.horizon = l == 1 ? horizon_transposed.data() : out.horizon + d * plane;
            DirectionTerms terms;
            terms.east = static_cast<float>(f.east);
            terms.north = static_cast<float>(f.north);
            terms.weight = dir.weight;
            terms.sun_low = dir.sun_low;
            terms.sun_high = dir.sun_high;
            terms.sun_weight = dir.sun_weight;
            const float* zl = lp.z.data();
            // Gap k holds texel k + ceil(s*a) of column a: these gaps cover the grid.
            const int64_t first_gap =
                -static_cast<int64_t>(std::ceil(f.slope * static_cast<double>(f.n_major - 1)));
            const int64_t n_gaps = f.n_minor - first_gap;
            if (wide)
                sweep_direction_wide(zl, f, terms, q, near, first_gap, n_gaps, storage);
            else
                sweep_direction<ScalarLanes>(zl, f, terms, q, near, first_gap, n_gaps, storage);
            if (out.horizon && l == 1) {
                // Back from the transposed layout: element (row, col) sits at col*rows+row.
                transpose(horizon_transposed.data(), cols, rows, out.horizon + d * plane);
            }
        }

        // Assemble both layouts' sums into the outputs.
#pragma omp for schedule(static)
        for (int64_t t = 0; t < plane; ++t) {
            const int64_t tt = (t % cols) * rows + t / cols;
            auto total = [&](int s) {
                return layout[0].sums[s][t] + (any_transposed ? layout[1].sums[s][tt] : 0.0f);
            };
            const bool nodata = !(z[t] == z[t]);
            const float nan = NAN;
            if (out.horizon && nodata)
                for (int d = 0; d < n_directions; ++d) out.horizon[d * plane + t] = nan;
            if (want[kSky]) out.sky_view_factor[t] = nodata ? nan : 1.0f - total(kSky);
            if (want[kOcclusion]) out.ambient_occlusion[t] = nodata ? nan : total(kOcclusion);
            if (want[kOpenness]) out.openness[t] = nodata ? nan : total(kOpenness);
            if (want[kSun]) out.sun_visibility[t] = nodata ? nan : total(kSun);
            if (want[kBentEast]) {
                float b[3] = {total(kBentEast), total(kBentNorth), total(kBentUp)};
                const float len = std::sqrt(b[0] * b[0] + b[1] * b[1] + b[2] * b[2]);
                for (int c = 0; c < 3; ++c)
                    out.bent_normals[3 * t + c] = nodata ? nan : (len > 0 ? b[c] / len : b[c]);
            }
        }
    }
}

}  // namespace hfao
