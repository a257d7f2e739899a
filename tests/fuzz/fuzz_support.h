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

#include "test_paths.h"

namespace insat::fuzz {
inline std::string SourceDir() { return test::SourceDir().string(); }
inline std::string ScenarioDir() { return (test::SourceDir() / "configs" / "scenarios").string(); }

/// MuJoCo's allocations (mju_malloc: the buffers of every mjModel and mjData) of 1 MiB and more
/// come from a pool of blocks kept for reuse instead of from ASan's allocator. Every compile of a
/// scenario and every mjData asks for ~11 MiB (the default nstack of these models is ~1.28 M
/// numbers: 5·njmax², njmax 500), which ASan maps afresh and MuJoCo zeroes: 82 % of fuzz_scenario_xml's
/// and 75 % of fuzz_task_t's time went to those page faults and that memset (perf, this VM), ~60–250
/// executions/s. Smaller blocks still go to ASan. What this gives up: a use after free of such a
/// buffer is not reported (the block stays allocated in the pool); overflows of one were never seen
/// (a buffer is one allocation that MuJoCo carves itself). A leak is still reported: the pool keeps
/// the blocks in use under masked addresses, which LeakSanitizer's scan does not take for pointers.
/// Single-threaded, as libFuzzer runs a target.
class MujocoBlockPool {
 public:
  static void Install() {
    mju_user_malloc = &Allocate;
    mju_user_free = &Free;
  }

 private:
  static constexpr std::size_t kPooledBytes = 1u << 20;
  static void* Allocate(std::size_t size) {
    if (size < kPooledBytes) return std::aligned_alloc(64, RoundUp(size));
    auto& free_blocks = FreeBlocks();
    auto it = free_blocks.find(size);
    void* p = nullptr;
    if (it != free_blocks.end()) {
      p = it->second;
      free_blocks.erase(it);
    } else {
      p = std::aligned_alloc(64, RoundUp(size));
    }
    if (p) Pooled()[Mask(p)] = size;
    return p;
  }
  static void Free(void* p) {
    auto& pooled = Pooled();
    auto it = pooled.find(Mask(p));
    if (it == pooled.end()) return std::free(p);
    FreeBlocks().emplace(it->second, p);
    pooled.erase(it);
  }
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
