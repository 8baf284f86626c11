// CPU backend: lays the field out so that every direction finds its minor axis
// contiguous (the field as given, or transposed), runs the band schedule over
// OpenMP threads with the widest lanes the processor has, and assembles the sums
// of both layouts into the outputs.
#include <omp.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <memory>
#include <vector>

#include "../core/layouts.h"
#include "../core/sweep_frame.h"
#include "hfao/hfao.h"
#include "sweep_bands.h"
#include "sweep_cpu.h"

namespace hfao {
namespace {

// A plane of floats, uninitialised (the threads that use it write it first).
class Plane {
  public:
    Plane() = default;
    explicit Plane(int64_t n) : data_(new float[static_cast<size_t>(n)]) {}
    float* data() { return data_.get(); }
    float& operator[](int64_t i) { return data_[i]; }

  private:
    std::unique_ptr<float[]> data_;
};

// The per-texel planes of one storage layout.
struct LayoutPlanes {
    Plane z;
    Plane sums[kSumPlanes];
    float* sum_ptrs[kSumPlanes] = {};
};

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

int cpu_lanes(int limit) {
#if HFAO_HAVE_AVX512
    if (limit >= 2 && __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512dq") &&
        __builtin_cpu_supports("avx512bw") && __builtin_cpu_supports("avx512vl"))
        return 2;
#endif
#if HFAO_HAVE_AVX2
    if (limit >= 1 && __builtin_cpu_supports("avx2")) return 1;
#endif
    return 0;
}

void compute_cpu(const HeightField& field, const Direction* directions, int n_directions,
                 const SweepOptions& options, const Outputs& out) {
    const int64_t rows = field.rows, cols = field.cols, plane = rows * cols;
    const float* z = field.z;
    const int near = std::max(0, options.near_field);
    const int threads = options.threads > 0 ? options.threads : omp_get_max_threads();
    const int lanes = cpu_lanes(options.simd);

    // Per direction: its frame, near field and far-field window.
    struct DirectionPlan {
        SweepFrame frame;
        NearField near;
        Index window;
    };
    std::vector<DirectionPlan> plans(n_directions);
    bool any_transposed = false;
    int64_t hull_capacity = 1;
    for (int d = 0; d < n_directions; ++d) {
        DirectionPlan& p = plans[d];
        p.frame = make_sweep_frame(directions[d].azimuth, rows, cols, field.dx, field.dy);
        place(&p.frame, options, rows, cols);
        if (p.frame.major_is_col) {
            any_transposed = true;
            p.frame = p.frame.over_transposed(rows, cols);
        }
        p.near = make_near_field(p.frame, near, options.max_distance, options.min_distance);
        p.window = far_window(p.frame, p.near, options.max_distance);
        hull_capacity = std::max(hull_capacity, hull_slots(p.frame.n_major, p.window));
    }
    bool want[kSumPlanes];
    wanted_sums(out, want);

    // layout 0: as given (major axis = rows); layout 1: transposed (major axis = cols).
    const int n_layouts = any_transposed ? 2 : 1;
    LayoutPlanes layout[2];
    for (int l = 0; l < n_layouts; ++l) {
        if (l == 1) layout[l].z = Plane(plane);  // layout 0 reads the input itself
        for (int s = 0; s < kSumPlanes; ++s)
            if (want[s]) {
                layout[l].sums[s] = Plane(plane);
                layout[l].sum_ptrs[s] = layout[l].sums[s].data();
            }
    }
    Plane horizon_transposed(out.horizon && any_transposed ? plane : 0);

    // What each direction's bands need, and the number of its bands.
    auto band_count_here = [&](int64_t n_gaps) {
        return lanes == 2   ? band_count_avx512(n_gaps)
               : lanes == 1 ? band_count_avx2(n_gaps)
                            : band_count<ScalarLanes>(n_gaps);
    };
    struct DirectionWork {
        const float* z;
        QuantityBuffers q;
        DirectionTerms terms;
        int64_t first_gap, n_bands;
    };
    std::vector<DirectionWork> work(n_directions);
    for (int d = 0; d < n_directions; ++d) {
        const SweepFrame& f = plans[d].frame;
        const int l = f.major_is_col ? 1 : 0;
        LayoutPlanes& lp = layout[l];
        DirectionWork& w = work[d];
        w.z = l == 1 ? lp.z.data() : z;
        w.q = sum_buffers(lp.sum_ptrs);
        if (out.horizon) w.q.horizon = l == 1 ? horizon_transposed.data() : out.horizon + d * plane;
        w.terms = direction_terms(f, directions[d]);
        w.first_gap = first_gap(f);
        w.n_bands = band_count_here(f.n_minor - w.first_gap);
    }
    // Waves: a direction of each layout, swept at once. They write different sum
    // planes, so a wave needs no more memory than one direction; it gives the threads
    // twice the bands to share before they wait for each other. Each layout's
    // directions keep their order, so every sum adds up in the same order as one
    // direction at a time: the result does not depend on the thread count.
    std::vector<int> of_layout[2];
    for (int d = 0; d < n_directions; ++d)
        of_layout[plans[d].frame.major_is_col ? 1 : 0].push_back(d);
    const size_t n_waves = std::max(of_layout[0].size(), of_layout[1].size());
    std::vector<std::array<int, 2>> waves(n_waves, {-1, -1});
    for (int l = 0; l < 2; ++l)
        for (size_t i = 0; i < of_layout[l].size(); ++i) waves[i][l] = of_layout[l][i];
    bool cancelled = false;

#pragma omp parallel num_threads(threads)
    {
        // First touch by the threads that will use them; sums start at zero.
#pragma omp for schedule(static)
        for (int64_t t = 0; t < plane; ++t) {
            for (int l = 0; l < n_layouts; ++l)
                for (float* sum : layout[l].sum_ptrs)
                    if (sum) sum[t] = 0.0f;
        }
        if (any_transposed) transpose(z, rows, cols, layout[1].z.data());
#pragma omp barrier

        // Hull storage for one band, per thread, for the whole call.
        BandStorage storage;
        storage.capacity = hull_capacity;
        std::vector<float> hull_pos(storage.capacity * BandStorage::kMaxLines),
            hull_height(hull_pos.size());
        storage.pos = hull_pos.data();
        storage.height = hull_height.data();

        int swept = 0;
        for (const std::array<int, 2>& wave : waves) {
            const int64_t n0 = wave[0] >= 0 ? work[wave[0]].n_bands : 0;
            const int64_t n1 = wave[1] >= 0 ? work[wave[1]].n_bands : 0;
#pragma omp for schedule(dynamic, 1)
            for (int64_t i = 0; i < n0 + n1; ++i) {
                const int d = i < n0 ? wave[0] : wave[1];
                const int64_t band = i < n0 ? i : i - n0;
                const DirectionWork& w = work[d];
                const SweepFrame& f = plans[d].frame;
                const NearField& nf = plans[d].near;
                const Index win = plans[d].window;
                if (lanes == 2)
                    sweep_direction_band_avx512(w.z, f, w.terms, w.q, nf, win, w.first_gap, band,
                                                storage);
                else if (lanes == 1)
                    sweep_direction_band_avx2(w.z, f, w.terms, w.q, nf, win, w.first_gap, band,
                                              storage);
                else
                    sweep_direction_band<ScalarLanes>(w.z, f, w.terms, w.q, nf, win, w.first_gap,
                                                      band, storage);
            }
            if (out.horizon && wave[1] >= 0)  // back from the transposed layout
                transpose(horizon_transposed.data(), cols, rows, out.horizon + wave[1] * plane);
            swept += (wave[0] >= 0) + (wave[1] >= 0);
            if (options.progress) {
                // The calling thread reports (a Python callback may check signals there).
#pragma omp master
                cancelled = !options.progress(options.progress_context, swept, n_directions);
#pragma omp barrier
                if (cancelled) break;
            }
        }

        const float* const none[kSumPlanes] = {};
        if (!cancelled) {  // the same for every thread
            // In tiles: the transposed layout's sums are read down its columns, and a
            // tile's rows reuse the cache lines its first row brought in.
            constexpr int64_t kTile = 32;
            const int64_t tile_cols = (cols + kTile - 1) / kTile;
            const int64_t tiles = (rows + kTile - 1) / kTile * tile_cols;
#pragma omp for schedule(static)
            for (int64_t tile = 0; tile < tiles; ++tile) {
                const int64_t r0 = tile / tile_cols * kTile, c0 = tile % tile_cols * kTile;
                for (int64_t r = r0; r < std::min(r0 + kTile, rows); ++r)
                    for (int64_t c = c0; c < std::min(c0 + kTile, cols); ++c)
                        assemble_texel(z, r, c, rows, cols, field.dx, field.dy, layout[0].sum_ptrs,
                                       any_transposed ? layout[1].sum_ptrs : none, out,
                                       n_directions, options.bent_sums);
            }
        }
    }
    if (cancelled) throw Cancelled();
}

}  // namespace hfao
