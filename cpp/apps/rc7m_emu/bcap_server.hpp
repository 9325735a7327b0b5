// The controller's b-CAP server for slave mode (docs/rc7m.md, "b-CAP"): the
// call sequence of Denso's drivers (Service_Start, Controller_Connect with the
// controller's provider, GetRobot, TakeArm, Motor, slvChangeMode, slvMove ...),
// Denso's retry rule, one client holding the arm, the RC8's send and receive
// formats, and the slave-mode buffer:
//   mode 0 and 2 pop one target per slave cycle (an empty queue after the
//   first slvMove raises 0x84201482 and leaves slave mode; mode 2 holds the
//   reply while the buffer is full), mode 1 takes the newest target or holds;
//   the RC8 (8 ms cycle) interpolates each segment over the coming cycle and
//   smooths the line by two moving averages of one slave cycle (smooth()).
// The controller's own servo (Arm::servo_current) follows the target; a
// target step above the joint speed limit leaves slave mode (0x84204051); the
// client holding slave mode silent for bcap_watchdog_ms is released.
//
// Files: bcap_server.cpp (transport, clients, replies, watchdog, counters),
// bcap_calls.cpp (the calls), bcap_slave.cpp (slave mode and its buffer).
#pragma once

#include <netinet/in.h>

#include <cstdint>

#include <nlohmann/json.hpp>

#include "arm.hpp"
#include "densort/drives/bcap.hpp"
#include "densort/drives/link.hpp"
#include "injector.hpp"
#include "options.hpp"

namespace densort::emu {

class BcapServer {
 public:
  /// Binds the port; throws std::runtime_error when it is unusable. `tick`
  /// is the emulator's tick counter.
  BcapServer(const Options& o, Arm& arm, Estop& estop, const std::int64_t& tick);
  bool open() const noexcept { return link_.open(); }
  int port() const noexcept { return link_.port(); }
  /// Wait up to timeout_ns for a request (between ticks requests are answered at once).
  bool wait(long timeout_ns) noexcept { return link_.wait(timeout_ns); }

  /// Requests received, through the injector, each answered (or, mode 2 with
  /// a full buffer, held).
  void receive() noexcept;
  /// The replies due, to their clients.
  void send() noexcept;
  /// The client holding slave mode sent nothing for bcap_watchdog_ms: released
  /// (slave mode left with 0x83201487, motor off, the arm given back).
  void watchdog() noexcept;
  /// One servo tick of slave mode: take a target by the mode's buffer rule.
  void servo_tick() noexcept;
  /// The host held the emulator for whole ticks: targets the client sent
  /// meanwhile overwrote each other in mode 1's slot, so the next target step
  /// spans several of the client's cycles (mode 1; counted as stall_steps). A real
  /// controller does not stall, and its arm never sees that jump: follow() goes
  /// on at the client's last step and takes the excess up over the next cycles,
  /// at most to kCatchUpSpeed of each joint's speed limit (catch_up()).
  void host_stalled() noexcept { stalled_ = true; }
  /// The e-stop input was pressed: motor off, slave mode left.
  void estop() noexcept;
  /// Motor on by b-CAP with a target to follow (and no e-stop latched).
  bool drives_arm() const noexcept;
  /// The currents [A] of the controller's servo on the slave-mode target (or hold).
  void command(VectorJ& current) noexcept;
  /// After each tick: the current that flowed over it (Arm::state()), for the
  /// readback. slvMove's reply (RC8, receive format 0x0040) reports the mean of
  /// the last slave cycle's ticks, i.e. the current over the slave period that
  /// ends at the reported joint sample, rounded to --current-quantum:
  ///   i_k = q_i round( (1/P) sum_{m=0}^{P-1} i(tick - m) / q_i ),  P = 8 ticks on RC8.
  /// The mean over exactly one slave cycle also removes the servo's ripple at
  /// the slave rate (its target restarts every 8 ms), which an instantaneous
  /// sample at the 8 ms readback rate would alias to DC.
  void record_current() noexcept;

  nlohmann::ordered_json stats() const;

 private:
  enum class Answer { kEmpty, kI4, kReals, kMove, kString };
  void reply(const bcap::Packet& req, std::uint32_t hr, Answer kind = Answer::kEmpty, std::int32_t ival = 0,
             const double* v = nullptr, int nv = 0, bool r4 = false, const char* str = nullptr,
             int client = -2) noexcept;
  int client_for(const sockaddr_in& from, bool udp) noexcept;
  void release_client(int ci) noexcept;
  // calls (bcap_calls.cpp)
  void handle(const bcap::Packet& p) noexcept;
  void robot_execute(const bcap::Packet& p) noexcept;
  void set_format(const bcap::Packet& p, bool recv) noexcept;
  void log_call(const bcap::Packet& p) noexcept;
  bool move_target(const bcap::Arg& arg, double* v, bool& r4, int& nv) noexcept;
  void move_answer(bcap::Writer& w, bool r4, int nv) noexcept;
  // slave mode (bcap_slave.cpp)
  void change_mode(const bcap::Packet& p, std::int32_t param) noexcept;
  void slv_move(const bcap::Packet& p) noexcept;
  void leave_slave(std::uint32_t err) noexcept;
  bool next_target(double* next) noexcept;
  void follow(const double* next, bool have) noexcept;
  /// RC8: the servo's reference, the interpolated line (q_t_, qd_t_) through two
  /// moving averages of one slave cycle P (an interpolation filter, as motion
  /// controllers smooth their segments after interpolating them; the RC8's own is
  /// not public): velocity continuous, the acceleration a ramp, no step of the
  /// velocity at each cycle, 2 x (P - 1)/2 ticks of delay (7 ms). The second stage's
  /// acceleration is its exact difference, (v1(t) - v1(t - P)) / (P dt), so the
  /// computed torque the servo feeds forward is the reference's own.
  void smooth() noexcept;
  void advance() noexcept;
  void reset_smoothing() noexcept;

  const Options& o_;
  Arm& arm_;
  Estop& estop_;
  const std::int64_t& tick_;
  int n_;
  double dt_;
  FrameLink link_;
  Injector in_, out_;
  // slave mode
  enum { kNoSlave = -1 };
  int slave_mode_ = kNoSlave;  // 0, 1, 2 (mode word >> 8), or none
  std::int32_t mode_word_ = 0;
  bool motor_ = false, slave_started_ = false, have_target_ = false;
  std::uint32_t error_ = 0;
  double queue_[3][8] = {};
  int q_len_ = 0;
  double slot_[8] = {};
  bool slot_new_ = false;
  // held mode-2 replies: who asked, under which serial, in which array type
  struct Held {
    std::uint16_t serial, reserved;
    int client;
    bool r4;
  };
  Held held_[3];
  int held_n_ = 0, held_nv_ = 7;
  int hiccup_left_ = 0;
  bool stalled_ = false;  // host_stalled() since the last target taken
  // after a stall: the client's last two targets [rad] and the part of its step the
  // reference has yet to take up (follow(), catch_up())
  static constexpr double kCatchUpSpeed = 0.9;  // of the joint's speed limit
  VectorJ target_prev_, step_prev_, lag_;
  bool have_prev_ = false, predicted_ = false;  // predicted_: the last cycle took the client's last step again
  bool catch_up(double* next, bool have, double T) noexcept;
  VectorJ q_t_, qd_t_, qdd_t_, q_t_prev_, qd_t_prev_, q_last_;
  // RC8: smooth()'s two moving averages (rings of the last P inputs, their sums) and its output
  static constexpr int kMaxSmooth = 8;
  VectorJ ring_q0_[kMaxSmooth], ring_v0_[kMaxSmooth], ring_q1_[kMaxSmooth], ring_v1_[kMaxSmooth];
  VectorJ sum_q0_, sum_v0_, sum_q1_, sum_v1_, q_f_, qd_f_, qdd_f_;
  int ring_at_ = 0;
  struct {
    std::uint64_t requests = 0, malformed = 0, moves = 0, buf_full = 0, s_buf_full = 0, delay_errors = 0;
    std::uint64_t speed_errors = 0, clear_errors = 0, mode_changes = 0, motor_cmds = 0, unknown = 0;
    std::uint64_t retries = 0, watchdog_trips = 0, arm_refusals = 0, bad_format = 0, clients_refused = 0;
    std::uint64_t stall_steps = 0;
    std::uint64_t predicted_steps = 0;  // mode 1: cycles without a target that took the client's last step (catch_up())
    std::int64_t last_request_tick = -1, watchdog_trip_tick = -1, last_move_tick = -1;
    // entry into slave mode -> its first slvMove: how long the controller's
    // watchdog waited for the client's first target (the longest over entries)
    std::int64_t slave_entry_tick = -1, first_move_wait_ticks = -1;
  } c_;
  // Clients (UDP: one per address; TCP: the one connection). Each has its last
  // reply, for Denso's retry rule: a request whose reserved field (or, if 0,
  // serial) names the request last answered gets that answer again.
  struct Client {
    bool used = false, started = false;
    sockaddr_in addr{};
    std::uint16_t answered = 0;  // serial of the request the cached reply answers
    bool cached = false;
    std::uint8_t cache[bcap::kMaxPacket];
    std::size_t cache_n = 0;
    std::int64_t last_tick = 0;
    std::uint32_t wdt_ms = 400;
    bool task_running = false;
  };
  static constexpr int kClients = 4;
  Client clients_[kClients];
  int cur_client_ = -1;    // the client whose request is being handled
  int arm_owner_ = -1;     // TakeArm holder
  int slave_client_ = -1;  // who entered slave mode
  std::int32_t send_fmt_ = 0, recv_fmt_ = 0, recv_time_fmt_ = 0, recv_uio_size_ = 0;
  // the call sequence as the controller saw it (first kCalls non-slvMove calls and the first slvMove)
  static constexpr int kCalls = 64;
  char calls_[kCalls][40] = {};
  int n_calls_ = 0;
  bool logged_move_ = false;
  double q_trip_deg_[8] = {};  // the arm's pose when the watchdog released it
  // the last slave cycle's tick currents [A] (a ring of bcap_period ticks), for the readback
  static constexpr int kMaxPeriod = 8;
  double tick_current_[kMaxPeriod][8] = {};
  int cur_head_ = 0, cur_fill_ = 0;
  void readback_current(double* out) const noexcept;
  std::uint8_t rx_[bcap::kMaxPacket], tx_[bcap::kMaxPacket];
};

}  // namespace densort::emu
