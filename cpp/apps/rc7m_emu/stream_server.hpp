// The RC7M side of the current-command stream (docs/rc7m.md, "the stream
// protocol"): it receives the engine's signed command frames, keeps the last
// applied one (only a newer sequence number is applied: stale, duplicate and
// corrupt frames are counted and dropped), locks to one authenticated peer,
// runs the motor-power watchdog, turns the command into motor currents
// (feed-forward current, plus the RC7M's own servo PID on q_target when
// POSITION_VALID, or on the integrated dq in velocity mode), and sends the
// signed state frame back each tick.
#pragma once

#include <cstdint>

#include <nlohmann/json.hpp>

#include "arm.hpp"
#include "densort/auth.hpp"
#include "densort/drives/link.hpp"
#include "densort/drives/stream_frame.hpp"
#include "injector.hpp"
#include "options.hpp"

namespace densort::emu {

class StreamServer {
 public:
  /// Binds the port and loads (or creates) the key; throws std::runtime_error
  /// when either is unusable. `tick` is the emulator's tick counter.
  StreamServer(const Options& o, Arm& arm, Estop& estop, const std::int64_t& tick);
  bool open() const noexcept { return link_.open(); }
  int port() const noexcept { return link_.port(); }

  /// 1. Receive: frames from the peer (a free or stale link is taken only by
  /// an authenticated frame), through the injector; apply the newest valid one.
  void receive() noexcept;
  /// 2. The watchdog: motor power on and no valid new command for
  /// watchdog_ms: cut motor power and latch WATCHDOG until an ACK.
  void watchdog() noexcept;
  /// Motor power as the last applied command asks, if no latch holds it off.
  bool motor_on() const noexcept;
  /// 4. The currents [A] the applied command asks for this tick.
  void command(VectorJ& current) noexcept;
  /// The motor is off or another server drives it: the servo's integrator resets.
  void idle() noexcept { servo_int_.setZero(); }
  /// 5. The state frame (quantised encoders, currents, flags) to the peer.
  void send() noexcept;

  double watchdog_ms() const noexcept { return watchdog_ticks_ * arm_.dt() * 1e3; }
  nlohmann::ordered_json stats() const;

 private:
  /// The peer may be replaced only when it has gone quiet: no command applied
  /// for 1 s (the watchdog has long cut motor power by then).
  bool peer_stale() const noexcept { return !link_.has_peer() || since_cmd_ > 1000; }
  void apply(const stream::CommandFrame& f) noexcept;

  const Options& o_;
  Arm& arm_;
  Estop& estop_;
  const std::int64_t& tick_;
  FrameLink link_;
  auth::Key key_;
  std::uint64_t session_;  // this RC7M side's session id (random, never 0)
  Injector in_, out_;
  std::uint32_t last_applied_ = 0, state_seq_ = 0;
  stream::CommandFrame applied_{};
  bool have_cmd_ = false, watchdog_latched_ = false;
  int since_cmd_ = 0, watchdog_ticks_;
  std::int64_t last_cmd_wall_us_ = 0;
  bool vel_active_ = false;  // velocity mode: the servo target integrates dq from the measured position
  VectorJ q_vel_, servo_int_;
  struct {
    std::uint64_t received = 0, applied = 0, corrupt = 0, stale = 0, out_of_order_applied = 0, states_sent = 0;
    std::uint64_t watchdog_trips = 0, acks = 0, servo_ticks = 0, velocity_ticks = 0;
    std::uint64_t foreign = 0, peer_locks = 0, other_session = 0, hellos = 0;
    int last_trip_ticks = -1;
    double last_trip_wall_ms = -1;
  } c_;
  std::uint8_t rx_[bcap::kMaxPacket];
};

}  // namespace densort::emu
