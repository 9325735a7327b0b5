// densort/drives/bcap_drive.hpp — b-CAP slave-mode drive: Denso's public
// position-streaming path (reference/denso-interfaces.md). Position only:
// each cycle the engine sends the trajectory reference q_d (slvMove, degrees)
// and reads back the joint angles; there are no current or torque commands,
// so the engine refuses torque controllers on this drive.
//
// Set-up (constructor, blocking, as a public driver ran a real RC7M):
//   Service_Start; Controller_Connect; Controller_Execute "PutAutoMode" (I2 2);
//   Controller_GetTask "RobSlave" + Task_Start; Controller_GetRobot "ARM";
//   Robot_GetVariable "@CURRENT_ANGLE" + Variable_GetValue (degrees);
//   Robot_Execute "Motor" (I2 1); Robot_Execute "slvChangeMode" (I4 mode, 0x102).
// Cycle (RT-safe, non-blocking): write() sends Robot_Execute "slvMove" with
// J1..J6 [deg] and a 0 (R4 x 7 by default; R8 if float32 is off); read() takes
// the reply to the newest request. Targets go out in order through a 16-slot
// FIFO: E_BUF_FULL keeps the refused target at the head, so it is resent next
// cycle and no target is skipped (a skipped one would be a velocity step the
// controller answers with a speed error); the reference then runs up to 16
// cycles behind; while it has a backlog and the controller answers S_OK (room
// in its queue), two targets go per cycle until it has caught up, and a backlog
// beyond 4 sheds its oldest unsent target, never two in a row. S_BUF_FULL
// is success. Modes 0 and 2 (3-slot queues) are primed with two extra copies
// of the first target, so a cycle of jitter between the engine's clock and the
// controller's does not run the queue dry; the clocks still drift (a cycle
// lost to a stall of the engine's process empties it: 0x84201482), so these
// modes suit a controller-locked client clock; mode 1 (the default) holds on a
// missed cycle instead. Any failure HRESULT (0x84201482
// command value creation delay, 0x8420404x acceleration, 0x8420405x speed, ...)
// latches a drive fault whose error code is the HRESULT. recover() (the
// engine's RESET): Controller_Execute "ClearError", Motor 1, slvChangeMode
// again, without blocking the loop. Motor off (FAULT/ESTOP) sends
// slvChangeMode 0 and Motor 0. shutdown(): slvChangeMode 0, Motor 0,
// Task_Stop, PutAutoMode (I2 1), Robot_Release, Controller_Disconnect, Service_Stop.
#pragma once

#include <string>

#include "densort/drive.hpp"
#include "densort/drives/bcap.hpp"
#include "densort/drives/link.hpp"

namespace densort {

struct BcapDriveConfig {
  Transport transport = Transport::kUdp;
  std::string host = "127.0.0.1";
  int port = 5007;
  std::int32_t mode = 0x102;     ///< slave mode word: 0x102 RC7M joint async (mode 1); 0x002, 0x202 modes 0, 2
  bool float32 = true;           ///< slvMove arrays as R4 (the RC7M driver) or R8
  int max_misses = 10;           ///< consecutive slave cycles without a reply before DRIVE_LINK_LOST
  int period_cycles = 1;         ///< the controller's slave cycle in engine periods: 1 RC7M (1 ms), 8 RC8 (8 ms)
  double call_timeout = 0.5;     ///< [s] per set-up call (UDP: 3 tries)
  std::string robot = "ARM", task = "RobSlave";
};

class BcapDrive final : public Drive {
 public:
  /// Runs the set-up sequence; throws std::runtime_error naming the call and its HRESULT.
  BcapDrive(const BcapDriveConfig& cfg, int n);
  ~BcapDrive() override;

  int dof() const noexcept override { return n_; }
  DriveKind kind() const noexcept override { return DriveKind::kBcap; }
  bool accepts_torque() const noexcept override { return false; }
  bool read(DriveState& state) noexcept override;
  bool write(const DriveCommand& cmd) noexcept override;
  void recover() noexcept override;
  void shutdown() noexcept override;
  DriveStats stats() const noexcept override { return stats_; }
  std::uint32_t error() const noexcept { return error_; }

 private:
  enum class Phase { kStreaming, kStopping, kStopped, kClearing, kMotorOn, kChangingMode };
  /// Blocking request/response for set-up and shutdown; returns the HRESULT (or
  /// throws on timeout when `throw_on_fail`). The reply is left in reply_.
  std::uint32_t call(const char* what, std::size_t len, bool throw_on_fail = true);
  std::size_t build_execute(std::int32_t id, std::int32_t handle, const char* cmd, int param_kind, std::int32_t param);
  void send_phase_packet() noexcept;
  std::uint16_t serial() noexcept { return serial_ = bcap::next_serial(serial_); }

  int n_;
  BcapDriveConfig cfg_;
  FrameLink link_;
  std::int32_t h_ctrl_ = 0, h_robot_ = 0, h_task_ = 0, h_var_ = 0;
  std::uint16_t serial_ = 0, last_move_serial_ = 0, last_reply_serial_ = 0, phase_serial_ = 0;
  Phase phase_ = Phase::kStreaming;
  int phase_wait_ = 0;
  bool fault_ = false, shut_ = false, room_ = false;
  static constexpr double kShutdownBudget = 0.8;        ///< [s] the whole exit sequence, against a dead controller
  static constexpr double kShutdownCallTimeout = 0.05;  ///< [s] per try at exit (a live controller answers in ms)
  std::int64_t deadline_ns_ = 0;  ///< shutdown's deadline (0: none)
  std::int64_t move_sent_ns_ = 0;  ///< send time of the last slvMove (round trip)
  int prime_ = 0;  ///< extra copies of the next target to send (modes 0, 2)
  /// Targets not yet accepted by the controller, oldest first. serial: the
  /// serial it was last sent under (0: to be sent); sent_cycle: when.
  struct Target {
    double deg[8];
    std::uint16_t serial;
    std::int64_t sent_cycle;
  };
  static constexpr int kFifo = 16;
  Target fifo_[kFifo] = {};
  int fifo_head_ = 0, fifo_n_ = 0;
  std::int64_t cycle_ = 0;
  bool may_skip_ = true, expect_reply_ = false;
  Target& at(int i) noexcept { return fifo_[(fifo_head_ + i) % kFifo]; }
  void fifo_pop(int k = 1) noexcept {
    for (; k > 0 && fifo_n_ > 0; --k) {
      fifo_head_ = (fifo_head_ + 1) % kFifo;
      --fifo_n_;
    }
  }
  /// The engine cycle each recent slvMove went out in, by serial: a reply's
  /// position is sampled when the controller takes that request, so the time
  /// between two positions is the time between their requests, which differs
  /// from one period after refused (E_BUF_FULL) or unanswered cycles. The
  /// velocity estimator is given that step (DriveState::age).
  struct Sent {
    std::uint16_t serial;
    std::int64_t cycle;
  };
  static constexpr int kSentRing = 64;
  Sent sent_[kSentRing] = {};
  std::int64_t last_sample_cycle_ = -1;  ///< request cycle of the last position used (-1: none yet)
  std::uint32_t error_ = 0;
  double q_deg_[8] = {};
  DriveStats stats_;
  bcap::Packet reply_;
  std::uint8_t rx_[bcap::kMaxPacket], tx_[bcap::kMaxPacket];
};

}  // namespace densort
