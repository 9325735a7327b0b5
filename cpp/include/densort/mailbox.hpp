// densort/mailbox.hpp — lock-free hand-off between the I/O and RT threads.
//
// TripleBuffer<T>: latest-value mailbox, one writer, one reader, wait-free on
//   both sides (three slots and an atomic index exchange; no torn reads, no
//   locks). A newer value supersedes an unread older one — right for setpoints
//   and gains, whose newest value is the one that matters.
// SpscQueue<T, N>: bounded FIFO, one producer, one consumer, wait-free; a full
//   queue refuses the push (the caller reports it). Used for commands (never
//   overwritten) and for the status samples RT -> I/O.
// T must be trivially copyable. Both are RT-safe: no allocation after
// construction, no system calls.
#pragma once

#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <type_traits>

namespace densort {

template <class T>
class TripleBuffer {
  static_assert(std::is_trivially_copyable_v<T>, "TripleBuffer needs a trivially copyable T");

 public:
  /// Writer side: publish a new value.
  void write(const T& v) noexcept {
    buf_[back_] = v;
    // Swap back with middle, marking middle fresh (bit 2).
    const std::uint8_t old = middle_.exchange(static_cast<std::uint8_t>(back_ | kFresh), std::memory_order_acq_rel);
    back_ = old & kIndex;
  }
  /// Reader side: true and the newest value if one arrived since the last read.
  bool read(T& out) noexcept {
    if (!(middle_.load(std::memory_order_acquire) & kFresh)) return false;
    const std::uint8_t old = middle_.exchange(front_, std::memory_order_acq_rel);
    front_ = old & kIndex;
    out = buf_[front_];
    return true;
  }

 private:
  static constexpr std::uint8_t kFresh = 4, kIndex = 3;
  std::array<T, 3> buf_{};
  std::uint8_t back_ = 0, front_ = 1;
  std::atomic<std::uint8_t> middle_{2};
};

template <class T, std::size_t N>
class SpscQueue {
  static_assert(std::is_trivially_copyable_v<T>, "SpscQueue needs a trivially copyable T");
  static_assert((N & (N - 1)) == 0, "N must be a power of two");

 public:
  bool push(const T& v) noexcept {
    const std::size_t h = head_.load(std::memory_order_relaxed);
    if (h - tail_.load(std::memory_order_acquire) >= N) return false;
    buf_[h & (N - 1)] = v;
    head_.store(h + 1, std::memory_order_release);
    return true;
  }
  bool pop(T& out) noexcept {
    const std::size_t t = tail_.load(std::memory_order_relaxed);
    if (t == head_.load(std::memory_order_acquire)) return false;
    out = buf_[t & (N - 1)];
    tail_.store(t + 1, std::memory_order_release);
    return true;
  }
  std::size_t size() const noexcept {
    return head_.load(std::memory_order_acquire) - tail_.load(std::memory_order_acquire);
  }

 private:
  std::array<T, N> buf_{};
  alignas(64) std::atomic<std::size_t> head_{0};
  alignas(64) std::atomic<std::size_t> tail_{0};
};

}  // namespace densort
