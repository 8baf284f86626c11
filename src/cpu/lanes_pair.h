// Two groups of lanes as one: PairLanes<L> runs 2 * L::kWidth lines, each operation
// on both halves (lines 0 .. W-1 and W .. 2W-1). The sweep is bound by the latency
// of its per-column chains (loads, the hull's gathers, the tangent search), not by
// the instructions issued: two independent chains in one instruction stream keep
// the core busy while either waits. Every lane computes exactly what it would in L.
#pragma once

#include <stdint.h>

#include "../core/hd.h"

HFAO_CORE_BEGIN

template <class L>
struct PairLanes {
    static constexpr int kHalf = L::kWidth;
    static constexpr int kWidth = 2 * kHalf;
    using HM = typename L::M;
    using HF = typename L::F;
    using HI = typename L::I;

    struct M {
        HM lo, hi;
    };
    struct F {
        HF lo, hi;
        friend F operator+(F a, F b) { return {a.lo + b.lo, a.hi + b.hi}; }
        friend F operator-(F a, F b) { return {a.lo - b.lo, a.hi - b.hi}; }
        friend F operator*(F a, F b) { return {a.lo * b.lo, a.hi * b.hi}; }
        friend F operator/(F a, F b) { return {a.lo / b.lo, a.hi / b.hi}; }
        friend F operator-(F a) { return {-a.lo, -a.hi}; }
        F& operator+=(F b) { return *this = *this + b; }
        friend M operator>(F a, F b) { return {a.lo > b.lo, a.hi > b.hi}; }
        friend M operator<(F a, F b) { return {a.lo < b.lo, a.hi < b.hi}; }
        friend M operator>=(F a, F b) { return {a.lo >= b.lo, a.hi >= b.hi}; }
        friend M operator<=(F a, F b) { return {a.lo <= b.lo, a.hi <= b.hi}; }
        friend M operator!=(F a, F b) { return {a.lo != b.lo, a.hi != b.hi}; }
    };
    struct I {
        HI lo, hi;
        friend I operator+(I a, I b) { return {a.lo + b.lo, a.hi + b.hi}; }
        friend I operator-(I a, I b) { return {a.lo - b.lo, a.hi - b.hi}; }
        friend M operator>=(I a, I b) { return {a.lo >= b.lo, a.hi >= b.hi}; }
        friend M operator>(I a, I b) { return {a.lo > b.lo, a.hi > b.hi}; }
        friend M operator<=(I a, I b) { return {a.lo <= b.lo, a.hi <= b.hi}; }
        friend M operator<(I a, I b) { return {a.lo < b.lo, a.hi < b.hi}; }
    };

    static F splat(float v) { return {L::splat(v), L::splat(v)}; }
    static I splat_int(int32_t v) { return {L::splat_int(v), L::splat_int(v)}; }
    static bool any(M m) { return L::any(L::mask_or(m.lo, m.hi)); }
    static F select(M m, F a, F b) {
        return {L::select(m.lo, a.lo, b.lo), L::select(m.hi, a.hi, b.hi)};
    }
    static I select_int(M m, I a, I b) {
        return {L::select_int(m.lo, a.lo, b.lo), L::select_int(m.hi, a.hi, b.hi)};
    }
    static F max(F a, F b) { return {L::max(a.lo, b.lo), L::max(a.hi, b.hi)}; }
    static F min(F a, F b) { return {L::min(a.lo, b.lo), L::min(a.hi, b.hi)}; }
    static F sqrt(F a) { return {L::sqrt(a.lo), L::sqrt(a.hi)}; }
    static F abs(F a) { return {L::abs(a.lo), L::abs(a.hi)}; }
    static F copysign(F a, F b) { return {L::copysign(a.lo, b.lo), L::copysign(a.hi, b.hi)}; }
    static M is_valid(F a) { return {L::is_valid(a.lo), L::is_valid(a.hi)}; }

    // Per-lane data at base + l * step: the second half kHalf elements on.
    static F load(const float* base, int64_t step, M m, float fallback) {
        return {L::load(base, step, m.lo, fallback),
                L::load(base + step * kHalf, step, m.hi, fallback)};
    }
    static void store(float* base, int64_t step, M m, F v) {
        L::store(base, step, m.lo, v.lo);
        L::store(base + step * kHalf, step, m.hi, v.hi);
    }
    static void add(float* base, int64_t step, M m, F v) {
        L::add(base, step, m.lo, v.lo);
        L::add(base + step * kHalf, step, m.hi, v.hi);
    }

    // Each half keeps its hull slots in a store of its own (sweep_bands.h places them).
    struct HullStore {
        typename L::HullStore lo, hi;
    };
    using PoolStore = HullStore;
    static void read_slot(const HullStore& s, int64_t slot, M m, F* p, F* h) {
        L::read_slot(s.lo, slot, m.lo, &p->lo, &h->lo);
        L::read_slot(s.hi, slot, m.hi, &p->hi, &h->hi);
    }
    static void write_slot(const HullStore& s, int64_t slot, M m, F p, F h) {
        L::write_slot(s.lo, slot, m.lo, p.lo, h.lo);
        L::write_slot(s.hi, slot, m.hi, p.hi, h.hi);
    }
    static void read_vertex(const HullStore& s, I slot, M m, F* p, F* h) {
        L::read_vertex(s.lo, slot.lo, m.lo, &p->lo, &h->lo);
        L::read_vertex(s.hi, slot.hi, m.hi, &p->hi, &h->hi);
    }
    static void write_vertex(const HullStore& s, I slot, M m, F p, F h) {
        L::write_vertex(s.lo, slot.lo, m.lo, p.lo, h.lo);
        L::write_vertex(s.hi, slot.hi, m.hi, p.hi, h.hi);
    }

    // Lanes moved up by one: lane 0 takes `first`, lane l takes lane l-1.
    static F shift_in(F v, float first) {
        return {L::shift_in(v.lo, first), L::shift_in(v.hi, L::last(v.lo))};
    }
    static float last(F v) { return L::last(v.hi); }
    static M mask_and(M a, M b) { return {L::mask_and(a.lo, b.lo), L::mask_and(a.hi, b.hi)}; }
    static M mask_or(M a, M b) { return {L::mask_or(a.lo, b.lo), L::mask_or(a.hi, b.hi)}; }
    static M mask_not(M a) { return {L::mask_not(a.lo), L::mask_not(a.hi)}; }
    static M lane_range(int64_t first, int64_t last) {
        return {L::lane_range(first, last), L::lane_range(first - kHalf, last - kHalf)};
    }
    static I half(I a) { return {L::half(a.lo), L::half(a.hi)}; }
};

HFAO_CORE_END
