// The controller's b-CAP server for slave mode (docs/rc7m.md, "b-CAP"): the
// calls of Denso's drivers (Service_Start, Controller_Connect with the
// controller's provider, the object and name calls, the @ variables, TakeArm,
// Motor, slvChangeMode, slvMove ...), served over UDP and TCP on one port as a
// controller serves them, with Denso's server's rules (bcap_core's bCAPServer):
// a retried request (the first try's serial in the reserved field, UDP) is
// answered from the stored reply and never run twice; a client's calls run one
// at a time, and what it sends while one runs is read after it; S_EXECUTING
// every WDT ms while a call runs; WDT and InvokeTimeout of at least 80 ms.
// One client holds the arm; the RC8's send and receive formats; the slave-mode
// buffer:
//   mode 0 and 2 pop one target per slave cycle (an empty queue after the
//   first slvMove raises 0x84201482 and leaves slave mode; mode 2 holds the
//   reply while the buffer is full), mode 1 takes the newest target or holds;
//   the RC8 (8 ms cycle) interpolates each segment over the coming cycle and
//   smooths the line by two moving averages of one slave cycle (smooth()).
// The controller's own servo (Arm::servo_current) follows the target; a
// target beyond a joint's limit is refused (0x83204070 + joint) and a target
// step above the joint speed limit (0x84204050 + joint) ends slave mode, the
// arm held; the client holding slave mode silent for bcap_watchdog_ms is
// released.
//
// Files: bcap_server.cpp (transports, clients, replies, retries, calls that
// run long, watchdog), bcap_stats.cpp (counters), bcap_calls.cpp (the calls),
// bcap_vars.cpp (objects, names, variables, errors), bcap_formats.cpp (the
// formats and slvMove's argument and reply), bcap_slave.cpp (slave mode and
// its buffer).
#pragma once

#include <netinet/in.h>

#include <cstdint>

#include <nlohmann/json.hpp>

#include "arm.hpp"
#include "densort/drives/bcap.hpp"
#include "densort/drives/link.hpp"
#include "injector.hpp"
#include "options.hpp"
#include "tcp_clients.hpp"

namespace densort::emu {

class BcapServer {
 public:
  /// Binds the port (UDP, TCP or both on one port); throws std::runtime_error
  /// when it is unusable. `tick` is the emulator's tick counter.
  BcapServer(const Options& o, Arm& arm, Estop& estop, const std::int64_t& tick);
  bool open() const noexcept { return udp_.open() || tcp_.open(); }
  int port() const noexcept { return port_; }
  /// Wait up to timeout_ns for a request on any transport (between ticks requests are answered at once).
  bool wait(long timeout_ns) noexcept;

  /// Requests received, through the injector, each answered (or, while a call
  /// of its client runs, kept for after it).
  void receive() noexcept;
  /// The replies due, to their clients.
  void send() noexcept;
  /// Once per tick: the calls that run long (--slow-call): S_EXECUTING every WDT
  /// ms, InvokeTimeout, and their end (the call run, its reply sent).
  void run_pending() noexcept;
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
  enum { kUdp = 0, kTcp = 1 };  // a request's transport, the injector's tag: kUdp, or kTcp + its connection
  void reply(const bcap::Packet& req, std::uint32_t hr, Answer kind = Answer::kEmpty, std::int32_t ival = 0,
             const double* v = nullptr, int nv = 0, bool r4 = false, const char* str = nullptr,
             int client = -2) noexcept;
  /// A reply whose arguments fill(w) writes (w: a bcap::Writer after begin()).
  template <class Fill>
  void reply_with(const bcap::Packet& req, std::uint32_t hr, Fill&& fill, int client = -2) noexcept {
    bcap::Writer w(tx_, sizeof tx_);
    w.begin(req.serial, 0, hr);  // Denso's server answers with reserved 0
    fill(w);
    deliver(req, w.finish(), client);
  }
  /// The reply in tx_ (len bytes) to its client, stored there for Denso's retry rule.
  void deliver(const bcap::Packet& req, std::size_t len, int client) noexcept;
  // transports and clients (bcap_server.cpp)
  void open_links();
  void read_links() noexcept;
  void tcp_closed(int conn) noexcept;
  int client_for(const sockaddr_in& from, int tag) noexcept;
  void release_client(int ci) noexcept;
  void dispatch(int ci, const std::uint8_t* raw, std::size_t n) noexcept;
  const CallFault* fault_for(const bcap::Packet& p) noexcept;
  void start_slow(int ci, const bcap::Packet& p, const std::uint8_t* raw, std::size_t n, double ms) noexcept;
  void finish_pending(int ci) noexcept;
  void drain_backlog(int ci) noexcept;
  void send_executing(int ci) noexcept;
  // calls (bcap_calls.cpp)
  void handle(const bcap::Packet& p) noexcept;
  void service_start(const bcap::Packet& p) noexcept;
  void controller_execute(const bcap::Packet& p) noexcept;
  void robot_execute(const bcap::Packet& p) noexcept;
  std::uint32_t set_motor(bool on) noexcept;
  void log_call(const bcap::Packet& p) noexcept;
  /// The call's name: an Execute call's command, else its function's ("id N" if unknown).
  static void call_name(const bcap::Packet& p, char* out, std::size_t cap) noexcept;
  // objects, names, variables, errors (bcap_vars.cpp)
  bool objects(const bcap::Packet& p) noexcept;
  void get_variable(const bcap::Packet& p, int owner) noexcept;
  void get_value(const bcap::Packet& p, int var) noexcept;
  void put_value(const bcap::Packet& p, int var) noexcept;
  void error_info(const bcap::Packet& p, bool count) noexcept;
  void latch(std::uint32_t err) noexcept;
  // formats and slvMove's shapes (bcap_formats.cpp)
  void set_format(const bcap::Packet& p, bool recv) noexcept;
  bool move_target(const bcap::Arg& arg, double* v, bool& r4, int& nv) noexcept;
  bool move_pose(const bcap::Arg& e, double* v, int& nv) noexcept;
  bool user_io(const bcap::Arg& arg, int& k, bool with_bytes, int& bytes) noexcept;
  void move_answer(bcap::Writer& w, bool r4, int nv) noexcept;
  // slave mode (bcap_slave.cpp)
  void change_mode(const bcap::Packet& p, std::int32_t param) noexcept;
  void slv_move(const bcap::Packet& p) noexcept;
  std::uint32_t limit_error(const double* v) noexcept;
  void leave_slave(std::uint32_t err) noexcept;
  bool next_target(double* next) noexcept;
  void release_held() noexcept;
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
  FrameLink udp_;
  TcpClients tcp_;
  int port_ = 0;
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
  int hiccup_left_ = 0;
  bool release_due_ = false;  // mode 2: a slot freed this tick (release_held())
  bool stalled_ = false;      // host_stalled() since the last target taken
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
  // the controller's other state: @LOCK, @EXTSPEED
  bool lock_ = false;
  double ext_speed_ = 100.0;
  struct {
    std::uint64_t requests = 0, malformed = 0, moves = 0, buf_full = 0, s_buf_full = 0, delay_errors = 0;
    std::uint64_t speed_errors = 0, limit_errors = 0, clear_errors = 0, mode_changes = 0, motor_cmds = 0;
    std::uint64_t unknown = 0, retries = 0, watchdog_trips = 0, arm_refusals = 0, bad_format = 0;
    std::uint64_t clients_refused = 0, stall_steps = 0, held_replies = 0, tcp_closed = 0;
    std::uint64_t slow_calls = 0, executing_sent = 0, invoke_timeouts = 0, busy_replies = 0;
    std::uint64_t failed_calls = 0, hung_calls = 0, backlog_dropped = 0, var_writes = 0;
    std::uint64_t predicted_steps = 0;  // mode 1: cycles without a target that took the client's last step (catch_up())
    std::int64_t last_request_tick = -1, watchdog_trip_tick = -1, last_move_tick = -1;
    // entry into slave mode -> its first slvMove: how long the controller's
    // watchdog waited for the client's first target (the longest over entries)
    std::int64_t slave_entry_tick = -1, first_move_wait_ticks = -1;
  } c_;
  // A call of a client that has not been answered yet: one that runs long
  // (--slow-call), a mode-2 slvMove held while the buffer is full, or one that
  // hung (--hang-call). Its client's later requests wait in its backlog, as
  // they would in the socket of Denso's server, whose receive is blocked meanwhile.
  struct Pending {
    enum class Kind { kNone, kSlow, kHeld, kHung };
    Kind kind = Kind::kNone;
    std::uint16_t serial = 0, reserved = 0;
    std::int64_t start = 0, end = 0, next_executing = 0;
    bool timed_out = false;              // past InvokeTimeout: it ends unanswered, as Denso's server's does
    std::uint8_t req[bcap::kMaxPacket];  // kSlow: the request, run at its end
    std::size_t req_n = 0;
    double target[8] = {};  // kHeld: the slvMove's target and its array type
    bool r4 = false;
    int nv = 8;
  };
  // Clients (UDP: one per address; TCP: one per connection). Each has its last
  // reply, for Denso's retry rule: a UDP request whose reserved field (or, if 0,
  // serial) names the request last answered gets that answer again.
  struct Client {
    bool used = false, started = false;
    sockaddr_in addr{};
    int tag = kUdp;
    std::uint16_t answered = 0;  // serial of the request the cached reply answers
    bool cached = false;
    std::uint8_t cache[bcap::kMaxPacket];
    std::size_t cache_n = 0;
    std::int64_t last_tick = 0;
    std::uint32_t wdt_ms = 0;          // S_EXECUTING interval (Service_Start's WDT; 0: none, Denso's INFINITE)
    std::uint32_t invoke_ms = 180000;  // InvokeTimeout
    bool task_running = false;
    Pending pending;
    static constexpr int kBacklog = 8;
    std::uint8_t backlog[kBacklog][bcap::kMaxPacket];
    std::size_t backlog_n[kBacklog] = {};
    int backlog_len = 0;
    bool draining = false;
  };
  static constexpr int kUdpClients = 4, kTcpClients = TcpClients::kMax, kClients = kUdpClients + kTcpClients;
  Client clients_[kClients];
  int cur_client_ = -1;    // the client whose request is being handled
  bool resuming_ = false;  // a slow call is being run at its end (its fault is not applied again)
  bool silent_ = false;    // the reply of the call being run is not sent (past InvokeTimeout)
  int arm_owner_ = -1;     // TakeArm holder
  int slave_client_ = -1;  // who entered slave mode
  std::int32_t send_fmt_ = 0, recv_fmt_ = 0, recv_time_fmt_ = 0, recv_uio_bytes_ = 0;
  int fault_runs_[16] = {};  // runs of each --slow/fail/hang-call's call so far
  // the call sequence as the controller saw it (first kCalls non-slvMove calls and the first slvMove)
  static constexpr int kCalls = 192;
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
