// CUDA lanes: one line per thread, as ScalarLanes, but sums are added atomically
// (directions run concurrently) and each hull lives in two tiers: its first
// kSharedSlots vertices in shared memory, the rest in global memory, where a warp's
// stacks are interleaved so that threads reading the same depth share a
// transaction. No vertex is ever dropped.
#pragma once

#include "../core/lanes.h"

HFAO_CORE_BEGIN

struct CudaLanes : ScalarLanes {
    static constexpr int kWarp = 32;
    static constexpr int kSharedSlots = 16;

    static __device__ __forceinline__ void add(float* base, int64_t, M m, F v) {
        if (m) atomicAdd(base, v);
    }

    // A vertex is one float2 (pos, height): one 8-byte access a vertex.
    struct HullStore {
        float2* shared = nullptr;  // this thread's slot 0; slot j at j * shared_stride
        int shared_stride = 0;     // threads of the block
        float2* global = nullptr;  // this thread's slot kSharedSlots, a warp interleaved
    };
    // A branch, not a select of pointers: each tier keeps its own address space
    // (shared loads, not generic ones).
    static __device__ __forceinline__ void read_vertex(const HullStore& s, I slot, M m, F* p,
                                                       F* h) {
        if (!m) return;
        const float2 v = slot < kSharedSlots
                             ? s.shared[slot * s.shared_stride]
                             : s.global[static_cast<int64_t>(slot - kSharedSlots) * kWarp];
        *p = v.x;
        *h = v.y;
    }
    static __device__ __forceinline__ void write_vertex(const HullStore& s, I slot, M m, F p, F h) {
        if (!m) return;
        if (slot < kSharedSlots)
            s.shared[slot * s.shared_stride] = make_float2(p, h);
        else
            s.global[static_cast<int64_t>(slot - kSharedSlots) * kWarp] = make_float2(p, h);
    }

    // The windowed hull's other parts (hull_window.h) live in global memory alone,
    // a warp interleaved: slot j at global + j * kWarp.
    struct PoolStore {
        float2* global = nullptr;
    };
    static __device__ __forceinline__ void read_vertex(const PoolStore& s, I slot, M m, F* p,
                                                       F* h) {
        if (!m) return;
        const float2 v = s.global[static_cast<int64_t>(slot) * kWarp];
        *p = v.x;
        *h = v.y;
    }
    static __device__ __forceinline__ void write_vertex(const PoolStore& s, I slot, M m, F p, F h) {
        if (m) s.global[static_cast<int64_t>(slot) * kWarp] = make_float2(p, h);
    }
    static __device__ __forceinline__ void read_slot(const PoolStore& s, Index slot, M m, F* p,
                                                     F* h) {
        read_vertex(s, static_cast<I>(slot), m, p, h);
    }
    static __device__ __forceinline__ void write_slot(const PoolStore& s, Index slot, M m, F p,
                                                      F h) {
        write_vertex(s, static_cast<I>(slot), m, p, h);
    }
};

HFAO_CORE_END
