// densort/drives/stream_drive.hpp — the current-command stream drive: the
// dissertation's split (its §6). The RC7M side (Denso Read/Write behind a
// stream server; here densort-rc7m-emu) sends one state frame per 1 ms cycle
// and is the clock; the engine answers each with one command frame
// (feed-forward motor current i = tau / (G Kt), Table 6.1). Frames: stream_frame.hpp.
//
// Per cycle (RT-safe): read() drains the socket and keeps the newest valid
// state frame newer than the last one used (stale, duplicate and corrupt
// frames are counted in stats().rejected and never used). No fresh frame: the
// cycle is a miss (DriveState::fresh = false, the engine holds its last
// command); max_misses consecutive misses, or the peer gone (TCP closed, UDP
// port unreachable), make read() return false: the supervisor's DRIVE_LINK_LOST.
//
// Every frame is signed with the shared key (stream_frame.hpp). The engine
// greets with motor-off commands of session 0, locks on the session id of
// the first authenticated state frame, and from then on uses only states of
// that session. wait() returns early only for a frame that read() will use:
// a readable socket with nothing usable on it (junk, a foreign sender, a dead
// peer's error) never wakes the loop early, and once the peer is gone the
// drive stops being the clock (clocked() false: the engine keeps its own
// period), so the RT thread never spins.
#pragma once

#include <string>

#include "densort/drive.hpp"
#include "densort/drives/link.hpp"
#include "densort/drives/stream_frame.hpp"

namespace densort {

struct StreamDriveConfig {
  Transport transport = Transport::kUdp;
  std::string host = "127.0.0.1";
  int port = 5010;
  int max_misses = 10;           ///< consecutive cycles without a fresh state before DRIVE_LINK_LOST
  double connect_timeout = 5.0;  ///< [s] to get the first state frame
  VectorJ kp, ki, kd;            ///< the RC7M's own servo PID [A/rad, A/(rad s), A s/rad]; empty = 0
  /// Denso's velocity mode: send the reference's increment per cycle (dq =
  /// q_d(k) - q_d(k-1)) for the RC7M side's servo, instead of q_target.
  bool velocity_mode = false;
  std::string key_file;    ///< shared key (densort/auth.hpp); empty = auth::default_key_path()
  VectorJ torque_per_amp;  ///< G Kt per joint [N m / A] (Table 6.1): the command's torque becomes i = tau / (G Kt)
};

class StreamDrive final : public Drive {
 public:
  /// Checks the settings and reads the key; does not connect (activate() does).
  StreamDrive(const StreamDriveConfig& cfg, int n);

  int dof() const noexcept override { return n_; }
  CommandInterface interface() const noexcept override { return CommandInterface::kJointTorque; }
  DriveKind kind() const noexcept override { return DriveKind::kStream; }
  /// Connect and wait for the first authenticated state frame (the hello);
  /// throws std::runtime_error naming the peer if none comes within timeout_s.
  void activate(double timeout_s) override;
  /// Motor power off (a few frames, for UDP).
  void deactivate() noexcept override;
  /// The RC7M side paces the loop while its frames come; not once it is gone.
  bool clocked() const noexcept override { return !down_ && stats_.consecutive_misses < cfg_.max_misses; }
  /// Until a usable state frame is pending or timeout_ns passes (never early
  /// for junk or a dead peer). RT-safe.
  bool wait(long timeout_ns) noexcept override;
  DriveResult read(DriveState& state) noexcept override;
  DriveResult write(const DriveCommand& cmd) noexcept override;
  /// RESET: send ACK (clears the RC7M side's e-stop / watchdog latch) for 20
  /// cycles; until a state frame acknowledges an ACK command, its latched
  /// flags are not reported (else RESET would re-trip on the old frame).
  void recover() noexcept override {
    ack_cycles_ = 20;
    ack_seq_ = stream::next_seq(seq_);
    recovering_ = 40;
  }
  DriveStats stats() const noexcept override { return stats_; }
  /// Frame length on a TCP stream from its magic (FrameLength).
  static long frame_length(const std::uint8_t* buf, std::size_t len) noexcept;
  std::uint64_t session() const noexcept { return session_; }

 private:
  /// Receive everything readable; keep the newest usable state in pending_.
  void drain() noexcept;
  int n_;
  StreamDriveConfig cfg_;
  std::string key_path_;
  FrameLink link_;
  auth::Key key_;
  std::uint64_t session_ = 0;  ///< the RC7M side's session (0 until the first state)
  stream::StateFrame last_{}, pending_{};
  bool have_pending_ = false;
  bool have_prev_target_ = false;
  double prev_target_[stream::kJoints] = {};
  stream::CommandFrame out_{};
  std::uint32_t last_seq_ = 0;  ///< seq of the last state used (0 none)
  std::uint32_t seq_ = 0;       ///< last command seq sent
  int ack_cycles_ = 0, recovering_ = 0;
  static constexpr int kTimes = 64;
  std::int64_t sent_ns_[kTimes] = {};  ///< send time of command seq % kTimes (round trip)
  std::uint32_t sent_seq_[kTimes] = {};
  std::uint32_t ack_seq_ = 0;
  bool down_ = false;
  DriveStats stats_;
  std::uint8_t rx_[512], tx_[stream::kCommandSize];
};

}  // namespace densort
