#pragma once
// What the fuzz targets share: the source tree's scenario folder (seeds name its scenarios), and a
// pool for MuJoCo's large work buffers.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <map>
#include <string>
#include <unordered_map>

#include <mujoco/mujoco.h>

#include "core/dynamics/mujoco_support.h"

#include "test_paths.h"

namespace insat::fuzz {
inline std::string SourceDir() { return test::SourceDir().string(); }
inline std::string ScenarioDir() { return (test::SourceDir() / "configs" / "scenarios").string(); }

/// MuJoCo's allocations (mju_malloc: the buffers of every mjModel and mjData) of 1 MiB and more
/// come from a pool of blocks kept for reuse (at most 256 MiB of free ones) instead of from ASan's
/// allocator. Every compile of a scenario and every mjData asks for ~11 MiB (the default nstack of
/// these models is ~1.28 M numbers, about 5·njmax² with njmax 500), which ASan maps afresh and
/// MuJoCo zeroes: with the pool fuzz_scenario_xml ran 3000 executions in 6.4 s instead of 16 s (same
/// corpus and seed, this VM). Smaller blocks still go to ASan. What this gives up: a use after free
/// of such a buffer is not reported (the block stays allocated in the pool); an overflow inside one
/// never was (MuJoCo carves a buffer itself). A leak is still reported: the pool keeps the blocks in
/// use under masked addresses, which LeakSanitizer's scan does not take for pointers.
/// Single-threaded, as libFuzzer runs a target.
class MujocoBlockPool {
 public:
  static void Install() {
    InstallMujocoErrorHandlers();  // first: it installs core's allocator, which this one replaces
    mju_user_malloc = &Allocate;
    mju_user_free = &Free;
  }

 private:
  static constexpr std::size_t kPooledBytes = 1u << 20;
  static constexpr std::size_t kKeptBytes = 256u << 20;  // free blocks kept at most (then freed)
  // A kept block of at least `size` and at most 1.25 `size` bytes, else a new one.
  static void* Allocate(std::size_t size) {
    if (!ChargeMujocoAllocation(size)) return nullptr;  // a compile's budget, as core's allocator does
    if (size < kPooledBytes) {
      void* small = std::aligned_alloc(64, RoundUp(size));
      TrackMujocoBlock(small, true);
      return small;
    }
    auto& free_blocks = FreeBlocks();
    auto it = free_blocks.lower_bound(size);
    void* p = nullptr;
    std::size_t capacity = RoundUp(size);
    if (it != free_blocks.end() && it->first <= size + size / 4) {
      capacity = it->first;
      p = it->second;
      free_blocks.erase(it);
      kept_bytes_ -= capacity;
    } else {
      p = std::aligned_alloc(64, capacity);
    }
    if (p) Pooled()[Mask(p)] = capacity;
    TrackMujocoBlock(p, true);
    return p;
  }
  static void Free(void* p) {
    TrackMujocoBlock(p, false);
    auto& pooled = Pooled();
    auto it = pooled.find(Mask(p));
    if (it == pooled.end()) return std::free(p);
    auto& free_blocks = FreeBlocks();
    free_blocks.emplace(it->second, p);
    kept_bytes_ += it->second;
    pooled.erase(it);
    while (kept_bytes_ > kKeptBytes) {  // the smallest kept blocks go first
      kept_bytes_ -= free_blocks.begin()->first;
      std::free(free_blocks.begin()->second);
      free_blocks.erase(free_blocks.begin());
    }
  }
  static inline std::size_t kept_bytes_ = 0;
  static std::uintptr_t Mask(void* p) { return reinterpret_cast<std::uintptr_t>(p) ^ 0x5a5a5a5a5a5a5a5aULL; }
  static std::size_t RoundUp(std::size_t size) { return (size + 63) / 64 * 64; }
  static std::multimap<std::size_t, void*>& FreeBlocks() {
    static auto* blocks = new std::multimap<std::size_t, void*>();  // never destroyed: the pool outlives exit
    return *blocks;
  }
  static std::unordered_map<std::uintptr_t, std::size_t>& Pooled() {  // in use, by masked address
    static auto* pooled = new std::unordered_map<std::uintptr_t, std::size_t>();
    return *pooled;
  }
};

/// Installs the pool once (a target calls it first thing in every input).
inline void UseMujocoBlockPool() {
  static const bool installed = (MujocoBlockPool::Install(), true);
  (void)installed;
}
}  // namespace insat::fuzz
