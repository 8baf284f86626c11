// hfao: exact horizon-based lighting of height fields (sky-view factor, ambient
// occlusion, openness, bent normals, horizon angles, sun visibility).
//
// Conventions: a height field is a row-major rows x cols float32 grid; row 0 is
// north, the last column east. Cell sizes dx (east-west) and dy (north-south) are in
// map units and heights are in the same units (apply any vertical scale first).
// Azimuths are radians clockwise from north. NaN cells are nodata: they block
// nothing and their outputs are NaN.
#pragma once

#include <cstddef>
#include <cstdint>
#include <exception>

namespace hfao {

struct HeightField {
    const float* z = nullptr;  // rows * cols heights, map units
    int64_t rows = 0;          // >= 2
    int64_t cols = 0;          // >= 2
    double dx = 1.0;           // column spacing, map units, > 0
    double dy = 1.0;           // row spacing, map units, > 0
};

// One azimuth of a sweep and how it contributes.
struct Direction {
    double azimuth = 0.0;     // radians clockwise from north
    float weight = 0.0f;      // share of the azimuth integral (uniform sets: 1/D)
    float sun_low = 0.0f;     // sun-disk chord in this azimuth, elevation radians (sun only)
    float sun_high = 0.0f;    //   equal to sun_low for a point sun
    float sun_weight = 0.0f;  // share of the sun-disk area in this azimuth (sun only)
};

// Output buffers; a null pointer is not computed. Planes are rows*cols floats.
struct Outputs {
    float* horizon = nullptr;            // n_directions planes: horizon elevation g (rad)
    float* sky_view_factor = nullptr;    // 1 plane
    float* ambient_occlusion = nullptr;  // 1 plane
    float* openness = nullptr;           // 1 plane, mean (pi/2 - g), rad
    float* bent_normals = nullptr;       // rows*cols*3: unit (east, north, up)
    float* sun_visibility = nullptr;     // 1 plane, visible fraction of the sun disk
};

// Called on the calling thread between directions with the number done so far;
// returning false stops the computation, which then throws Cancelled.
using ProgressFn = bool (*)(void* context, int done, int total);

struct SweepOptions {
    int near_field = 4;  // major steps marched exactly from each texel centre (>= 0)
    int threads = 0;     // OpenMP threads; 0 = the OpenMP default
    int simd = 2;        // widest lanes to use where the processor has them:
                         // 0 scalar, 1 AVX2 (8 lines), 2 AVX-512 (16 lines)
    // Horizon search radius in map units along each ray (> 0); infinity = unlimited.
    double max_distance = __builtin_inf();
    // Terrain nearer than this (map units, >= 0) is ignored: the far part of an
    // annulus, for combining a coarse far field with an exact near one.
    double min_distance = 0.0;
    // Radius of the sphere the field lies on (map units, > 0), for the Earth's
    // curvature: terrain d away along a ray lies d^2 / (2 R) lower (an effective
    // radius R / (1 - k) takes refraction k in); infinity = a flat field.
    double earth_radius = __builtin_inf();
    // Device memory the CUDA backend may use for scratch, bytes; 0: half the free
    // memory. Less runs fewer directions at a time, then bands of lines.
    size_t device_memory = 0;
    // CUDA: pieces each line is cut into, swept at once (same result); 0: enough to
    // fill the GPU.
    int line_segments = 0;
    // Bent normals as the unnormalised sum of their directions' vectors: partial
    // sweeps over subsets of the directions (one per GPU) then add up exactly.
    bool bent_sums = false;
    ProgressFn progress = nullptr;
    void* progress_context = nullptr;
    // The field as part of a larger grid whose sweep it must reproduce exactly (a
    // tile with its halo, a padded field): its first row and column there and that
    // grid's size. Rows/cols 0: the field is the whole grid.
    struct Placement {
        int64_t row = 0, col = 0, rows = 0, cols = 0;
    } placement;
    // The texels whose outputs are wanted: rows row .. row+rows-1, columns col ..
    // col+cols-1 of the field (rows/cols 0: all). The rest are only swept past (their
    // samples still occlude) and their outputs are left undefined: a padded field's
    // or a halo's texels cost their pushes alone.
    struct Window {
        int64_t row = 0, col = 0, rows = 0, cols = 0;
    } outputs_within;
};

// Thrown when a progress callback asked to stop; the outputs are then undefined.
struct Cancelled : std::exception {
    const char* what() const noexcept override { return "hfao: computation cancelled"; }
};

// The convex-hull line sweep on the CPU (OpenMP). Cost O(rows * cols * n_directions).
// Releases no locks itself: safe to call from several threads on different outputs.
void compute_cpu(const HeightField& field, const Direction* directions, int n_directions,
                 const SweepOptions& options, const Outputs& outputs);

// Brute-force oracle: for every texel and azimuth, marches from the texel centre over
// the bilinear surface in steps of 1/substeps texel (along the faster-moving axis)
// and keeps the steepest rise. Writes n_directions planes of g (rad) in float64.
// Cost O(rows * cols * n_directions * length * substeps): small fields only.
// Samples beyond `max_distance` and nearer than `min_distance` (map units) along
// the ray are ignored; a sample d away lies d^2 / (2 earth_radius) lower.
void horizon_reference(const HeightField& field, const double* azimuths, int n_directions,
                       int substeps, int threads, double max_distance, double min_distance,
                       double earth_radius, double* horizon);

}  // namespace hfao
