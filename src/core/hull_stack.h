// The upper convex hull of the samples ahead of a sweep line, kept as a stack, and
// the tangent query that finds the horizon of any point behind it. Written against
// the Lanes interface (lanes.h): one line per lane.
//
// Based on: the convex-hull line sweep of Stewart, "Fast horizon computation at all
// points of a terrain with visibility and shading applications" (IEEE TVCG 1998),
// and Timonen & Westerholm, "Scalable height field self-shadowing" (Eurographics 2010).
#pragma once

#include "hd.h"
#include "lanes.h"

HFAO_CORE_BEGIN

// Vertices are stored farthest first: slot 0 holds the farthest sample, size-1 the
// nearest; where slot j of each lane lives is the lanes' business (L::HullStore,
// L::read_vertex, L::write_vertex). Positions are major-axis texel indices,
// heights are in height units. Each lane needs room for every sample its line
// pushes: the stack never drops a vertex. The two nearest vertices are also kept
// in registers, where most pushes and queries end.
template <class L, class Store = typename L::HullStore>
struct HullStack {
    using F = typename L::F;
    using I = typename L::I;
    using M = typename L::M;

    Store store;
    I size;
    F top_pos, top_height;    // vertex size-1, when size >= 1
    F next_pos, next_height;  // vertex size-2, when size >= 2

    // Is (p_far, h_far) above the ray from (P, z) through (p_near, h_near)?
    // Cross-multiplied: no division.
    static HFAO_HD M above_ray(F P, F z, F p_near, F h_near, F p_far, F h_far) {
        return (h_far - z) * (p_near - P) > (h_near - z) * (p_far - P);
    }

    HFAO_HD void clear() {
        size = L::splat_int(0);
        top_pos = top_height = next_pos = next_height = L::splat(0.0f);
    }

    // Adds a sample nearer than every vertex (p < top_pos) in the lanes of `valid`,
    // after removing the vertices it hides: B is hidden from C when
    // slope(C,B) <= slope(C,A), A being the vertex beyond B. Cross-multiplied, so no
    // division; amortised O(1) per sample.
    HFAO_HD void push(float p, F z, M valid) {
        push(p, z, valid, [](M, F, F) {});
    }
    // The same, calling on_popped(lanes, pos, height) with each vertex it removes.
    template <class OnPopped>
    HFAO_HD void push(float p, F z, M valid, OnPopped&& on_popped) {
        const F P = L::splat(p);
        const I two = L::splat_int(2), one = L::splat_int(1);
        for (;;) {
            const M keep = above_ray(P, z, next_pos, next_height, top_pos, top_height);
            const M pop = L::mask_and(L::mask_and(valid, size >= two), L::mask_not(keep));
            if (!L::any(pop)) break;
            on_popped(pop, top_pos, top_height);
            size = L::select_int(pop, size - one, size);
            top_pos = L::select(pop, next_pos, top_pos);
            top_height = L::select(pop, next_height, top_height);
            const M refill = L::mask_and(pop, size >= two);
            L::read_vertex(store, size - two, refill, &next_pos, &next_height);
        }
        L::write_vertex(store, size, valid, P, z);
        next_pos = L::select(valid, top_pos, next_pos);
        next_height = L::select(valid, top_height, next_height);
        top_pos = L::select(valid, P, top_pos);
        top_height = L::select(valid, z, top_height);
        size = L::select_int(valid, size + one, size);
    }

    // Seen from (p, z): is vertex i-1 above the ray through vertex i (i >= 1)?
    HFAO_HD M farther_is_higher(I i, float p, F z, M m) const {
        const F P = L::splat(p);
        F pi = L::splat(0.0f), zi = pi, pj = pi, zj = pi;
        L::read_vertex(store, i, m, &pi, &zi);
        L::read_vertex(store, i - L::splat_int(1), m, &pj, &zj);
        return L::mask_and(m, above_ray(P, z, pi, zi, pj, zj));
    }

    // Steepest rise per major step seen from (p, z), p nearer than every vertex;
    // kNoHorizon where the hull is empty or outside `valid`. Slopes along an upper
    // hull seen from outside are unimodal, and the horizon is usually within a few
    // vertices of the nearest: each lane walks from the top one vertex at a time
    // (one new vertex read a step) for kWalk steps, then gallops and bisects:
    // O(log d) for d vertices skipped.
    static constexpr int kWalk = 3;
    HFAO_HD F horizon_slope(float p, F z, M valid) const {
        const F P = L::splat(p);
        const I zero = L::splat_int(0), one = L::splat_int(1), two = L::splat_int(2);
        // Vertex size-2 beats the top: the lanes that must search deeper.
        const M beyond_top =
            L::mask_and(L::mask_and(valid, size >= two),
                        above_ray(P, z, top_pos, top_height, next_pos, next_height));
        const M any_vertex = L::mask_and(valid, size >= one);
        if (!L::any(beyond_top))
            return L::select(any_vertex, (top_height - z) / (top_pos - P), L::splat(kNoHorizon));

        // Walk: `known` is the best vertex so far, (known_pos, known_height); in the
        // lanes `deeper`, vertex known-1 may still beat it (not tested yet).
        I known = L::select_int(beyond_top, size - two, size - one);
        F known_pos = L::select(beyond_top, next_pos, top_pos);
        F known_height = L::select(beyond_top, next_height, top_height);
        M deeper = beyond_top;
        for (int i = 0; i < kWalk && L::any(deeper); ++i) {
            const M inside = L::mask_and(deeper, known > zero);
            F pp = L::splat(0.0f), hp = pp;
            L::read_vertex(store, known - one, inside, &pp, &hp);
            const M higher = L::mask_and(inside, above_ray(P, z, known_pos, known_height, pp, hp));
            known = L::select_int(higher, known - one, known);
            known_pos = L::select(higher, pp, known_pos);
            known_height = L::select(higher, hp, known_height);
            deeper = higher;
        }
        if (L::any(deeper)) {
            // Gallop from the last vertex passed, for which farther_is_higher holds;
            // probe known-1, known-3, known-7, ...
            known = L::select_int(deeper, known + one, known);
            I step = one, lo = zero;
            M gallop = deeper;
            while (L::any(gallop)) {
                const I probe = known - step;
                const M inside = L::mask_and(gallop, probe > zero);
                const M higher = farther_is_higher(probe, p, z, inside);
                lo = L::select_int(L::mask_and(inside, L::mask_not(higher)), probe, lo);
                known = L::select_int(higher, probe, known);
                step = L::select_int(higher, step + step, step);
                gallop = higher;
            }
            // Bisect [lo, known-1] for the last vertex that no farther one beats.
            I hi = known - one;
            M bisect = L::mask_and(deeper, lo < hi);
            while (L::any(bisect)) {
                const I mid = L::half(lo + hi + one);
                const M higher = farther_is_higher(mid, p, z, bisect);
                hi = L::select_int(higher, mid - one, hi);
                lo = L::select_int(L::mask_and(bisect, L::mask_not(higher)), mid, lo);
                bisect = L::mask_and(bisect, lo < hi);
            }
            L::read_vertex(store, lo, deeper, &known_pos, &known_height);
        }
        return L::select(any_vertex, (known_height - z) / (known_pos - P), L::splat(kNoHorizon));
    }
};

HFAO_CORE_END
