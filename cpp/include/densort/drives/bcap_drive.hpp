// densort/drives/bcap_drive.hpp — b-CAP slave-mode drive: Denso's public
// position-streaming path (docs/rc7m.md). Position only: each slave cycle the
// engine sends the trajectory reference q_d (slvMove, degrees) and reads back
// the joint angles (and, on RC8, the motor currents); there are no current or
// torque commands, so the engine refuses torque controllers on this drive.
//
// Two controller kinds, each with the call sequence of the public driver that
// runs it (docs/rc7m.md has both, with the HRESULT of each misuse):
//   RC7M (1 ms slave cycle; the public RC7M driver): Service_Start;
//     Controller_Connect "CaoProv.DENSO.RC7"; Controller_Execute "PutAutoMode"
//     (I2 2); Controller_GetTask "RobSlave" + Task_Start; Controller_GetRobot;
//     Robot_GetVariable "@CURRENT_ANGLE" + Variable_GetValue; Robot_Execute
//     "Motor" (I2 1); Robot_Execute "slvChangeMode" (I4 mode). slvMove with R4
//     (or R8) x 7: J1..J6 [deg] and a 0; the reply is the same array.
//   RC8 (8 ms; Denso's denso_robot_core): Service_Start ",WDT=..,InvokeTimeout=..";
//     Controller_Connect "CaoProv.DENSO.VRC"; Controller_GetRobot;
//     Robot_GetVariable "@CURRENT_ANGLE" + Variable_GetValue; "Motor" (I2 1);
//     "slvSendFormat" (I4 0); "slvRecvFormat" (I4 [0x0052, 1]: joints, time
//     stamp in us, motor current); "TakeArm" (I4 [0, 1]); "slvChangeMode" (I4
//     mode). slvMove with R8 x 8; the reply is a VARIANT array [I4 time stamp,
//     R8 x 8 joints, R8 x 8 currents].
// Exit: slvChangeMode 0, (RC8: GiveArm), Motor 0, (RC7M: Task_Stop, PutAutoMode
// 1), Variable_Release, (RC7M: Task_Release), Robot_Release,
// Controller_Disconnect, Service_Stop — at most 0.8 s in all, and cut short
// once the controller stops answering.
//
// Cycle (RT-safe, non-blocking): write() sends one target per slave cycle.
//   Mode 1 (0x1nn, one slot overwritten): pipelined — every slave cycle's
//   target goes out as soon as it is due, whatever the round trip, never twice.
//   Modes 0/2 (3-slot queues): a 16-slot FIFO keeps them in order: E_BUF_FULL
//   leaves the refused target at the head (resent, counted), nothing newer goes
//   while an older one is unanswered for 2 round trips (at least 3 cycles),
//   two go per cycle only while catching up with room (S_OK), a backlog beyond
//   4 sheds its oldest unsent target (never two adjacent ones); the first
//   target after (re)entering is primed twice more.
// read() takes the newest reply: its angles were sampled when the controller
// took that request, so DriveState::age is the number of engine periods
// between the requests of the two positions (the velocity step). Misses are
// counted in slave cycles: a slave cycle with requests out and no reply is one
// miss, and max_misses in a row is DRIVE_LINK_LOST. The round trip is each
// reply's time since its own request. A failure HRESULT latches a drive fault
// whose error code is the HRESULT; recover() (RESET) runs ClearError, Motor 1,
// (RC8: TakeArm), slvChangeMode without blocking the loop.
#pragma once

#include <string>

#include "densort/drive.hpp"
#include "densort/drives/bcap.hpp"
#include "densort/drives/link.hpp"

namespace densort {

enum class BcapController { kRc7m, kRc8 };
/// "rc7m" | "rc8"; throws std::invalid_argument otherwise.
BcapController parse_bcap_controller(const std::string& s);

/// The RC8's I4 time stamp counts modulo 2^32: the next reply's stamp `raw` after
/// `prev` (unwrapped) whose raw value was `prev_raw` is prev + the signed 32-bit
/// difference (exact while replies come less than 2^31 us, 35 min, apart).
/// prev < 0: the first stamp, taken as it is.
constexpr std::int64_t unwrap_stamp(std::int64_t prev, std::uint32_t prev_raw, std::uint32_t raw) noexcept {
  return prev < 0 ? static_cast<std::int64_t>(raw) : prev + static_cast<std::int32_t>(raw - prev_raw);
}

struct BcapDriveConfig {
  Transport transport = Transport::kUdp;
  std::string host = "127.0.0.1";
  int port = 5007;
  BcapController controller = BcapController::kRc7m;
  std::int32_t mode = 0x102;  ///< slave mode word: 0x102 joint, mode 1 (async, one slot); 0x002, 0x202 modes 0, 2
  bool float32 = true;        ///< RC7M: slvMove arrays as R4 (the public RC7M driver) or R8; RC8 always R8
  int max_misses = 10;        ///< consecutive slave cycles without a reply before DRIVE_LINK_LOST
  int period_cycles = 1;      ///< the controller's slave cycle in engine periods: 1 RC7M (1 ms), 8 RC8 (8 ms)
  double call_timeout = 0.5;  ///< [s] per set-up call try (UDP: 3 tries, Denso's retry rule)
  std::string robot = "ARM", task = "RobSlave";
  bool current_readback = true;  ///< RC8: ask for the motor currents (slvRecvFormat 0x0040)
  bool time_stamp = true;        ///< RC8: ask for the controller's time stamp of each reply (slvRecvFormat 0x0010,
                                 ///< time format 1: us), reported as DriveState::stamp_us (docs/rc7m.md)
  double current_scale = 1.0;    ///< [A] per unit of the controller's current value (not public for a real RC8)
  int wdt_ms = 400;              ///< RC8: Service_Start's WDT option [ms] (Denso's driver's default)
};

class BcapDrive final : public Drive {
 public:
  /// Checks the settings; does not connect (activate() does).
  BcapDrive(const BcapDriveConfig& cfg, int n);
  ~BcapDrive() override;

  int dof() const noexcept override { return n_; }
  DriveKind kind() const noexcept override { return DriveKind::kBcap; }
  CommandInterface interface() const noexcept override { return CommandInterface::kJointPosition; }
  /// The set-up sequence of the configured controller (each call waits at
  /// most call_timeout; throws std::runtime_error naming the call and its HRESULT).
  void activate(double timeout_s) override;
  DriveResult read(DriveState& state) noexcept override;
  DriveResult write(const DriveCommand& cmd) noexcept override;
  void recover() noexcept override;
  /// The exit sequence, bounded to 0.8 s (stops at the first unanswered call).
  void deactivate() noexcept override;
  DriveStats stats() const noexcept override { return stats_; }
  std::uint32_t error() const noexcept { return error_; }
  /// The receive format in use (0: bare joint array, RC7M).
  std::int32_t recv_format() const noexcept { return recv_format_; }

  static constexpr double kShutdownBudget = 0.8;        ///< [s] the whole exit sequence, against a dead controller
  static constexpr double kShutdownCallTimeout = 0.05;  ///< [s] per try at exit (a live controller answers in ms)

 private:
  enum class Phase { kStreaming, kStopping, kStopped, kClearing, kMotorOn, kTakingArm, kChangingMode };
  /// Blocking request/response for set-up and shutdown; returns the HRESULT
  /// (throws on failure when `throw_on_fail`). UDP retries follow Denso's
  /// rule: a new serial, the first try's serial in the reserved field. The
  /// reply is left in reply_; answered_ tells whether one came.
  std::uint32_t call(const char* what, std::size_t len, bool throw_on_fail = true);
  std::size_t build_execute(std::int32_t id, std::int32_t handle, const char* cmd, int param_kind, std::int32_t param);
  std::size_t build_take_arm();
  bcap::Writer start(std::int32_t id);
  void send_phase_packet() noexcept;
  void setup_rc7m();
  void setup_rc8();
  void read_start_pose();
  std::uint16_t serial() noexcept { return serial_ = bcap::next_serial(serial_); }
  bool pipelined() const noexcept { return (cfg_.mode >> 8) == 1; }
  /// Parse a slvMove reply by the receive format: joint angles [deg], currents
  /// and the time stamp (the raw I4; 0 without 0x0010).
  bool parse_reply(double* q_deg, double* current, std::int32_t& stamp) noexcept;
  // read()'s parts: a reply of the recovery / stop sequence, a streaming reply
  // (true: it carried a position of request cycle `sample_cycle`), and the state it reports
  void on_phase_reply() noexcept;
  bool on_stream_reply(std::int64_t& sample_cycle) noexcept;
  DriveResult report(DriveState& s, bool got, std::int64_t sample_cycle, bool down) noexcept;
  bool send_move(const double* deg) noexcept;

  int n_;
  BcapDriveConfig cfg_;
  FrameLink link_;
  std::int32_t h_ctrl_ = 0, h_robot_ = 0, h_task_ = 0, h_var_ = 0;
  std::int32_t recv_format_ = 0;
  /// The controller's time stamp, unwrapped: the I4 of a reply counts us (or
  /// ms) modulo 2^32, so each reply adds its signed difference to the last
  /// (exact while replies come less than 35 min apart in us).
  std::int64_t stamp_ = -1;
  std::uint32_t stamp_raw_ = 0;
  std::uint16_t serial_ = 0, last_reply_serial_ = 0, phase_serial_ = 0;
  Phase phase_ = Phase::kStreaming;
  int phase_wait_ = 0;
  bool fault_ = false, shut_ = false, room_ = false, answered_ = false;
  std::int64_t deadline_ns_ = 0;  ///< shutdown's deadline (0: none)
  int prime_ = 0;                 ///< extra copies of the next target to send (modes 0, 2)
  /// Modes 0/2: targets not yet accepted by the controller, oldest first.
  /// serial: the serial it was last sent under (0: to be sent); sent_cycle: when.
  struct Target {
    double deg[8];
    std::uint16_t serial;
    std::int64_t sent_cycle;
  };
  static constexpr int kFifo = 16;
  Target fifo_[kFifo] = {};
  int fifo_head_ = 0, fifo_n_ = 0;
  std::int64_t cycle_ = 0;
  bool may_skip_ = true;
  Target& at(int i) noexcept { return fifo_[(fifo_head_ + i) % kFifo]; }
  void fifo_pop(int k = 1) noexcept {
    for (; k > 0 && fifo_n_ > 0; --k) {
      fifo_head_ = (fifo_head_ + 1) % kFifo;
      --fifo_n_;
    }
  }
  /// Each recent slvMove by serial: the engine cycle it went out in and when
  /// (the velocity step between two positions, and each reply's round trip).
  struct Sent {
    std::uint16_t serial;
    std::int64_t cycle, ns;
  };
  static constexpr int kSentRing = 256;
  Sent sent_[kSentRing] = {};
  std::int64_t last_sample_cycle_ = -1;  ///< request cycle of the last position used (-1: none yet)
  // slave-cycle miss accounting
  bool sent_any_ = false;
  int replies_since_boundary_ = 0;
  std::uint32_t error_ = 0;
  double q_deg_[8] = {}, current_[8] = {};
  bool have_current_ = false;
  DriveStats stats_;
  bcap::Packet reply_;
  std::uint8_t rx_[bcap::kMaxPacket], tx_[bcap::kMaxPacket];
};

}  // namespace densort
