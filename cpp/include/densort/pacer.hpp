// densort/pacer.hpp — what paces the engine's cycles, and the one function
// that runs a paced cycle. Loop (densort-engine, the in-process engine's wall
// clock), LocalEngine's virtual clock (densort.Engine) and Simulation (the
// experiments and sweeps) all drive Engine::step through run_paced_cycle.
//
// The pacers:
//   WallPacer     absolute 1 ms deadlines (clock_nanosleep(TIMER_ABSTIME) on
//                 CLOCK_MONOTONIC, densort/clock.hpp); after a stall longer than a
//                 period the deadlines are re-anchored instead of bursting
//                 through the missed ones (counted);
//   DrivePacer    the drive is the clock (the RC7M stream side's state frame
//                 starts each cycle; at most 2 periods' wait, then a miss); when
//                 the drive stops being the clock (its peer is gone) the wall
//                 clock takes over;
//   VirtualPacer  back to back on a stepped clock (utime = cycle * dt), at most
//                 max_rate cycles per wall second, never outrunning the status
//                 consumer (the RT -> I/O ring stays below half full).
// Nothing here allocates, locks or logs once constructed.
#pragma once

#include <time.h>

#include <atomic>
#include <cstdint>
#include <memory>

#include "densort/clock.hpp"

namespace densort {

class Engine;

enum class ClockKind : int { kWall = 0, kDrive = 1, kVirtual = 2 };

/// How a cycle woke: its lateness against its deadline [us] and the whole periods skipped.
struct Wake {
  double late_us = 0.0;
  std::int64_t missed = 0;
};

class Pacer {
 public:
  virtual ~Pacer() = default;
  /// Anchor the clock at now (the first cycle is one period ahead). RT-safe.
  virtual void start() noexcept {}
  /// Block until cycle k is due. RT-safe.
  virtual Wake wait(std::int64_t k) noexcept = 0;
  /// The status time of cycle k [us]: CLOCK_REALTIME now, or k * dt on the virtual clock.
  virtual std::int64_t utime(std::int64_t k) const noexcept = 0;
  virtual ClockKind kind() const noexcept = 0;
};

class WallPacer final : public Pacer {
 public:
  explicit WallPacer(double dt) noexcept : deadlines_(dt) {}
  void start() noexcept override { deadlines_.reset(); }
  Wake wait(std::int64_t k) noexcept override;
  std::int64_t utime(std::int64_t k) const noexcept override;
  ClockKind kind() const noexcept override { return ClockKind::kWall; }

 private:
  Deadlines deadlines_;
};

class DrivePacer final : public Pacer {
 public:
  /// The engine's drive must be clocked (Engine::drive_clocked) while it paces.
  explicit DrivePacer(Engine& engine) noexcept;
  void start() noexcept override;
  Wake wait(std::int64_t k) noexcept override;
  std::int64_t utime(std::int64_t k) const noexcept override;
  ClockKind kind() const noexcept override { return ClockKind::kDrive; }

 private:
  Engine& engine_;
  double dt_;
  WallPacer wall_;  // once the drive stops being the clock
  timespec last_{};
};

class VirtualPacer final : public Pacer {
 public:
  /// `engine`'s status ring bounds the pace (null: no bound); `stop` ends the wait for it.
  VirtualPacer(double dt, double max_rate_hz = 0.0, const Engine* engine = nullptr,
               const std::atomic<bool>* stop = nullptr) noexcept
      : dt_(dt), max_rate_hz_(max_rate_hz), engine_(engine), stop_(stop) {}
  void start() noexcept override;
  Wake wait(std::int64_t k) noexcept override;
  std::int64_t utime(std::int64_t k) const noexcept override;
  ClockKind kind() const noexcept override { return ClockKind::kVirtual; }

 private:
  double dt_, max_rate_hz_;
  const Engine* engine_;
  const std::atomic<bool>* stop_;
  timespec next_{};
};

/// The pacer of a clock for this engine: kDrive when its drive is clocked
/// (whatever was asked, but a virtual clock on it throws std::invalid_argument,
/// as densort::ConfigError), else the one asked for. Not RT.
std::unique_ptr<Pacer> make_pacer(ClockKind clock, Engine& engine, double max_rate_hz = 0.0,
                                  const std::atomic<bool>* stop = nullptr);

/// One paced cycle: wait for cycle k, Engine::step at its time (k * dt,
/// utime), and record its timing (Engine::set_timing). Returns how it woke. RT-safe.
Wake run_paced_cycle(Engine& engine, Pacer& pacer, std::int64_t k) noexcept;

}  // namespace densort
