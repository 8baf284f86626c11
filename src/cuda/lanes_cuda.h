// CUDA lanes: one line per thread, as ScalarLanes, but sums are added atomically
// (directions run concurrently) and each hull lives in two tiers: its first
// kSharedSlots vertices in shared memory, the rest in
// global memory, where a warp's stacks are interleaved so that threads reading the
// same depth share a transaction. No vertex is ever dropped.
#pragma once

#include "../core/lanes.h"

HFAO_CORE_BEGIN

struct CudaLanes : ScalarLanes {
    static constexpr int kWarp = 32;
    static constexpr int kSharedSlots = 16;

    static __device__ __forceinline__ void add(float* base, int64_t, M m, F v) {
        if (m) atomicAdd(base, v);
    }

    struct HullStore {
        float* shared = nullptr;    // this thread's slot 0 (pos); slot j at j * shared_stride
        int shared_stride = 0;      // threads of the block (height follows pos a tier later)
        float* global = nullptr;    // this thread's slot kSharedSlots (pos), a warp interleaved
        int64_t global_height = 0;  // offset from a pos to its height in global memory
    };
    static __device__ __forceinline__ float* vertex(const HullStore& s, I slot) {
        return slot < kSharedSlots ? s.shared + slot * s.shared_stride
                                   : s.global + static_cast<int64_t>(slot - kSharedSlots) * kWarp;
    }
    static __device__ __forceinline__ int64_t height_offset(const HullStore& s, I slot) {
        return slot < kSharedSlots ? static_cast<int64_t>(kSharedSlots) * s.shared_stride
                                   : s.global_height;
    }
    static __device__ __forceinline__ void read_vertex(const HullStore& s, I slot, M m, F* p,
                                                       F* h) {
        if (m) {
            const float* v = vertex(s, slot);
            *p = v[0];
            *h = v[height_offset(s, slot)];
        }
    }
    static __device__ __forceinline__ void write_vertex(const HullStore& s, I slot, M m, F p, F h) {
        if (m) {
            float* v = vertex(s, slot);
            v[0] = p;
            v[height_offset(s, slot)] = h;
        }
    }

    // The windowed hull's other parts (hull_window.h) live in global memory alone,
    // a warp interleaved: slot j at global + j * kWarp.
    struct PoolStore {
        float* global = nullptr;
        int64_t height_offset = 0;
    };
    static __device__ __forceinline__ void read_vertex(const PoolStore& s, I slot, M m, F* p,
                                                       F* h) {
        if (m) {
            const float* v = s.global + static_cast<int64_t>(slot) * kWarp;
            *p = v[0];
            *h = v[s.height_offset];
        }
    }
    static __device__ __forceinline__ void write_vertex(const PoolStore& s, I slot, M m, F p, F h) {
        if (m) {
            float* v = s.global + static_cast<int64_t>(slot) * kWarp;
            v[0] = p;
            v[s.height_offset] = h;
        }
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
