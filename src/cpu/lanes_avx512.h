// AVX-512 lanes for the CPU sweep: 16 lines per register. Only this file and the
// translation unit that includes it are compiled with AVX-512 enabled; the backend
// picks it at run time when the processor has it (src/cpu/compute_cpu.cpp).
#pragma once

#include <immintrin.h>
#include <stdint.h>

HFAO_CORE_BEGIN

struct Avx512Lanes {
    static constexpr int kWidth = 16;
    struct F {
        __m512 v;
        F() = default;
        F(__m512 x) : v(x) {}
        friend F operator+(F a, F b) { return _mm512_add_ps(a.v, b.v); }
        friend F operator-(F a, F b) { return _mm512_sub_ps(a.v, b.v); }
        friend F operator*(F a, F b) { return _mm512_mul_ps(a.v, b.v); }
        friend F operator/(F a, F b) { return _mm512_div_ps(a.v, b.v); }
        friend F operator-(F a) { return _mm512_xor_ps(a.v, _mm512_set1_ps(-0.0f)); }
        F& operator+=(F b) { return *this = *this + b; }
        friend __mmask16 operator>(F a, F b) { return _mm512_cmp_ps_mask(a.v, b.v, _CMP_GT_OQ); }
        friend __mmask16 operator<(F a, F b) { return _mm512_cmp_ps_mask(a.v, b.v, _CMP_LT_OQ); }
        friend __mmask16 operator>=(F a, F b) { return _mm512_cmp_ps_mask(a.v, b.v, _CMP_GE_OQ); }
        friend __mmask16 operator<=(F a, F b) { return _mm512_cmp_ps_mask(a.v, b.v, _CMP_LE_OQ); }
        friend __mmask16 operator!=(F a, F b) { return _mm512_cmp_ps_mask(a.v, b.v, _CMP_NEQ_UQ); }
    };
    struct I {
        __m512i v;
        I() = default;
        I(__m512i x) : v(x) {}
        friend I operator+(I a, I b) { return _mm512_add_epi32(a.v, b.v); }
        friend I operator-(I a, I b) { return _mm512_sub_epi32(a.v, b.v); }
        friend __mmask16 operator>=(I a, I b) { return _mm512_cmpge_epi32_mask(a.v, b.v); }
        friend __mmask16 operator>(I a, I b) { return _mm512_cmpgt_epi32_mask(a.v, b.v); }
        friend __mmask16 operator<=(I a, I b) { return _mm512_cmple_epi32_mask(a.v, b.v); }
        friend __mmask16 operator<(I a, I b) { return _mm512_cmplt_epi32_mask(a.v, b.v); }
    };
    using M = __mmask16;

    static F splat(float v) { return _mm512_set1_ps(v); }
    static I splat_int(int32_t v) { return _mm512_set1_epi32(v); }
    static I lane_index() {
        return _mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
    }
    static bool any(M m) { return m != 0; }
    static F select(M m, F a, F b) { return _mm512_mask_blend_ps(m, b.v, a.v); }
    static I select_int(M m, I a, I b) { return _mm512_mask_blend_epi32(m, b.v, a.v); }
    // max/min keep `a` where `b` is NaN, as the scalar ones do.
    static F max(F a, F b) { return _mm512_mask_blend_ps(b > a, a.v, b.v); }
    static F min(F a, F b) { return _mm512_mask_blend_ps(b < a, a.v, b.v); }
    static F sqrt(F a) { return _mm512_sqrt_ps(a.v); }
    static F abs(F a) { return _mm512_abs_ps(a.v); }
    static F copysign(F a, F b) {
        const __m512 sign = _mm512_set1_ps(-0.0f);
        return _mm512_or_ps(_mm512_andnot_ps(sign, a.v), _mm512_and_ps(sign, b.v));
    }
    static M is_valid(F a) { return _mm512_cmp_ps_mask(a.v, a.v, _CMP_ORD_Q); }

    static __m512i reversed_lanes() {
        return _mm512_setr_epi32(15, 14, 13, 12, 11, 10, 9, 8, 7, 6, 5, 4, 3, 2, 1, 0);
    }
    static M reverse_mask(M m) {
        // Most masks of a band are full (inside the grid, no NaN): their own reverse.
        if (m == 0xFFFF) return m;
        uint32_t x = m;  // bit l -> bit 15-l
        x = ((x & 0x5555u) << 1) | ((x >> 1) & 0x5555u);
        x = ((x & 0x3333u) << 2) | ((x >> 2) & 0x3333u);
        x = ((x & 0x0F0Fu) << 4) | ((x >> 4) & 0x0F0Fu);
        x = ((x & 0x00FFu) << 8) | ((x >> 8) & 0x00FFu);
        return static_cast<M>(x);
    }
    // Masked-off lanes are not read, so a group may hang over the edge of a buffer.
    static F load(const float* base, int64_t step, M m, float fallback) {
        const __m512 fb = _mm512_set1_ps(fallback);
        if (step == 1) return _mm512_mask_loadu_ps(fb, m, base);
        const __m512 r = _mm512_mask_loadu_ps(fb, reverse_mask(m), base - 15);
        return _mm512_permutexvar_ps(reversed_lanes(), r);
    }
    static void store(float* base, int64_t step, M m, F v) {
        if (step == 1) return _mm512_mask_storeu_ps(base, m, v.v);
        _mm512_mask_storeu_ps(base - 15, reverse_mask(m),
                              _mm512_permutexvar_ps(reversed_lanes(), v.v));
    }
    static void add(float* base, int64_t step, M m, F v) {
        store(base, step, m, load(base, step, m, 0.0f) + v);
    }
    // Hull storage: (pos, height) pairs, so that a vertex is one 64-bit gather or
    // scatter element. Slot j of lane l is pair 8j + l % 8 of the low lanes' array
    // (l < 8) or of the high lanes' (l >= 8): each half of a group one qword gather.
    struct HullStore {
        float* low_lanes = nullptr;
        float* high_lanes = nullptr;
    };
    // Storage for the windowed hull's other parts (hull_window.h): the same here.
    using PoolStore = HullStore;
    // Pairs of lanes 0-7 in `low`, 8-15 in `high` -> the lanes' positions and heights.
    static void split_pairs(__m512 low, __m512 high, __m512* pos, __m512* height) {
        const __m512i even =
            _mm512_setr_epi32(0, 2, 4, 6, 8, 10, 12, 14, 16, 18, 20, 22, 24, 26, 28, 30);
        *pos = _mm512_permutex2var_ps(low, even, high);
        *height = _mm512_permutex2var_ps(low, _mm512_add_epi32(even, _mm512_set1_epi32(1)), high);
    }
    static void join_pairs(__m512 pos, __m512 height, __m512* low, __m512* high) {
        const __m512i first =
            _mm512_setr_epi32(0, 16, 1, 17, 2, 18, 3, 19, 4, 20, 5, 21, 6, 22, 7, 23);
        *low = _mm512_permutex2var_ps(pos, first, height);
        *high = _mm512_permutex2var_ps(pos, _mm512_add_epi32(first, _mm512_set1_epi32(8)), height);
    }
    // The lanes of m take the positions and heights of the pairs in low and high.
    static void merge_pairs(__m512 low, __m512 high, M m, F* p, F* h) {
        __m512 pos, height;
        split_pairs(low, high, &pos, &height);
        p->v = _mm512_mask_mov_ps(p->v, m, pos);
        h->v = _mm512_mask_mov_ps(h->v, m, height);
    }
    static __mmask8 low_half(M m) { return static_cast<__mmask8>(m); }
    static __mmask8 high_half(M m) { return static_cast<__mmask8>(m >> 8); }
    // The same slot in every lane: two runs of 16 consecutive floats, no gather.
    static void read_slot(const HullStore& s, int64_t slot, M m, F* p, F* h) {
        const __m512 low =
            _mm512_castsi512_ps(_mm512_maskz_loadu_epi64(low_half(m), s.low_lanes + slot * 16));
        const __m512 high =
            _mm512_castsi512_ps(_mm512_maskz_loadu_epi64(high_half(m), s.high_lanes + slot * 16));
        merge_pairs(low, high, m, p, h);
    }
    static void write_slot(const HullStore& s, int64_t slot, M m, F p, F h) {
        __m512 low, high;
        join_pairs(p.v, h.v, &low, &high);
        _mm512_mask_storeu_epi64(s.low_lanes + slot * 16, low_half(m), _mm512_castps_si512(low));
        _mm512_mask_storeu_epi64(s.high_lanes + slot * 16, high_half(m), _mm512_castps_si512(high));
    }
    // Pair index of each lane's slot within its half.
    static __m512i pair_index(I slot) {
        return _mm512_add_epi32(_mm512_slli_epi32(slot.v, 3),
                                _mm512_and_si512(lane_index().v, _mm512_set1_epi32(7)));
    }
    static void read_vertex(const HullStore& s, I slot, M m, F* p, F* h) {
        const __m512i at = pair_index(slot);
        const __m512i zero = _mm512_setzero_si512();
        const __m512 low = _mm512_castsi512_ps(_mm512_mask_i32gather_epi64(
            zero, low_half(m), _mm512_castsi512_si256(at), s.low_lanes, 8));
        const __m512 high = _mm512_castsi512_ps(_mm512_mask_i32gather_epi64(
            zero, high_half(m), _mm512_extracti64x4_epi64(at, 1), s.high_lanes, 8));
        merge_pairs(low, high, m, p, h);
    }
    static void write_vertex(const HullStore& s, I slot, M m, F p, F h) {
        const __m512i at = pair_index(slot);
        __m512 low, high;
        join_pairs(p.v, h.v, &low, &high);
        _mm512_mask_i32scatter_epi64(s.low_lanes, low_half(m), _mm512_castsi512_si256(at),
                                     _mm512_castps_si512(low), 8);
        _mm512_mask_i32scatter_epi64(s.high_lanes, high_half(m), _mm512_extracti64x4_epi64(at, 1),
                                     _mm512_castps_si512(high), 8);
    }
    static F shift_in(F v, float first) {
        // [first, v0, ..., v14]: take lane 15 of `first` then lanes 0..14 of v.
        return _mm512_castsi512_ps(_mm512_alignr_epi32(
            _mm512_castps_si512(v.v), _mm512_castps_si512(_mm512_set1_ps(first)), 15));
    }
    static float last(F v) {
        const __m128 hi = _mm512_extractf32x4_ps(v.v, 3);
        return _mm_cvtss_f32(_mm_shuffle_ps(hi, hi, 0xFF));
    }
    static M mask_and(M a, M b) { return static_cast<M>(a & b); }
    static M mask_or(M a, M b) { return static_cast<M>(a | b); }
    static M mask_not(M a) { return static_cast<M>(~a); }
    // Lanes l with first <= l <= last.
    static M lane_range(int64_t first, int64_t last) {
        if (first < 0) first = 0;
        if (last > 15) last = 15;
        if (first > last) return 0;
        return static_cast<M>(((1u << (last - first + 1)) - 1u) << first);
    }
    static I half(I a) { return _mm512_srli_epi32(a.v, 1); }
};

HFAO_CORE_END
