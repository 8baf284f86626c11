// Lanes: the sweep core is written once against this small interface, so that the
// same source runs one line per GPU thread or per scalar CPU loop (ScalarLanes,
// here) and W lines per SIMD register on the CPU (src/cpu/lanes_avx512.h).
//
// Lane l of a group always works on line k0 + l; its texels therefore sit at
// consecutive minor positions, so per-lane data is "contiguous": element l at
// base + l * step with step = +1 or -1 (scalar: step is ignored).
#pragma once

#include <math.h>
#include <stdint.h>

#include "hd.h"

HFAO_CORE_BEGIN

struct ScalarLanes {
    static constexpr int kWidth = 1;
    using F = float;
    using I = int32_t;
    using M = bool;

    static HFAO_HD F splat(float v) { return v; }
    static HFAO_HD I splat_int(int32_t v) { return v; }
    static HFAO_HD I lane_index() { return 0; }
    static HFAO_HD bool any(M m) { return m; }
    static HFAO_HD F select(M m, F a, F b) { return m ? a : b; }
    static HFAO_HD I select_int(M m, I a, I b) { return m ? a : b; }
    static HFAO_HD F max(F a, F b) { return a > b ? a : b; }  // a is kept when b is NaN
    static HFAO_HD F min(F a, F b) { return a < b ? a : b; }
    static HFAO_HD F sqrt(F a) { return sqrtf(a); }
    static HFAO_HD F abs(F a) { return fabsf(a); }
    static HFAO_HD F copysign(F a, F b) { return copysignf(a, b); }
    static HFAO_HD M is_valid(F a) { return a == a; }  // not NaN

    // Per-lane data at base + l * step; lanes off `m` read as `fallback`.
    static HFAO_HD F load(const float* base, Index /*step*/, M m, float fallback) {
        return m ? base[0] : fallback;
    }
    static HFAO_HD void store(float* base, Index /*step*/, M m, F v) {
        if (m) base[0] = v;
    }
    // Adds v to the per-lane sums at base + l * step. (The CUDA lanes add atomically.)
    static HFAO_HD void add(float* base, Index /*step*/, M m, F v) {
        if (m) base[0] += v;
    }
    // Hull storage: one array per coordinate, slot j at index j.
    struct HullStore {
        float* pos = nullptr;
        float* height = nullptr;
    };
    // Storage for the windowed hull's other parts (hull_window.h): the same here.
    using PoolStore = HullStore;
    // The same slot in every lane.
    static HFAO_HD void read_slot(const HullStore& s, Index slot, M m, F* p, F* h) {
        read_vertex(s, static_cast<I>(slot), m, p, h);
    }
    static HFAO_HD void write_slot(const HullStore& s, Index slot, M m, F p, F h) {
        write_vertex(s, static_cast<I>(slot), m, p, h);
    }
    // Vertex `slot` of the lanes in m into *p and *h (others keep theirs).
    static HFAO_HD void read_vertex(const HullStore& s, I slot, M m, F* p, F* h) {
        if (m) {
            *p = s.pos[slot];
            *h = s.height[slot];
        }
    }
    static HFAO_HD void write_vertex(const HullStore& s, I slot, M m, F p, F h) {
        if (m) {
            s.pos[slot] = p;
            s.height[slot] = h;
        }
    }
    // Lanes moved up by one: lane 0 takes `first`, lane l takes lane l-1.
    static HFAO_HD F shift_in(F /*v*/, float first) { return first; }
    static HFAO_HD float last(F v) { return v; }
    static HFAO_HD M mask_and(M a, M b) { return a && b; }
    static HFAO_HD M mask_or(M a, M b) { return a || b; }
    static HFAO_HD M mask_not(M a) { return !a; }
    static HFAO_HD M lane_range(Index first, Index last) { return first <= 0 && 0 <= last; }
    static HFAO_HD I half(I a) { return a >> 1; }
};

HFAO_CORE_END
