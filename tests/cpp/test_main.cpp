#include <gtest/gtest.h>

#include <Eigen/Core>

#include "alloc_counter.hpp"

extern "C" {
void* __libc_malloc(std::size_t);
void* __libc_calloc(std::size_t, std::size_t);
void* __libc_realloc(void*, std::size_t);
void* __libc_memalign(std::size_t, std::size_t);
}

namespace densort::test {
std::atomic<long> g_alloc_count{0};
std::atomic<bool> g_alloc_armed{false};
}  // namespace densort::test

using densort::test::g_alloc_armed;
using densort::test::g_alloc_count;

extern "C" {
void* malloc(std::size_t n) {
  if (g_alloc_armed.load(std::memory_order_relaxed)) g_alloc_count.fetch_add(1, std::memory_order_relaxed);
  return __libc_malloc(n);
}
void* calloc(std::size_t a, std::size_t b) {
  if (g_alloc_armed.load(std::memory_order_relaxed)) g_alloc_count.fetch_add(1, std::memory_order_relaxed);
  return __libc_calloc(a, b);
}
void* realloc(void* p, std::size_t n) {
  if (g_alloc_armed.load(std::memory_order_relaxed)) g_alloc_count.fetch_add(1, std::memory_order_relaxed);
  return __libc_realloc(p, n);
}
void* memalign(std::size_t a, std::size_t n) {
  if (g_alloc_armed.load(std::memory_order_relaxed)) g_alloc_count.fetch_add(1, std::memory_order_relaxed);
  return __libc_memalign(a, n);
}
int posix_memalign(void** out, std::size_t a, std::size_t n) {
  if (g_alloc_armed.load(std::memory_order_relaxed)) g_alloc_count.fetch_add(1, std::memory_order_relaxed);
  *out = __libc_memalign(a, n);
  return *out ? 0 : 12;
}
void* aligned_alloc(std::size_t a, std::size_t n) {
  if (g_alloc_armed.load(std::memory_order_relaxed)) g_alloc_count.fetch_add(1, std::memory_order_relaxed);
  return __libc_memalign(a, n);
}
}

TEST(AllocationCounter, DetectsAnAllocation) {
  // The hook itself must work, or every "allocates nothing" test is void.
  densort::test::AllocationCounter c;
  int* volatile p = new int[16];
  delete[] p;
  Eigen::VectorXd v = Eigen::VectorXd::Zero(100);  // Eigen's aligned_malloc
  EXPECT_GT(v.size(), 0);
  EXPECT_GE(c.count(), 2);
}

int main(int argc, char** argv) {
  ::testing::InitGoogleTest(&argc, argv);
  return RUN_ALL_TESTS();
}
