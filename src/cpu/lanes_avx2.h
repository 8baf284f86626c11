// AVX2 lanes for the CPU sweep: 8 lines per register, for processors without
// AVX-512. Only the translation unit that includes this is compiled with AVX2
// enabled; the backend picks it at run time. AVX2 has masked loads and gathers but
// no scatter: hull writes go lane by lane.
#pragma once

#include <immintrin.h>
#include <stdint.h>

HFAO_CORE_BEGIN

struct Avx2Lanes {
    static constexpr int kWidth = 8;
    struct M {  // all-ones / all-zeros 32-bit lanes
        __m256 v;
        M() = default;
        M(__m256 x) : v(x) {}
        M(__m256i x) : v(_mm256_castsi256_ps(x)) {}
    };
    struct F {
        __m256 v;
        F() = default;
        F(__m256 x) : v(x) {}
        friend F operator+(F a, F b) { return _mm256_add_ps(a.v, b.v); }
        friend F operator-(F a, F b) { return _mm256_sub_ps(a.v, b.v); }
        friend F operator*(F a, F b) { return _mm256_mul_ps(a.v, b.v); }
        friend F operator/(F a, F b) { return _mm256_div_ps(a.v, b.v); }
        friend F operator-(F a) { return _mm256_xor_ps(a.v, _mm256_set1_ps(-0.0f)); }
        friend M operator>(F a, F b) { return _mm256_cmp_ps(a.v, b.v, _CMP_GT_OQ); }
        friend M operator<(F a, F b) { return _mm256_cmp_ps(a.v, b.v, _CMP_LT_OQ); }
        friend M operator>=(F a, F b) { return _mm256_cmp_ps(a.v, b.v, _CMP_GE_OQ); }
        friend M operator<=(F a, F b) { return _mm256_cmp_ps(a.v, b.v, _CMP_LE_OQ); }
        friend M operator!=(F a, F b) { return _mm256_cmp_ps(a.v, b.v, _CMP_NEQ_UQ); }
    };
    struct I {
        __m256i v;
        I() = default;
        I(__m256i x) : v(x) {}
        friend I operator+(I a, I b) { return _mm256_add_epi32(a.v, b.v); }
        friend I operator-(I a, I b) { return _mm256_sub_epi32(a.v, b.v); }
        friend M operator>(I a, I b) { return _mm256_cmpgt_epi32(a.v, b.v); }
        friend M operator<(I a, I b) { return _mm256_cmpgt_epi32(b.v, a.v); }
        friend M operator>=(I a, I b) { return mask_not(M(_mm256_cmpgt_epi32(b.v, a.v))); }
        friend M operator<=(I a, I b) { return mask_not(M(_mm256_cmpgt_epi32(a.v, b.v))); }
    };

    static F splat(float v) { return _mm256_set1_ps(v); }
    static I splat_int(int32_t v) { return _mm256_set1_epi32(v); }
    static I lane_index() { return _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7); }
    static bool any(M m) { return _mm256_movemask_ps(m.v) != 0; }
    static F select(M m, F a, F b) { return _mm256_blendv_ps(b.v, a.v, m.v); }
    static I select_int(M m, I a, I b) {
        return _mm256_castps_si256(
            _mm256_blendv_ps(_mm256_castsi256_ps(b.v), _mm256_castsi256_ps(a.v), m.v));
    }
    // max/min keep `a` where `b` is NaN, as the scalar ones do.
    static F max(F a, F b) { return select(b > a, b, a); }
    static F min(F a, F b) { return select(b < a, b, a); }
    static F sqrt(F a) { return _mm256_sqrt_ps(a.v); }
    static F abs(F a) { return _mm256_andnot_ps(_mm256_set1_ps(-0.0f), a.v); }
    static F copysign(F a, F b) {
        const __m256 sign = _mm256_set1_ps(-0.0f);
        return _mm256_or_ps(_mm256_andnot_ps(sign, a.v), _mm256_and_ps(sign, b.v));
    }
    static M is_valid(F a) { return _mm256_cmp_ps(a.v, a.v, _CMP_ORD_Q); }
    static M mask_and(M a, M b) { return _mm256_and_ps(a.v, b.v); }
    static M mask_or(M a, M b) { return _mm256_or_ps(a.v, b.v); }
    static M mask_not(M a) {
        return _mm256_xor_ps(a.v, _mm256_castsi256_ps(_mm256_set1_epi32(-1)));
    }
    // Lanes l with first <= l <= last.
    static M lane_range(Index first, Index last) {
        if (first < 0) first = 0;
        if (last > 7) last = 7;
        if (first > last) return _mm256_setzero_ps();
        const __m256i l = lane_index().v;
        return mask_and(M(_mm256_cmpgt_epi32(l, _mm256_set1_epi32(static_cast<int>(first) - 1))),
                        M(_mm256_cmpgt_epi32(_mm256_set1_epi32(static_cast<int>(last) + 1), l)));
    }
    static I half(I a) { return _mm256_srli_epi32(a.v, 1); }

    static __m256i reversed_lanes() { return _mm256_setr_epi32(7, 6, 5, 4, 3, 2, 1, 0); }
    static __m256 reverse(__m256 v) { return _mm256_permutevar8x32_ps(v, reversed_lanes()); }
    // Masked-off lanes are not read, so a group may hang over the edge of a buffer.
    static F load(const float* base, Index step, M m, float fallback) {
        const __m256 fb = _mm256_set1_ps(fallback);
        if (step == 1) {
            const __m256 v = _mm256_maskload_ps(base, _mm256_castps_si256(m.v));
            return _mm256_blendv_ps(fb, v, m.v);
        }
        const __m256 rm = reverse(m.v);
        const __m256 v = reverse(_mm256_maskload_ps(base - 7, _mm256_castps_si256(rm)));
        return _mm256_blendv_ps(fb, v, m.v);
    }
    static void store(float* base, Index step, M m, F v) {
        if (step == 1) return _mm256_maskstore_ps(base, _mm256_castps_si256(m.v), v.v);
        _mm256_maskstore_ps(base - 7, _mm256_castps_si256(reverse(m.v)), reverse(v.v));
    }
    static void add(float* base, Index step, M m, F v) {
        store(base, step, m, load(base, step, m, 0.0f) + v);
    }
    // Hull storage: one array per coordinate, slot j of lane l at 8 j + l.
    struct HullStore {
        float* pos = nullptr;
        float* height = nullptr;
    };
    // Storage for the windowed hull's other parts (hull_window.h): the same here.
    using PoolStore = HullStore;
    // The same slot in every lane: 8 consecutive floats, no gather or scatter.
    static void read_slot(const HullStore& s, Index slot, M m, F* p, F* h) {
        const __m256i mi = _mm256_castps_si256(m.v);
        p->v = _mm256_blendv_ps(p->v, _mm256_maskload_ps(s.pos + slot * 8, mi), m.v);
        h->v = _mm256_blendv_ps(h->v, _mm256_maskload_ps(s.height + slot * 8, mi), m.v);
    }
    static void write_slot(const HullStore& s, Index slot, M m, F p, F h) {
        const __m256i mi = _mm256_castps_si256(m.v);
        _mm256_maskstore_ps(s.pos + slot * 8, mi, p.v);
        _mm256_maskstore_ps(s.height + slot * 8, mi, h.v);
    }
    static __m256i slots(I slot) {
        return _mm256_add_epi32(_mm256_slli_epi32(slot.v, 3), lane_index().v);
    }
    static void read_vertex(const HullStore& s, I slot, M m, F* p, F* h) {
        const __m256i at = slots(slot);
        p->v = _mm256_mask_i32gather_ps(p->v, s.pos, at, m.v, 4);
        h->v = _mm256_mask_i32gather_ps(h->v, s.height, at, m.v, 4);
    }
    static void write_vertex(const HullStore& s, I slot, M m, F p, F h) {
        alignas(32) int32_t at[8];
        alignas(32) float pv[8], hv[8];
        _mm256_store_si256(reinterpret_cast<__m256i*>(at), slots(slot));
        _mm256_store_ps(pv, p.v);
        _mm256_store_ps(hv, h.v);
        for (int bits = _mm256_movemask_ps(m.v); bits; bits &= bits - 1) {
            const int l = __builtin_ctz(bits);
            s.pos[at[l]] = pv[l];
            s.height[at[l]] = hv[l];
        }
    }
    static F shift_in(F v, float first) {
        // [first, v0, ..., v6]
        const __m256 up = _mm256_permutevar8x32_ps(v.v, _mm256_setr_epi32(0, 0, 1, 2, 3, 4, 5, 6));
        return _mm256_blend_ps(up, _mm256_set1_ps(first), 0x01);
    }
    static float last(F v) {
        const __m128 hi = _mm256_extractf128_ps(v.v, 1);
        return _mm_cvtss_f32(_mm_shuffle_ps(hi, hi, 0xFF));
    }
};

HFAO_CORE_END
