// Python bindings (nanobind) of the compute core: hfao._core. Private: the public
// API is the Python package, which validates inputs and allocates outputs.
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/array.h>
#include <nanobind/stl/optional.h>

#include <array>
#include <cmath>
#include <vector>

#include "../core/hull_stack.h"
#include "../core/hull_window.h"
#include "../cpu/sweep_cpu.h"
#include "../cuda/compute_cuda.h"
#include "hfao/hfao.h"

namespace nb = nanobind;
using namespace nb::literals;

namespace {

using Field = nb::ndarray<const float, nb::ndim<2>, nb::c_contig, nb::device::cpu>;
using Plane = nb::ndarray<float, nb::c_contig, nb::device::cpu>;
using AnyField = nb::ndarray<const float, nb::ndim<2>, nb::c_contig>;  // host or CUDA
using AnyPlane = nb::ndarray<float, nb::c_contig>;
using F64 = nb::ndarray<const double, nb::ndim<1>, nb::c_contig, nb::device::cpu>;
using F32 = nb::ndarray<const float, nb::ndim<1>, nb::c_contig, nb::device::cpu>;

// The output pointers of a sweep from its optional arrays, each checked for size
// and (CUDA) for sitting on the same side as the input.
template <class Array>
hfao::Outputs make_outputs(const std::optional<Array>& horizon,
                           const std::optional<Array>& sky_view_factor,
                           const std::optional<Array>& ambient_occlusion,
                           const std::optional<Array>& openness,
                           const std::optional<Array>& bent_normals,
                           const std::optional<Array>& sun_visibility, size_t plane,
                           size_t n_directions, bool on_device) {
    auto buffer = [&](const std::optional<Array>& p, size_t expected, const char* name) {
        if (!p) return static_cast<float*>(nullptr);
        if (p->size() != expected)
            throw nb::value_error(
                (std::string(name) + ": output buffer has the wrong size").c_str());
        if ((p->device_type() == nb::device::cuda::value) != on_device)
            throw nb::value_error("inputs and outputs must all be on the host or all on the GPU");
        return p->data();
    };
    hfao::Outputs out;
    out.horizon = buffer(horizon, plane * n_directions, "horizon");
    out.sky_view_factor = buffer(sky_view_factor, plane, "sky_view_factor");
    out.ambient_occlusion = buffer(ambient_occlusion, plane, "ambient_occlusion");
    out.openness = buffer(openness, plane, "openness");
    out.bent_normals = buffer(bent_normals, plane * 3, "bent_normals");
    out.sun_visibility = buffer(sun_visibility, plane, "sun_visibility");
    return out;
}

template <class Array>
hfao::HeightField make_field(const Array& z, double dx, double dy) {
    hfao::HeightField f;
    f.z = z.data();
    f.rows = static_cast<int64_t>(z.shape(0));
    f.cols = static_cast<int64_t>(z.shape(1));
    f.dx = dx;
    f.dy = dy;
    if (f.rows < 2 || f.cols < 2) throw nb::value_error("height field must be at least 2x2");
    if (!(dx > 0) || !(dy > 0)) throw nb::value_error("cell sizes must be positive");
    return f;
}

// Reports progress to an optional Python callable(done, total) between directions,
// on the calling thread, and stops the sweep on Ctrl-C or when the callable raises
// (the Python error is left set and raised by `run_with_progress`).
struct ProgressHook {
    nb::object callback;

    static bool report(void* context, int done, int total) {
        auto* hook = static_cast<ProgressHook*>(context);
        nb::gil_scoped_acquire gil;
        if (PyErr_CheckSignals() != 0) return false;
        try {
            if (!hook->callback.is_none()) hook->callback(done, total);
        } catch (nb::python_error& e) {
            e.restore();
            return false;
        }
        return true;
    }
    void attach(hfao::SweepOptions* options) {
        options->progress = &ProgressHook::report;
        options->progress_context = this;
    }
};

// Runs `sweep` without the GIL; a stop asked by the hook raises its Python error.
template <class Sweep>
void run_with_progress(Sweep&& sweep) {
    try {
        nb::gil_scoped_release release;
        sweep();
    } catch (const hfao::Cancelled&) {
        if (PyErr_Occurred()) throw nb::python_error();
        throw;
    }
}

double checked_radius(double max_distance) {
    if (!(max_distance > 0)) throw nb::value_error("max_distance must be > 0 (inf: unlimited)");
    return max_distance;
}

double checked_earth_radius(double earth_radius) {
    if (!(earth_radius > 0)) throw nb::value_error("earth_radius must be > 0 (inf: a flat field)");
    return earth_radius;
}

double checked_min_distance(double min_distance) {
    if (!(min_distance >= 0) || std::isinf(min_distance))
        throw nb::value_error("min_distance must be finite and >= 0");
    return min_distance;
}

// (row, col, rows, cols) of the field in the grid whose sweep it reproduces.
using Placement = std::array<int64_t, 4>;

hfao::SweepOptions::Placement make_placement(const Placement& p) {
    if (p[2] < 0 || p[3] < 0) throw nb::value_error("placement: grid size must be >= 0");
    return {p[0], p[1], p[2], p[3]};
}

// (row, col, rows, cols) of the texels whose outputs are wanted; rows/cols 0: all.
hfao::SweepOptions::Window make_window(const Placement& w, const hfao::HeightField& field) {
    if (w[2] == 0 && w[3] == 0) return {};
    if (w[0] < 0 || w[1] < 0 || w[2] <= 0 || w[3] <= 0 || w[0] + w[2] > field.rows ||
        w[1] + w[3] > field.cols)
        throw nb::value_error("outputs_within: the window must lie inside the field");
    return {w[0], w[1], w[2], w[3]};
}

std::vector<hfao::Direction> make_directions(const F64& azimuths, const F32& weights,
                                             const F32& sun_low, const F32& sun_high,
                                             const F32& sun_weight) {
    const size_t n = azimuths.shape(0);
    if (weights.shape(0) != n || sun_low.shape(0) != n || sun_high.shape(0) != n ||
        sun_weight.shape(0) != n)
        throw nb::value_error("per-direction arrays differ in length");
    std::vector<hfao::Direction> dirs(n);
    for (size_t i = 0; i < n; ++i)
        dirs[i] = {azimuths.data()[i], weights.data()[i], sun_low.data()[i], sun_high.data()[i],
                   sun_weight.data()[i]};
    return dirs;
}

void sweep_cpu(const Field& z, double dx, double dy, const F64& azimuths, const F32& weights,
               const F32& sun_low, const F32& sun_high, const F32& sun_weight,
               std::optional<Plane> horizon, std::optional<Plane> sky_view_factor,
               std::optional<Plane> ambient_occlusion, std::optional<Plane> openness,
               std::optional<Plane> bent_normals, std::optional<Plane> sun_visibility,
               int near_field, int threads, int simd, double max_distance, double min_distance,
               double earth_radius, const Placement& placement, const Placement& outputs_within,
               bool bent_sums, nb::object progress) {
    const hfao::HeightField field = make_field(z, dx, dy);
    const std::vector<hfao::Direction> dirs =
        make_directions(azimuths, weights, sun_low, sun_high, sun_weight);
    const size_t n = dirs.size();
    const size_t plane = static_cast<size_t>(field.rows * field.cols);
    const hfao::Outputs out = make_outputs(horizon, sky_view_factor, ambient_occlusion, openness,
                                           bent_normals, sun_visibility, plane, n, false);
    hfao::SweepOptions options;
    options.near_field = near_field;
    options.threads = threads;
    options.simd = simd;
    options.max_distance = checked_radius(max_distance);
    options.min_distance = checked_min_distance(min_distance);
    options.earth_radius = checked_earth_radius(earth_radius);
    options.placement = make_placement(placement);
    options.outputs_within = make_window(outputs_within, field);
    options.bent_sums = bent_sums;
    ProgressHook hook{std::move(progress)};
    hook.attach(&options);
    run_with_progress(
        [&] { hfao::compute_cpu(field, dirs.data(), static_cast<int>(n), options, out); });
}

// The CUDA sweep. z and the outputs are all host (numpy) arrays, copied to and
// from the GPU, or all CUDA (CuPy) arrays, computed in place on `stream`.
nb::dict sweep_cuda(const AnyField& z, double dx, double dy, const F64& azimuths,
                    const F32& weights, const F32& sun_low, const F32& sun_high,
                    const F32& sun_weight, std::optional<AnyPlane> horizon,
                    std::optional<AnyPlane> sky_view_factor,
                    std::optional<AnyPlane> ambient_occlusion, std::optional<AnyPlane> openness,
                    std::optional<AnyPlane> bent_normals, std::optional<AnyPlane> sun_visibility,
                    int near_field, uintptr_t stream, double max_distance, double min_distance,
                    double earth_radius, const Placement& placement,
                    const Placement& outputs_within, size_t device_memory, bool bent_sums,
                    int device, nb::object progress, int line_segments) {
    const hfao::HeightField field = make_field(z, dx, dy);
    const bool on_device = z.device_type() == nb::device::cuda::value;
    const std::vector<hfao::Direction> dirs =
        make_directions(azimuths, weights, sun_low, sun_high, sun_weight);
    const size_t n = dirs.size(), plane = static_cast<size_t>(field.rows * field.cols);
    const hfao::Outputs out = make_outputs(horizon, sky_view_factor, ambient_occlusion, openness,
                                           bent_normals, sun_visibility, plane, n, on_device);
    hfao::SweepOptions options;
    options.near_field = near_field;
    options.max_distance = checked_radius(max_distance);
    options.min_distance = checked_min_distance(min_distance);
    options.earth_radius = checked_earth_radius(earth_radius);
    options.placement = make_placement(placement);
    options.outputs_within = make_window(outputs_within, field);
    options.device_memory = device_memory;
    options.bent_sums = bent_sums;
    if (line_segments < 0 || line_segments > 1024)
        throw std::invalid_argument("line_segments must be 0 (automatic) to 1024, got " +
                                    std::to_string(line_segments));
    options.line_segments = line_segments;
    hfao::CudaStats stats;
    ProgressHook hook{std::move(progress)};
    hook.attach(&options);
    run_with_progress([&] {
        if (device >= 0) hfao::cuda_set_device(device);  // this thread's GPU, in hfao's runtime
        if (on_device)
            hfao::compute_cuda(field, dirs.data(), static_cast<int>(n), options, out,
                               reinterpret_cast<void*>(stream), &stats);
        else
            hfao::compute_cuda_host(field, dirs.data(), static_cast<int>(n), options, out, &stats);
    });
    nb::dict info;
    info["direction_batch"] = stats.direction_batch;
    info["line_bands"] = stats.line_bands;
    info["line_segments"] = stats.line_segments;
    info["scratch_bytes"] = stats.scratch_bytes;
    return info;
}

nb::ndarray<nb::numpy, double> horizon_reference(const Field& z, double dx, double dy,
                                                 const F64& azimuths, int substeps, int threads,
                                                 double max_distance, double min_distance,
                                                 double earth_radius) {
    const hfao::HeightField field = make_field(z, dx, dy);
    if (substeps < 1) throw nb::value_error("substeps must be >= 1");
    const double radius = checked_radius(max_distance);
    const double from = checked_min_distance(min_distance);
    const double sphere = checked_earth_radius(earth_radius);
    const size_t n = azimuths.shape(0);
    const size_t count = n * static_cast<size_t>(field.rows * field.cols);
    double* buffer = new double[count];
    nb::capsule owner(buffer, [](void* p) noexcept { delete[] static_cast<double*>(p); });
    {
        nb::gil_scoped_release release;
        hfao::horizon_reference(field, azimuths.data(), static_cast<int>(n), substeps, threads,
                                radius, from, sphere, buffer);
    }
    return nb::ndarray<nb::numpy, double>(
        buffer, {n, static_cast<size_t>(field.rows), static_cast<size_t>(field.cols)}, owner);
}

// The hulls on their own, for exactness tests: profile samples sit at positions
// 0..n-1 (NaN = no sample); query i sees from (i, query[i]) the samples at positions
// i + 1 + skip .. i + skip + window (window 0: all beyond). Returns the steepest
// rise per unit position (kNoHorizon: none).
template <class Hull>
void scan_profile(Hull& hull, const float* h, const float* query, int64_t n, int skip,
                  float* result) {
    for (int64_t i = n - 1; i >= 0; --i) {
        const int64_t j = i + 1 + skip;  // the sample that enters the window now
        if (j < n) hull.push(static_cast<float>(j), h[j], h[j] == h[j]);
        result[i] = hull.horizon_slope(static_cast<float>(i), query[i], true);
    }
}

nb::ndarray<nb::numpy, float> hull_horizons(const F32& profile, const F32& query, int skip,
                                            int64_t window) {
    const int64_t n = static_cast<int64_t>(profile.shape(0));
    if (static_cast<int64_t>(query.shape(0)) != n)
        throw nb::value_error("profile and query differ in length");
    if (skip < 0) throw nb::value_error("skip must be >= 0");
    if (window < 0) throw nb::value_error("window must be >= 0");
    float* result = new float[n > 0 ? n : 1];
    nb::capsule owner(result, [](void* p) noexcept { delete[] static_cast<float*>(p); });
    using L = hfao::ScalarLanes;
    if (window == 0) {
        std::vector<float> pos(n + 1), height(n + 1);
        hfao::HullStack<L> hull;
        hull.store = {pos.data(), height.data()};
        hull.clear();
        scan_profile(hull, profile.data(), query.data(), n, skip, result);
    } else {
        std::vector<float> pos(4 * window), height(4 * window);
        hfao::WindowedHull<L> hull;
        L::HullStore* parts[4] = {&hull.near.store, &hull.far.store, &hull.samples, &hull.popped};
        for (int i = 0; i < 4; ++i)
            *parts[i] = {pos.data() + i * window, height.data() + i * window};
        hull.length = static_cast<hfao::Index>(window);
        hull.clear();
        scan_profile(hull, profile.data(), query.data(), n, skip, result);
    }
    return nb::ndarray<nb::numpy, float>(result, {static_cast<size_t>(n)}, owner);
}

}  // namespace

NB_MODULE(_core, m) {
    m.doc() = "hfao compute core (private; use the hfao package)";
    m.def("sweep_cpu", &sweep_cpu, "z"_a, "dx"_a, "dy"_a, "azimuths"_a, "weights"_a, "sun_low"_a,
          "sun_high"_a, "sun_weight"_a, "horizon"_a.none(), "sky_view_factor"_a.none(),
          "ambient_occlusion"_a.none(), "openness"_a.none(), "bent_normals"_a.none(),
          "sun_visibility"_a.none(), "near_field"_a, "threads"_a, "simd"_a = 2,
          "max_distance"_a = INFINITY, "min_distance"_a = 0.0, "earth_radius"_a = INFINITY,
          "placement"_a = Placement{0, 0, 0, 0}, "outputs_within"_a = Placement{0, 0, 0, 0},
          "bent_sums"_a = false, "progress"_a = nb::none());
    m.def("horizon_reference", &horizon_reference, "z"_a, "dx"_a, "dy"_a, "azimuths"_a,
          "substeps"_a, "threads"_a, "max_distance"_a = INFINITY, "min_distance"_a = 0.0,
          "earth_radius"_a = INFINITY);
    m.def("hull_horizons", &hull_horizons, "profile"_a, "query"_a, "skip"_a, "window"_a = 0);
    m.def("sweep_cuda", &sweep_cuda, "z"_a, "dx"_a, "dy"_a, "azimuths"_a, "weights"_a, "sun_low"_a,
          "sun_high"_a, "sun_weight"_a, "horizon"_a.none(), "sky_view_factor"_a.none(),
          "ambient_occlusion"_a.none(), "openness"_a.none(), "bent_normals"_a.none(),
          "sun_visibility"_a.none(), "near_field"_a, "stream"_a = 0, "max_distance"_a = INFINITY,
          "min_distance"_a = 0.0, "earth_radius"_a = INFINITY,
          "placement"_a = Placement{0, 0, 0, 0}, "outputs_within"_a = Placement{0, 0, 0, 0},
          "device_memory"_a = 0, "bent_sums"_a = false, "device"_a = -1, "progress"_a = nb::none(),
          "line_segments"_a = 0);
    // CUDA–OpenGL interop for the viewer; handles and pointers as integers.
    m.def(
        "gl_register_buffer",
        [](unsigned int buffer) {
            return reinterpret_cast<uintptr_t>(hfao::gl_register_buffer(buffer));
        },
        "gl_buffer"_a, "Register a GL buffer object with CUDA (its context current); a handle");
    m.def(
        "gl_map_buffer",
        [](uintptr_t handle, uintptr_t stream) {
            size_t bytes = 0;
            void* ptr = hfao::gl_map_buffer(reinterpret_cast<void*>(handle),
                                            reinterpret_cast<void*>(stream), &bytes);
            return nb::make_tuple(reinterpret_cast<uintptr_t>(ptr), bytes);
        },
        "handle"_a, "stream"_a = 0, "Map a registered GL buffer: (device pointer, bytes)");
    m.def(
        "gl_unmap_buffer",
        [](uintptr_t handle, uintptr_t stream) {
            hfao::gl_unmap_buffer(reinterpret_cast<void*>(handle), reinterpret_cast<void*>(stream));
        },
        "handle"_a, "stream"_a = 0);
    m.def(
        "gl_unregister_buffer",
        [](uintptr_t handle) { hfao::gl_unregister_buffer(reinterpret_cast<void*>(handle)); },
        "handle"_a);
    m.def("cpu_lanes", &hfao::cpu_lanes, "limit"_a = 2,
          "The widest CPU lanes this processor runs: 0 scalar, 1 AVX2, 2 AVX-512");
    m.def("cuda_device_count", &hfao::cuda_device_count, "GPUs usable by hfao's CUDA backend");
    m.def(
        "cuda_memory",
        [](int device) {
            size_t free_bytes = 0, total_bytes = 0;
            hfao::cuda_memory(device, &free_bytes, &total_bytes);
            return nb::make_tuple(free_bytes, total_bytes);
        },
        "device"_a, "(free, total) bytes of a GPU");
    m.def("cuda_device_available", &hfao::cuda_device_available,
          "True when this build has the CUDA backend and a GPU is usable");
    m.attr("has_cuda") = HFAO_HAVE_CUDA != 0;
}
