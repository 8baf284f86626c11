// The upper convex hull of the samples ahead of a sweep line, kept as a stack, and
// the tangent query that finds the horizon of any point behind it.
//
// Based on: the convex-hull line sweep of Stewart, "Fast horizon computation at all
// points of a terrain with visibility and shading applications" (IEEE TVCG 1998),
// and Timonen & Westerholm, "Scalable height field self-shadowing" (Eurographics 2010).
#pragma once

#include "hd.h"

namespace hfao {

// Vertices are stored farthest first: index 0 is the farthest sample, `size-1` the
// nearest. Positions are major-axis texel indices, heights are in height units.
// `capacity` must be at least the number of samples pushed: the stack never drops
// a vertex, so a line of n samples needs room for n.
struct HullStack {
    float* pos = nullptr;
    float* height = nullptr;
    int size = 0;
    int capacity = 0;

    HFAO_HD void clear() { size = 0; }

    // Adds a sample nearer than every vertex (pos < pos[size-1]) and removes the
    // vertices it hides: B is hidden from C when slope(C,B) <= slope(C,A), A being the
    // vertex beyond B. Cross-multiplied, so no division; amortised O(1).
    HFAO_HD void push(float p, float z) {
        int n = size;
        while (n >= 2) {
            const float da_b = pos[n - 1] - p, dz_b = height[n - 1] - z;
            const float da_a = pos[n - 2] - p, dz_a = height[n - 2] - z;
            if (dz_b * da_a > dz_a * da_b) break;
            --n;
        }
        pos[n] = p;
        height[n] = z;
        size = n + 1;
    }

    // True when, seen from (p, z), vertex i-1 lies above the ray through vertex i.
    HFAO_HD bool farther_is_higher(int i, float p, float z) const {
        const float da_i = pos[i] - p, dz_i = height[i] - z;
        const float da_j = pos[i - 1] - p, dz_j = height[i - 1] - z;
        return dz_j * da_i > dz_i * da_j;
    }

    // Index of the vertex of steepest slope seen from (p, z), where p is nearer than
    // every vertex; -1 when the hull is empty. Slopes along an upper hull seen from
    // outside are unimodal, so the search gallops from the nearest vertex (the
    // horizon is usually close) and then bisects: O(log d), d the vertices skipped.
    HFAO_HD int tangent(float p, float z) const {
        const int top = size - 1;
        if (top <= 0 || !farther_is_higher(top, p, z)) return top;
        int known_higher = top;  // farther_is_higher(known_higher) holds
        int step = 1;
        int lo = 0;
        for (;;) {
            const int probe = known_higher - step;
            if (probe <= 0) break;
            if (!farther_is_higher(probe, p, z)) {
                lo = probe;
                break;
            }
            known_higher = probe;
            step *= 2;
        }
        int hi = known_higher - 1;  // the answer lies in [lo, hi]
        while (lo < hi) {
            const int mid = (lo + hi + 1) / 2;
            if (farther_is_higher(mid, p, z))
                hi = mid - 1;
            else
                lo = mid;
        }
        return lo;
    }

    // Steepest rise per major step seen from (p, z); -inf when the hull is empty.
    HFAO_HD float horizon_slope(float p, float z) const {
        const int i = tangent(p, z);
        if (i < 0) return kNoHorizon;
        return (height[i] - z) / (pos[i] - p);
    }
};

}  // namespace hfao
