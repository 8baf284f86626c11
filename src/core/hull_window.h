// The horizon over a sliding window of a sweep line, exact and amortised O(1) per
// sample plus O(log w) per query: for radius-limited horizons, where an occluder
// must be forgotten once it falls out of reach, which a plain stack cannot do (a
// vertex it popped may become the horizon again).
//
// The line's columns are cut into blocks of `length` columns, the window length.
// The window (the newest sample and the length-1 columns beyond it) then spans the
// part of the current block pushed so far and a nearer part of the previous block:
//   near: the current block's samples, an ordinary HullStack, cleared per block;
//   far:  the previous block's samples still in the window. When a block starts it
//         is built from that block's stored samples, nearest first, logging what
//         each insertion pops; as the window slides, the farthest insertion is
//         undone from the log. Its positions are negated, so that inserting
//         farther samples is an ordinary push.
// The horizon is the steeper of the two tangents (the tangent to a union of point
// sets is the steeper of their tangents).
#pragma once

#include "hd.h"
#include "hull_stack.h"
#include "lanes.h"

HFAO_CORE_BEGIN

template <class L>
struct WindowedHull {
    using F = typename L::F;
    using I = typename L::I;
    using M = typename L::M;
    using Pool = typename L::PoolStore;

    HullStack<L> near;       // the current block's samples
    HullStack<L, Pool> far;  // the previous block's samples in the window (positions negated)
    Pool samples;            // slot c % length: height of column c (NaN: none); once
                             //   `far` is built from it, the number of vertices c's
                             //   insertion popped (-1: not inserted) and the highest
                             //   height of `far` up to c
    Pool popped;             // the log: vertices removed while building `far`, in order
    I logged;                // entries in the log
    F far_peak, far_front;   // the highest height in `far` and its slot 0's pos
    mutable I hint;          // far's tangent slot at the last query (a search cache)
    Index length = 0;        // window length in columns; 0: an empty window
    Index block_top = -1;    // top column of the current block; -1 before the first push

    HFAO_HD void clear() {
        near.clear();
        far.clear();
        logged = L::splat_int(0);
        far_peak = far_front = L::splat(0.0f);
        hint = L::splat_int(0);
        block_top = -1;
    }

    // Adds the sample of column p (one below the previous push, or the first) and
    // drops the column that leaves the window.
    HFAO_HD void push(float p, F z, M valid) {
        if (length <= 0) return;
        const Index c = static_cast<Index>(p);
        const M all = L::lane_range(0, L::kWidth - 1);
        Index slot;           // c % length, counted down from the block's top
        if (block_top < 0) {  // the first block: nothing beyond it yet
            slot = c % length;
            for (Index j = 0; j < length; ++j)
                L::write_slot(samples, j, all, L::splat(-1.0f), L::splat(NAN));
            block_top = c - slot + length - 1;
        } else if (c == block_top - length) {  // a new block
            slot = length - 1;
            rebuild_far(c);
            near.clear();
            block_top = c;
        } else {
            slot = c - (block_top - length + 1);
            undo_farthest(slot);
        }
        L::write_slot(samples, slot, all, L::splat(0.0f), L::select(valid, z, L::splat(NAN)));
        near.push(p, z, valid);
    }

    // Steepest rise per column seen from (p, z), p nearer than the window;
    // kNoHorizon where the window holds no sample or outside `valid`.
    HFAO_HD F horizon_slope(float p, F z, M valid) const {
        if (length <= 0) return L::splat(kNoHorizon);
        const F m = near.horizon_slope(p, z, valid);
        // No vertex of `far` rises more steeply than its highest point would at its
        // nearest (or, below the viewer, at the far end of the previous block):
        // where that does not beat the near part, skip the search (with a long
        // window, nearly everywhere).
        const F P = L::splat(p), rise = far_peak - z;
        const F reach = L::splat(static_cast<float>(block_top + length)) - P;
        const F bound = rise / L::select(rise > L::splat(0.0f), -far_front - P, reach);
        const M search = L::mask_and(L::mask_and(valid, far.size >= L::splat_int(1)), bound > m);
        if (!L::any(search)) return m;
        return L::max(m, far_slope(p, z, search));
    }

  private:
    // `far` from the previous block's columns c+1 .. c+length-1 (column c+length has
    // already left the window), nearest first.
    HFAO_HD void rebuild_far(Index c) {
        const M all = L::lane_range(0, L::kWidth - 1);
        far.clear();
        logged = L::splat_int(0);
        hint = L::splat_int(0);
        F peak = L::splat(-INFINITY);
        for (Index j = 0; j + 1 < length; ++j) {
            F unused = L::splat(0.0f), h = unused;
            L::read_slot(samples, j, all, &unused, &h);
            const M ok = L::is_valid(h);
            F count = L::splat(0.0f);
            far.push(-static_cast<float>(c + 1 + j), h, ok, [&](M lanes, F pos, F height) {
                L::write_vertex(popped, logged, lanes, pos, height);
                logged = L::select_int(lanes, logged + L::splat_int(1), logged);
                count = L::select(lanes, count + L::splat(1.0f), count);
            });
            peak = L::select(ok, L::max(peak, h), peak);
            L::write_slot(samples, j, all, L::select(ok, count, L::splat(-1.0f)), peak);
        }
        far_peak = peak;
        F front_height = L::splat(0.0f);
        L::read_vertex(far.store, L::splat_int(0), L::mask_and(all, far.size >= L::splat_int(1)),
                       &far_front, &front_height);
    }

    // Undoes the insertion into `far` of the column in `slot` (the farthest left).
    HFAO_HD void undo_farthest(Index slot) {
        const M all = L::lane_range(0, L::kWidth - 1);
        F count = L::splat(0.0f), unused = count;
        L::read_slot(samples, slot, all, &count, &unused);
        const M inserted = count >= L::splat(0.0f);
        const I one = L::splat_int(1);
        far.size = L::select_int(inserted, far.size - one, far.size);
        M restore = L::mask_and(inserted, count > L::splat(0.0f));
        while (L::any(restore)) {  // the popped vertices, deepest first
            logged = L::select_int(restore, logged - one, logged);
            F vp = L::splat(0.0f), vh = vp;
            L::read_vertex(popped, logged, restore, &vp, &vh);
            L::write_vertex(far.store, far.size, restore, vp, vh);
            far.size = L::select_int(restore, far.size + one, far.size);
            count = L::select(restore, count - L::splat(1.0f), count);
            restore = L::mask_and(restore, count > L::splat(0.0f));
        }
        // far's register cache serves only its pushes, and the next ones come after
        // a clear: no reload.
        // The highest height of what is left, as the build recorded it.
        far_peak = L::splat(-INFINITY);
        if (slot > 0) L::read_slot(samples, slot - 1, all, &unused, &far_peak);
    }

    // Is far's slot i+1 above the ray from (P, z) through slot i (0 <= i < size-1)?
    HFAO_HD M rises(I i, F P, F z, M m) const {
        F q0 = L::splat(0.0f), h0 = q0, q1 = q0, h1 = q0;
        L::read_vertex(far.store, i, m, &q0, &h0);
        L::read_vertex(far.store, i + L::splat_int(1), m, &q1, &h1);
        // Positions are negated: -q - P is the distance.
        return L::mask_and(m, (h1 - z) * (-q0 - P) > (h0 - z) * (-q1 - P));
    }

    // Tangent to `far` from (p, z). Its slots run nearest first, and along an upper
    // hull seen from outside the slopes rise, then fall. The turn moves little from
    // one column to the next, so each lane starts from its last one (`hint`),
    // gallops towards the turn and bisects the bracket: O(log of the move).
    HFAO_HD F far_slope(float p, F z, M valid) const {
        const F P = L::splat(p);
        const I one = L::splat_int(1);
        const M any_vertex = L::mask_and(valid, far.size >= one);
        const I last = far.size - one;
        // The bracket: rises() holds at lo (or lo = -1) and fails at hi (or hi = last).
        const I start = L::select_int(hint > last, last, hint);
        const M up = rises(start, P, z, L::mask_and(any_vertex, start < last));
        I lo = L::select_int(up, start, L::splat_int(-1));
        I hi = L::select_int(up, last, start);
        I step = one;
        for (M gallop = up; L::any(gallop); step = step + step) {  // towards the far end
            const I probe = lo + step;
            const M inside = L::mask_and(gallop, probe < last);
            const M r = rises(probe, P, z, inside);
            lo = L::select_int(r, probe, lo);
            hi = L::select_int(L::mask_and(inside, L::mask_not(r)), probe, hi);
            gallop = r;
        }
        step = one;
        M gallop = L::mask_and(any_vertex, L::mask_not(up));
        for (; L::any(gallop); step = step + step) {  // towards the nearest vertex
            const I probe = hi - step;
            const M inside = L::mask_and(gallop, probe >= L::splat_int(0));
            const M r = rises(probe, P, z, inside);
            lo = L::select_int(r, probe, lo);
            hi = L::select_int(L::mask_and(inside, L::mask_not(r)), probe, hi);
            gallop = L::mask_and(inside, L::mask_not(r));
        }
        for (M active = L::mask_and(any_vertex, lo + one < hi); L::any(active);
             active = L::mask_and(active, lo + one < hi)) {
            const I mid = L::half(lo + hi);  // lo + hi >= 0 here
            const M r = rises(mid, P, z, active);
            lo = L::select_int(r, mid, lo);
            hi = L::select_int(L::mask_and(active, L::mask_not(r)), mid, hi);
        }
        hint = L::select_int(any_vertex, hi, hint);
        F q = L::splat(0.0f), h = q;
        L::read_vertex(far.store, hi, any_vertex, &q, &h);
        return L::select(any_vertex, (h - z) / (-q - P), L::splat(kNoHorizon));
    }
};

HFAO_CORE_END
