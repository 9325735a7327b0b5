// Counting allocator hook for the real-time tests: glibc lets an executable
// interpose malloc/calloc/realloc/free, so every heap allocation — operator new
// and Eigen's aligned_malloc alike — goes through the counter while armed.
#pragma once

#include <atomic>
#include <cstddef>

namespace densort::test {

extern std::atomic<long> g_alloc_count;
extern std::atomic<bool> g_alloc_armed;

/// Counts allocations made on any thread while alive.
struct AllocationCounter {
  long start;
  AllocationCounter() : start(g_alloc_count.load()) { g_alloc_armed = true; }
  ~AllocationCounter() { g_alloc_armed = false; }
  long count() const { return g_alloc_count.load() - start; }
};

}  // namespace densort::test
