// densort/loop.hpp — the engine's real-time loop, as a library object
// (densort-engine's main only wires flags and LCM to it; the in-process
// Python engine's wall clock runs the same object).
//
// One iteration: run_paced_cycle (densort/pacer.hpp): wait for the pacer (wall,
// drive or virtual clock), then Engine::step() (the cycle's order:
// densort/engine.hpp) and its timing. With `realtime` the loop's thread locks
// memory and runs SCHED_FIFO 80 where permitted. Nothing in an iteration
// allocates, locks or logs.
#pragma once

#include <atomic>
#include <cstdint>
#include <string>
#include <thread>

#include "densort/engine.hpp"
#include "densort/pacer.hpp"

namespace densort {

struct LoopOptions {
  ClockKind clock = ClockKind::kWall;  ///< kDrive is chosen automatically when the drive is clocked
  double max_rate_hz = 0.0;            ///< virtual clock: at most this many cycles per wall second (0: unlimited)
  std::int64_t max_cycles = -1;        ///< stop after this many cycles (-1: until stop())
  bool realtime = false;               ///< mlockall + SCHED_FIFO 80 where permitted
  int stop_cycles = 20;                ///< after stop(): cycles to latch the safe state and publish it
};

class Loop {
 public:
  /// The engine must outlive the loop. Throws ConfigError (a
  /// std::invalid_argument) for a virtual clock on a drive that paces itself
  /// (the stream drive).
  Loop(Engine& engine, LoopOptions opt);
  ~Loop();
  Loop(const Loop&) = delete;
  Loop& operator=(const Loop&) = delete;

  /// Run on the calling thread until stop() and its stop_cycles, or max_cycles.
  void run() noexcept;
  /// Run on a thread of its own.
  void start();
  /// The safe stop: Engine::request_stop() (FAULT 25, final), then
  /// stop_cycles more cycles. Async-signal-safe (an atomic store).
  void stop() noexcept { stop_flag_.store(true, std::memory_order_relaxed); }
  void join();
  bool done() const noexcept { return done_.load(); }

  /// Deadlines skipped after stalls (wall clock).
  std::int64_t missed() const noexcept { return missed_.load(std::memory_order_relaxed); }
  /// SCHED_FIFO and mlockall both in effect (known once realtime_known()).
  bool realtime_in_effect() const noexcept { return realtime_ok_.load(); }
  /// The loop has applied (or been refused) its real-time settings.
  bool realtime_known() const noexcept { return realtime_known_.load(std::memory_order_acquire); }
  /// Why realtime is not in effect ("" if it is, or was not asked for); read after realtime_known().
  const std::string& realtime_refusal() const noexcept { return realtime_why_; }
  ClockKind clock() const noexcept { return opt_.clock; }

 private:
  Engine& engine_;
  LoopOptions opt_;
  std::atomic<bool> stop_flag_{false}, done_{false}, realtime_ok_{false}, realtime_known_{false};
  std::atomic<std::int64_t> missed_{0};
  std::string realtime_why_;
  bool locked_ = false;  // mlockall took effect (the constructor's)
  std::unique_ptr<Pacer> pacer_;
  std::thread thread_;
};

}  // namespace densort
