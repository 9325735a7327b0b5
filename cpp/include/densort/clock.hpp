// densort/clock.hpp — the wall clock of a periodic real-time loop, and the
// real-time settings of its thread. Used by densort::Loop (the engine) and by
// densort-rc7m-emu (the RC7M side), so both keep time the same way.
//
// Deadlines are absolute (CLOCK_MONOTONIC, clock_nanosleep(TIMER_ABSTIME)): a
// late wake-up does not push the next deadline back (no drift). After a stall
// longer than one period (the non-RT kernel or the VM held the thread) the
// deadlines are re-anchored at the present instead of bursting through the
// missed ones; the periods skipped are counted.
#pragma once

#include <time.h>

#include <cstdint>
#include <string>

namespace densort {

/// CLOCK_MONOTONIC now [us].
double monotonic_us() noexcept;

/// Absolute periodic deadlines. Nothing here allocates, locks or logs.
class Deadlines {
 public:
  explicit Deadlines(double period_s) noexcept;
  /// Start counting from now (the first deadline is one period ahead).
  void reset() noexcept;
  /// Move the deadline one period on.
  void advance() noexcept;
  /// Sleep until the deadline.
  void sleep() const noexcept;
  /// Nanoseconds left until the deadline (<= 0: due).
  long left_ns() const noexcept;
  /// After waking at the deadline: the lateness [us]; when it exceeds one
  /// period the deadlines are re-anchored at now and the whole periods lost
  /// are returned in `missed`.
  double settle(std::int64_t& missed) noexcept;
  const timespec& deadline() const noexcept { return next_; }
  long period_ns() const noexcept { return period_ns_; }

 private:
  long period_ns_;
  timespec next_{};
};

/// mlockall(MCL_CURRENT | MCL_FUTURE) first, under normal scheduling
/// (populating every page takes milliseconds in the kernel, and at SCHED_FIFO
/// it would shut out whatever shares the CPU), then SCHED_FIFO `priority` for
/// the calling thread. Returns "" when both are in effect, else what was
/// refused ("SCHED_FIFO refused", "mlockall refused", or both).
std::string enter_realtime(int priority = 80);

/// The two halves of enter_realtime(), for a caller that locks memory early
/// (the Loop's constructor: before the drive is activated, so that populating
/// the pages does not delay the first cycle) and enters SCHED_FIFO on the RT
/// thread itself. Each returns true when it took effect.
bool lock_memory() noexcept;
bool enter_fifo(int priority = 80) noexcept;
/// What realtime refusal text enter_realtime() gives for these two results.
std::string realtime_refusal_text(bool locked, bool fifo);

}  // namespace densort
