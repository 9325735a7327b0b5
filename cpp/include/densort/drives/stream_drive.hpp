// densort/drives/stream_drive.hpp — the current-command stream drive: the
// dissertation's split (SPEC §6). The RC7M side (Denso Read/Write behind a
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
};

class StreamDrive final : public Drive {
 public:
  /// Connects and waits for the first state frame (set-up: blocks up to
  /// connect_timeout; throws std::runtime_error naming the peer if none comes).
  StreamDrive(const StreamDriveConfig& cfg, int n);

  int dof() const noexcept override { return n_; }
  DriveKind kind() const noexcept override { return DriveKind::kStream; }
  bool clocked() const noexcept override { return true; }
  bool wait(long timeout_ns) noexcept override { return link_.wait(timeout_ns); }
  bool read(DriveState& state) noexcept override;
  bool write(const DriveCommand& cmd) noexcept override;
  /// RESET: send ACK (clears the RC7M side's e-stop / watchdog latch) for 20
  /// cycles; until a state frame acknowledges an ACK command, its latched
  /// flags are not reported (else RESET would re-trip on the old frame).
  void recover() noexcept override {
    ack_cycles_ = 20;
    ack_seq_ = stream::next_seq(seq_);
    recovering_ = 40;
  }
  void shutdown() noexcept override;
  DriveStats stats() const noexcept override { return stats_; }
  /// Frame length on a TCP stream from its magic (FrameLength).
  static long frame_length(const std::uint8_t* buf, std::size_t len) noexcept;

 private:
  int n_;
  StreamDriveConfig cfg_;
  FrameLink link_;
  stream::StateFrame last_{};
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
