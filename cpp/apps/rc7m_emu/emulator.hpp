// densort-rc7m-emu: the RC7M side of both RC7M drives, with the simulated
// VP6242 behind it (docs/rc7m.md). The parts, each a file:
//   options      the command line
//   arm          the plant, the simulated drive, the e-stop input, the controller's own servo
//   injector     misbehaviour on purpose (drop, duplicate, reorder, corrupt, delay)
//   stream_server  the current-command stream (watchdog, peer lock, state frames)
//   bcap_server  b-CAP slave mode (calls, retry rule, buffer, watchdog)
//   emulator     one tick of all of them; main: the clock (densort/clock.hpp)
//
// One 1 kHz tick (absolute deadlines, re-anchored after a stall; the physics
// advances one period per tick, so a stall of the whole VM is time dilation,
// not a fault):
//   (between ticks, b-CAP requests are answered as they arrive)
//   1. receive: stream command frames and b-CAP requests (through the
//      injector); a stream command is applied only if its seq is newer than
//      the last one applied (stale, duplicate, corrupt: counted, dropped)
//   2. watchdogs: stream motor power on and no valid new command for
//      watchdog_ms: cut motor power (brakes hold), latch WATCHDOG until an ACK;
//      the b-CAP client holding slave mode silent: released
//   3. the b-CAP slave-mode buffer: one target per slave cycle
//   4. plant: the controller's own servo on the b-CAP target, or the current
//      commanded over the stream (plus the RC7M's PID on q_target when
//      POSITION_VALID); currents clamped to the limits; motor off = brakes
//   5. send the state frame (quantised encoders, currents, flags) and the
//      b-CAP replies due
#pragma once

#include <atomic>
#include <cstdint>
#include <optional>

#include <nlohmann/json.hpp>

#include "arm.hpp"
#include "bcap_server.hpp"
#include "options.hpp"
#include "stream_server.hpp"

namespace densort::emu {

class Emulator {
 public:
  /// Throws std::runtime_error when a port or the key is unusable.
  Emulator(const Options& o, const EngineConfig& cfg);
  /// One tick; `estop_input`: the e-stop input's level now; `stalled`: the
  /// emulator itself lost wall-clock periods before this tick (the host held it).
  void step(bool estop_input, bool stalled = false) noexcept;
  /// Between ticks: wait up to timeout_ns for b-CAP requests and answer them;
  /// false if there is no b-CAP server (the caller sleeps instead).
  bool serve_between_ticks(long timeout_ns) noexcept;

  std::int64_t tick() const noexcept { return tick_; }
  double dt() const noexcept { return arm_.dt(); }
  int stream_port() const noexcept { return stream_ ? stream_->port() : 0; }
  int bcap_port() const noexcept { return bcap_ ? bcap_->port() : 0; }
  double watchdog_ms() const noexcept { return stream_ ? stream_->watchdog_ms() : 0.0; }
  /// The counters (docs/rc7m.md, "--stats"); wall_s and max_tick_gap_ms come from the clock.
  nlohmann::ordered_json stats(double wall_s, double max_tick_gap_ms) const;

 private:
  const Options& o_;
  std::int64_t tick_ = 0;
  Arm arm_;
  Estop estop_;
  std::optional<StreamServer> stream_;
  std::optional<BcapServer> bcap_;
  VectorJ current_;
};

}  // namespace densort::emu
