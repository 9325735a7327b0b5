// densort-rc7m-emu: the RC7M side of both RC7M drives, with the simulated
// VP6242 behind it. See `densort-rc7m-emu --help` and docs/rc7m.md.
//
// One 1 kHz tick (absolute deadlines, re-anchored after a stall; the physics
// advances one period per tick, so a stall of the whole VM is time dilation,
// not a fault):
//   (between ticks, b-CAP requests are answered as they arrive)
//   1. receive: stream command frames and b-CAP requests (through the
//      misbehaviour injector); a stream command is applied only if its seq is
//      newer than the last one applied (stale, duplicate, corrupt: counted, dropped)
//   2. watchdog: with motor power on and no valid new command for watchdog_ms
//      ticks, cut motor power (brakes hold) and latch WATCHDOG until an ACK
//   3. the b-CAP slave-mode buffer: modes 0 and 2 pop one target per tick (an
//      empty queue after the first slvMove raises 0x84201482 and leaves slave
//      mode), mode 1 takes the newest target or holds
//   4. plant: the current commanded over the stream (plus the RC7M's own PID
//      on q_target when POSITION_VALID), or the RC7M's own slave-mode servo
//      (computed torque with the true model) on the b-CAP target; currents
//      clamped to the limits; motor off = brakes
//   5. send the state frame (quantised encoders, currents, flags)
#include <netinet/in.h>
#include <pthread.h>
#include <sched.h>
#include <sys/mman.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <random>
#include <string>

#include "densort/auth.hpp"
#include "densort/drives/bcap.hpp"
#include "densort/drives/link.hpp"
#include "densort/drives/stream_drive.hpp"
#include "densort/drives/stream_frame.hpp"
#include "densort/engine.hpp"

using namespace densort;

namespace {

std::atomic<bool> g_stop{false}, g_estop{false};
void on_stop(int) { g_stop.store(true); }
void on_estop(int s) { g_estop.store(s == SIGUSR1); }

const char* kUsage =
    "usage: densort-rc7m-emu --config FILE [options]\n"
    "\n"
    "Plays the RC7M side of densort's two RC7M drives, with the simulated VP6242 behind it:\n"
    "the current-command stream server (docs/rc7m.md) and a b-CAP server for slave mode.\n"
    "\n"
    "options:\n"
    "  --config FILE        an engine config: its scenario is the plant, start_q_deg the start pose\n"
    "  --host ADDR          bind address (default 127.0.0.1)\n"
    "  --stream udp|tcp|off stream server transport (default udp)\n"
    "  --stream-port N      (default 5010; 0 = any free port, printed on stdout)\n"
    "  --bcap udp|tcp|off   b-CAP server transport (default udp)\n"
    "  --bcap-port N        (default 5007; 0 = any free port)\n"
    "  --watchdog-ms MS     cut motor power when no valid command came for MS ms (default 3)\n"
    "  --key FILE           the stream link's shared key (default: $DENSORT_KEY_FILE, else\n"
    "                       ~/.config/densort/key, created 0600 if missing; the engine uses the same)\n"
    "  --duration S         exit after S seconds (default: until SIGINT/SIGTERM)\n"
    "  --realtime           mlockall + SCHED_FIFO priority 80 where permitted\n"
    "  --stats FILE         write the counters as JSON at exit (default: stdout)\n"
    "  --quiet              no messages on stderr\n"
    "misbehaviour (each share in [0, 1], per frame, both directions, both protocols):\n"
    "  --drop P  --duplicate P  --reorder P  --corrupt P   --delay-ms D (each way)  --seed N\n"
    "  --freeze-after S [--freeze-for S]   stop everything (no I/O, no watchdog) for a while / forever\n"
    "  --die-after S                       exit abruptly (code 3)\n"
    "  --bcap-hiccup-every S --bcap-hiccup-ticks N   the slave-mode servo skips N ticks every S seconds\n"
    "  --controller rc7m|rc8  the b-CAP controller played (default rc7m): its provider, call\n"
    "                       sequence and formats, and its slave cycle (1 ms RC7M, 8 ms RC8)\n"
    "  --bcap-period-ms N   the slave cycle alone: 1 or 8 (8 implies --controller rc8)\n"
    "  --bcap-watchdog-ms MS  release the client that holds slave mode when it sends nothing for\n"
    "                       MS ms: slave mode left (0x83201487), arm given back, motor off (default 100)\n"
    "signals: SIGUSR1 presses the e-stop input, SIGUSR2 releases it (an ACK then clears the latch).\n"
    "On start it prints one line: 'ready stream=PORT bcap=PORT'.\n";

struct Args {
  std::string config, host = "127.0.0.1", stream = "udp", bcap = "udp", stats, key;
  int stream_port = 5010, bcap_port = 5007, delay_ticks = 0, hiccup_ticks = 0, bcap_period = 1;
  double watchdog_ms = 3.0, duration = 0, drop = 0, dup = 0, reorder = 0, corrupt = 0;
  double freeze_after = -1, freeze_for = -1, die_after = -1, hiccup_every = 0, bcap_watchdog_ms = 100;
  bool rc8 = false;
  unsigned long seed = 1;
  bool realtime = false, quiet = false;
};

bool parse(int argc, char** argv, Args& a, std::string& err) {
  for (int i = 1; i < argc; ++i) {
    const std::string s = argv[i];
    auto str = [&](std::string& out) {
      if (i + 1 >= argc) return err = s + " needs a value", false;
      out = argv[++i];
      return true;
    };
    auto num = [&](double& out, double lo, double hi) {
      std::string v;
      if (!str(v)) return false;
      char* end = nullptr;
      out = std::strtod(v.c_str(), &end);
      if (!end || *end || !(out >= lo && out <= hi)) return err = s + " must be a number in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]", false;
      return true;
    };
    double d = 0;
    if (s == "--help" || s == "-h") {
      std::fputs(kUsage, stdout);
      std::exit(0);
    } else if (s == "--config") { if (!str(a.config)) return false; }
    else if (s == "--host") { if (!str(a.host)) return false; }
    else if (s == "--stream") { if (!str(a.stream)) return false; }
    else if (s == "--bcap") { if (!str(a.bcap)) return false; }
    else if (s == "--stats") { if (!str(a.stats)) return false; }
    else if (s == "--key") { if (!str(a.key)) return false; }
    else if (s == "--stream-port") { if (!num(d, 0, 65535)) return false; a.stream_port = static_cast<int>(d); }
    else if (s == "--bcap-port") { if (!num(d, 0, 65535)) return false; a.bcap_port = static_cast<int>(d); }
    else if (s == "--watchdog-ms") { if (!num(a.watchdog_ms, 1, 10000)) return false; }
    else if (s == "--duration") { if (!num(a.duration, 0, 1e7)) return false; }
    else if (s == "--drop") { if (!num(a.drop, 0, 1)) return false; }
    else if (s == "--duplicate") { if (!num(a.dup, 0, 1)) return false; }
    else if (s == "--reorder") { if (!num(a.reorder, 0, 1)) return false; }
    else if (s == "--corrupt") { if (!num(a.corrupt, 0, 1)) return false; }
    else if (s == "--delay-ms") { if (!num(d, 0, 1000)) return false; a.delay_ticks = static_cast<int>(std::lround(d)); }
    else if (s == "--seed") { if (!num(d, 0, 4e9)) return false; a.seed = static_cast<unsigned long>(d); }
    else if (s == "--freeze-after") { if (!num(a.freeze_after, 0, 1e7)) return false; }
    else if (s == "--freeze-for") { if (!num(a.freeze_for, 0, 1e7)) return false; }
    else if (s == "--die-after") { if (!num(a.die_after, 0, 1e7)) return false; }
    else if (s == "--bcap-hiccup-every") { if (!num(a.hiccup_every, 0, 1e7)) return false; }
    else if (s == "--bcap-period-ms") {
      if (!num(d, 1, 8) || (d != 1 && d != 8)) return err = "--bcap-period-ms must be 1 or 8", false;
      a.bcap_period = static_cast<int>(d);
      a.rc8 = a.bcap_period == 8;
    }
    else if (s == "--controller") {
      std::string c;
      if (!str(c)) return false;
      if (c != "rc7m" && c != "rc8") return err = "--controller must be rc7m or rc8", false;
      a.rc8 = c == "rc8";
      a.bcap_period = a.rc8 ? 8 : 1;
    }
    else if (s == "--bcap-watchdog-ms") { if (!num(a.bcap_watchdog_ms, 1, 60000)) return false; }
    else if (s == "--bcap-hiccup-ticks") { if (!num(d, 0, 10000)) return false; a.hiccup_ticks = static_cast<int>(d); }
    else if (s == "--realtime") a.realtime = true;
    else if (s == "--quiet") a.quiet = true;
    else return err = "unknown argument '" + s + "'", false;
  }
  if (a.config.empty()) return err = "--config FILE is required", false;
  for (const std::string* t : {&a.stream, &a.bcap})
    if (*t != "udp" && *t != "tcp" && *t != "off") return err = "--stream / --bcap must be udp, tcp or off", false;
  if (a.stream == "off" && a.bcap == "off") return err = "both servers off: nothing to serve", false;
  return true;
}

/// Misbehaviour on purpose: drop, duplicate, reorder, corrupt and delay frames.
/// Fixed pool (no allocation per frame).
class Injector {
 public:
  struct Counts {
    std::uint64_t passed = 0, dropped = 0, duplicated = 0, reordered = 0, corrupted = 0, delayed = 0;
  };
  Injector(const Args& a, unsigned long seed) : a_(a), rng_(seed) {}
  /// Take one frame received (or to be sent) at tick t; `addr`: its sender or destination (b-CAP over UDP).
  void push(std::int64_t t, const std::uint8_t* p, std::size_t n, const sockaddr_in* addr = nullptr) noexcept {
    if (n > kFrame) return;
    if (u() < a_.drop) {
      ++c_.dropped;
      return;
    }
    int copies = 1;
    if (u() < a_.dup) {
      copies = 2;
      ++c_.duplicated;
    }
    std::int64_t release = t + a_.delay_ticks;
    if (a_.delay_ticks > 0) ++c_.delayed;
    if (u() < a_.reorder) {
      release += 2;  // the next frames overtake this one
      ++c_.reordered;
    }
    const bool flip = u() < a_.corrupt;
    if (flip) ++c_.corrupted;
    for (int k = 0; k < copies; ++k) {
      Slot* s = free_slot();
      if (!s) return;  // pool full: a drop
      std::memcpy(s->data, p, n);
      s->n = n;
      s->addr = addr ? *addr : sockaddr_in{};
      s->release = release;
      s->order = order_++;
      if (flip && k == 0) s->data[std::uniform_int_distribution<std::size_t>(0, n - 1)(rng_)] ^= static_cast<std::uint8_t>(1u << (rng_() % 8));
    }
  }
  /// Next frame due at tick t (oldest first), or 0.
  std::size_t pop(std::int64_t t, std::uint8_t* out, sockaddr_in* addr = nullptr) noexcept {
    Slot* best = nullptr;
    for (Slot& s : pool_)
      if (s.n && s.release <= t && (!best || s.release < best->release || (s.release == best->release && s.order < best->order)))
        best = &s;
    if (!best) return 0;
    const std::size_t n = best->n;
    std::memcpy(out, best->data, n);
    if (addr) *addr = best->addr;
    best->n = 0;
    ++c_.passed;
    return n;
  }
  const Counts& counts() const noexcept { return c_; }

 private:
  static constexpr std::size_t kFrame = bcap::kMaxPacket;
  struct Slot {
    std::uint8_t data[kFrame];
    std::size_t n = 0;
    sockaddr_in addr{};
    std::int64_t release = 0;
    std::uint64_t order = 0;
  };
  Slot* free_slot() noexcept {
    for (Slot& s : pool_)
      if (!s.n) return &s;
    return nullptr;
  }
  double u() noexcept { return std::uniform_real_distribution<double>(0.0, 1.0)(rng_); }
  const Args& a_;
  std::mt19937_64 rng_;
  Slot pool_[64];
  std::uint64_t order_ = 0;
  Counts c_;
};

constexpr double kDeg = M_PI / 180.0;

struct Emu {
  const Args& a;
  EngineConfig cfg;
  int n;
  double dt;
  Plant plant;
  SimDrive sim;
  DriveState st;
  // what the RC7M side's amplifiers drive: motor current [A] (its wire unit; the plant takes tau = G Kt i)
  struct CurrentCommand {
    VectorJ current;
    bool motor_on = false;
    explicit CurrentCommand(int n) : current(VectorJ::Zero(n)) {}
  } cmd;
  FrameLink stream_link, bcap_link;
  auth::Key key;
  std::uint64_t session;  // this RC7M side's session id (random, never 0)
  Injector stream_in, stream_out, bcap_in, bcap_out;
  std::int64_t tick = 0;
  // stream side
  std::uint32_t last_applied = 0, state_seq = 0;
  stream::CommandFrame applied{};
  bool have_cmd = false, watchdog_latched = false, estop_latched = false, estop_input = false;
  int since_cmd = 0, watchdog_ticks;
  std::int64_t last_cmd_wall_us = 0;
  struct {
    std::uint64_t received = 0, applied = 0, corrupt = 0, stale = 0, out_of_order_applied = 0, states_sent = 0;
    std::uint64_t watchdog_trips = 0, estops = 0, acks = 0, servo_ticks = 0, velocity_ticks = 0;
    std::uint64_t foreign = 0, peer_locks = 0, other_session = 0, hellos = 0;
    int last_trip_ticks = -1;
    double last_trip_wall_ms = -1;
  } sc;
  bool vel_active = false;  // velocity mode: the servo target integrates dq from the measured position
  VectorJ q_vel;
  double max_tick_gap_ms = 0.0;  // the longest wall time between two ticks (a stall of this process or the VM)
  // b-CAP side
  enum { kNoSlave = -1 };
  int slave_mode = kNoSlave;  // 0, 1, 2 (mode word >> 8), or none
  std::int32_t mode_word = 0;
  bool bcap_motor = false, slave_started = false, have_target = false;
  std::uint32_t bcap_error = 0;
  double queue[3][8] = {};
  int q_len = 0;
  double slot[8] = {};
  bool slot_new = false;
  // held mode-2 replies: who asked, under which serial, in which array type
  struct Held {
    std::uint16_t serial, reserved;
    int client;
    bool r4;
  };
  Held held[3];
  int held_n = 0, held_nv = 7;
  int hiccup_left = 0;
  VectorJ q_t, qd_t, qdd_t, q_t_prev, qd_t_prev, q_last, tau, acc, servo_int;
  struct {
    std::uint64_t requests = 0, malformed = 0, moves = 0, buf_full = 0, s_buf_full = 0, delay_errors = 0;
    std::uint64_t speed_errors = 0, clear_errors = 0, mode_changes = 0, motor_cmds = 0, unknown = 0;
    std::uint64_t retries = 0, watchdog_trips = 0, arm_refusals = 0, bad_format = 0, clients_refused = 0;
    std::int64_t last_request_tick = -1, watchdog_trip_tick = -1, last_move_tick = -1;
  } bc;
  // b-CAP clients (UDP: one per address; TCP: the one connection). Each has
  // its last reply, for Denso's retry rule: a request whose reserved field (or,
  // if 0, serial) names the request last answered gets that answer again.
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
  Client clients[kClients];
  int cur_client = -1;     // the client whose request is being handled
  int arm_owner = -1;      // TakeArm holder
  int slave_client = -1;   // who entered slave mode
  std::int32_t send_fmt = 0, recv_fmt = 0, recv_time_fmt = 0, recv_uio_size = 0;
  // the call sequence as the controller saw it (first kCalls non-slvMove calls and the first slvMove)
  static constexpr int kCalls = 64;
  char calls[kCalls][40] = {};
  int n_calls = 0;
  bool logged_move = false;
  double q_trip_deg[8] = {};  // the arm's pose when the b-CAP watchdog released it
  std::uint8_t rx[bcap::kMaxPacket], tx[bcap::kMaxPacket];

  Emu(const Args& args, const EngineConfig& c)
      : a(args), cfg(c), n(c.scenario.plant.n), dt(c.scenario.dt),
        plant(c.scenario.plant, c.scenario.payload, c.scenario.substeps), sim(plant, dt, c.scenario.quantise), st(n),
        cmd(n), stream_in(args, args.seed), stream_out(args, args.seed + 1), bcap_in(args, args.seed + 2),
        bcap_out(args, args.seed + 3), watchdog_ticks(std::max(1, static_cast<int>(std::lround(args.watchdog_ms * 1e-3 / c.scenario.dt)))),
        q_t(VectorJ::Zero(n)), qd_t(VectorJ::Zero(n)), qdd_t(VectorJ::Zero(n)), q_t_prev(VectorJ::Zero(n)),
        qd_t_prev(VectorJ::Zero(n)), q_last(VectorJ::Zero(n)), tau(VectorJ::Zero(n)), acc(VectorJ::Zero(n)), servo_int(VectorJ::Zero(n)) {
    q_vel = VectorJ::Zero(n);
    const std::string key_path = args.key.empty() ? auth::default_key_path() : args.key;
    if (a.stream != "off") {
      try {
        key = auth::load_or_create_key(key_path);
      } catch (const std::runtime_error&) {
        key = auth::load_key(key_path);  // another process created it at the same moment
      }
    }
    session = static_cast<std::uint64_t>(auth::random_id());
    plant.reset(c.start_q, VectorJ::Zero(n));
    sim.activate(0);
    sim.read(st);
    if (a.stream != "off")
      stream_link = FrameLink::listen(parse_transport(a.stream), a.host, a.stream_port, &StreamDrive::frame_length);
    if (a.bcap != "off") bcap_link = FrameLink::listen(parse_transport(a.bcap), a.host, a.bcap_port, &bcap::peek_length);
  }

  static std::int64_t wall_us() {
    timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return static_cast<std::int64_t>(ts.tv_sec) * 1000000 + ts.tv_nsec / 1000;
  }

  // ---------------------------------------------------------------- stream
  /// The peer may be replaced only when it has gone quiet: no command applied
  /// for 1 s (the watchdog has long cut motor power by then).
  bool peer_stale() const { return !stream_link.has_peer() || since_cmd > 1000; }

  void stream_receive() {
    long len;
    while ((len = stream_link.recv(rx, sizeof rx)) > 0) {
      if (!stream_link.from_peer()) {
        // Not the peer: only an authenticated frame takes a free (or stale)
        // link, at its hello; anything else is counted and dropped. No
        // last-sender-wins, and a TCP connect never displaces the peer.
        stream::CommandFrame f;
        if (stream::decode(rx, static_cast<std::size_t>(len), key, f) == stream::Error::kNone && peer_stale()) {
          stream_link.promote();
          ++sc.peer_locks;
          last_applied = 0;  // a new engine: its own sequence
          have_cmd = false;
          // and a new session, so no frame recorded from an earlier peer can be replayed to this one
          session = static_cast<std::uint64_t>(auth::random_id());
        } else {
          ++sc.foreign;
          continue;
        }
      }
      stream_in.push(tick, rx, static_cast<std::size_t>(len));
    }
    stream::CommandFrame f, best{};
    bool got = false;
    std::size_t m;
    while ((m = stream_in.pop(tick, rx)) > 0) {
      ++sc.received;
      if (stream::decode(rx, m, key, f) != stream::Error::kNone) {
        ++sc.corrupt;  // bit errors and frames not signed with the key
        continue;
      }
      if (f.session != session && f.session != 0) {
        ++sc.other_session;  // signed for another session of this side: a replay
        continue;
      }
      if (!stream::acceptable(f.seq, got ? best.seq : last_applied)) {
        ++sc.stale;
        continue;
      }
      if (f.session == 0) {  // a hello: the engine has not heard this side yet; never moves the arm
        ++sc.hellos;
        f.flags &= ~(stream::kCmdMotorOn | stream::kCmdPositionValid | stream::kCmdVelocityValid);
      }
      best = f;
      got = true;
    }
    if (got) {
      if (last_applied != 0 && !stream::newer(best.seq, last_applied)) ++sc.out_of_order_applied;  // never, by the check above
      last_applied = best.seq;
      applied = best;
      have_cmd = true;
      ++sc.applied;
      since_cmd = 0;
      last_cmd_wall_us = wall_us();
      if (best.flags & stream::kCmdAck) {
        ++sc.acks;
        watchdog_latched = false;
        if (!estop_input) estop_latched = false;
      }
      // velocity mode: the target advances by the increment of each command applied
      if (best.flags & stream::kCmdVelocityValid) {
        if (!vel_active) q_vel = st.q;
        vel_active = true;
        for (int i = 0; i < n; ++i) q_vel(i) += best.dq[i];
      } else {
        vel_active = false;
      }
    } else {
      ++since_cmd;
    }
  }

  bool stream_motor_on() const {
    return have_cmd && (applied.flags & stream::kCmdMotorOn) && !watchdog_latched && !estop_latched;
  }

  void stream_send() {
    if (a.stream == "off" || !stream_link.has_peer()) return;  // states go to the locked peer only
    sim.read(st);
    stream::StateFrame f;
    state_seq = stream::next_seq(state_seq);
    f.seq = state_seq;
    f.session = session;
    f.ack = last_applied;
    f.watchdog_us = static_cast<std::uint32_t>(watchdog_ticks * dt * 1e6);
    f.flags = (st.status & kStatusMotorOn ? stream::kStMotorOn : 0u) | (estop_latched ? stream::kStEstop : 0u) |
              (watchdog_latched ? stream::kStWatchdog : 0u) | (plant.faulted() ? stream::kStFault : 0u);
    for (int i = 0; i < n && i < stream::kJoints; ++i) {
      f.q[i] = st.q(i);
      f.current[i] = st.current(i);
      f.status[i] = st.status & (kStatusMotorOn | kStatusCurrentSaturated | kStatusFault);
      f.error[i] = watchdog_latched ? 0x57440000u : estop_latched ? 0x45530000u : st.error;  // "WD", "ES"
    }
    std::uint8_t b[stream::kStateSize];
    stream::encode(f, key, b);
    stream_out.push(tick, b, sizeof b);
    std::size_t m;
    while ((m = stream_out.pop(tick, b)) > 0)
      if (stream_link.send(b, m)) ++sc.states_sent;
  }

  // ---------------------------------------------------------------- b-CAP
  // Reply kinds: 0 VT_EMPTY, 1 I4 (handles, words), 2 a bare real array (R4 or
  // R8, nv values), 3 the slvMove answer in the receive format, 4 a BSTR.
  void reply(const bcap::Packet& req, std::uint32_t hr, int kind, std::int32_t ival = 0, const double* v = nullptr,
             int nv = 0, bool r4 = false, const char* str = nullptr, int client = -2) {
    bcap::Writer w(tx, sizeof tx);
    w.begin(req.serial, 0, hr);  // Denso's server answers with reserved 0
    if (kind == 0) w.add_empty();
    else if (kind == 1) w.add_i4(ival);
    else if (kind == 2) {
      if (r4) w.add_r4_array(v, nv);
      else w.add_r8_array(v, nv);
    } else if (kind == 3) {
      move_answer(w, r4, nv);
    } else if (kind == 4) {
      w.add_bstr(str ? str : "");
    }
    const std::size_t len = w.finish();
    if (!len) return;
    const int ci = client == -2 ? cur_client : client;
    if (ci >= 0) {
      Client& c = clients[ci];
      std::memcpy(c.cache, tx, len);
      c.cache_n = len;
      c.answered = req.serial;
      c.cached = true;
      bcap_out.push(tick, tx, len, &c.addr);
    } else {
      bcap_out.push(tick, tx, len);
    }
  }

  void angles_deg(double* out) const {
    for (int i = 0; i < 8; ++i) out[i] = 0.0;
    for (int i = 0; i < n; ++i) out[i] = st.q(i) / kDeg;
  }

  /// P pose of the flange: X, Y, Z [mm], Rx, Ry, Rz [deg] (R = Rz Ry Rx), Fig.
  void pose_p(double* out) {
    const Transform T = plant.dynamics().forward_kinematics(st.q);
    const Matrix3& R = T.R;
    const double ry = std::asin(std::clamp(-R(2, 0), -1.0, 1.0));
    const double rx = std::atan2(R(2, 1), R(2, 2)), rz = std::atan2(R(1, 0), R(0, 0));
    const double v[7] = {T.p(0) * 1e3, T.p(1) * 1e3, T.p(2) * 1e3, rx / kDeg, ry / kDeg, rz / kDeg, 0.0};
    std::memcpy(out, v, sizeof v);
  }
  /// T pose: X, Y, Z [mm], the orientation vector O (y axis), the approach vector A (z axis), Fig.
  void pose_t(double* out) {
    const Transform T = plant.dynamics().forward_kinematics(st.q);
    const double v[10] = {T.p(0) * 1e3, T.p(1) * 1e3, T.p(2) * 1e3, T.R(0, 1), T.R(1, 1), T.R(2, 1),
                          T.R(0, 2),    T.R(1, 2),    T.R(2, 2),    0.0};
    std::memcpy(out, v, sizeof v);
  }
  /// The slvMove answer: RC7M, or an RC8 asked for the pose alone, a bare array;
  /// otherwise Denso's VARIANT array, in its order: time stamp (I4), pose(s)
  /// (one R8 array), mini I/O (I4), user I/O (UI1 array), hand I/O (I4), motor
  /// current (R8 x 8).
  void move_answer(bcap::Writer& w, bool r4, int nv) {
    double j[8];
    angles_deg(j);
    if (!a.rc8 || recv_fmt == 0) {
      if (r4) w.add_r4_array(j, nv);
      else w.add_r8_array(j, nv);
      return;
    }
    double pose[18] = {};
    int np = 0;
    switch (recv_fmt & 0xF) {
      case 1: pose_p(pose); np = 7; break;
      case 2: std::memcpy(pose, j, sizeof j); np = 8; break;
      case 3: pose_t(pose); np = 10; break;
      case 4: pose_p(pose); std::memcpy(pose + 7, j, sizeof j); np = 15; break;
      case 5: pose_t(pose); std::memcpy(pose + 10, j, sizeof j); np = 18; break;
    }
    const bool ts = recv_fmt & 0x10, hand = recv_fmt & 0x20, cur = recv_fmt & 0x40, mini = recv_fmt & 0x100,
               user = recv_fmt & 0x200;
    const int count = 1 + ts + hand + cur + mini + user;
    if (count == 1) {
      w.add_r8_array(pose, np);
      return;
    }
    w.begin_variant_array(count);
    if (ts) w.elem_i4(static_cast<std::int32_t>(recv_time_fmt == 1 ? tick * 1000 : tick));  // ms or us
    w.elem_r8_array(pose, np);
    if (mini) w.elem_i4(0);
    if (user) {
      std::uint8_t zeros[256] = {};
      w.elem_ui1_array(zeros, std::clamp(recv_uio_size, 0, 256));
    }
    if (hand) w.elem_i4(0);
    if (cur) {
      double c[8] = {};
      for (int i = 0; i < n; ++i) c[i] = st.current(i);  // the motor current the servo applies [A]
      w.elem_r8_array(c, 8);
    }
    w.end_variant_array();
  }

  void leave_slave(std::uint32_t err) {
    if (err) bcap_error = err;
    slave_mode = kNoSlave;
    slave_client = -1;
    q_len = 0;
    slot_new = false;
    slave_started = false;
    // held mode-2 replies get the error
    for (int k = 0; k < held_n; ++k) {
      bcap::Packet p;
      p.serial = held[k].serial;
      p.reserved = held[k].reserved;
      reply(p, err ? err : bcap::kSOk, 0, 0, nullptr, 0, false, nullptr, held[k].client);
    }
    held_n = 0;
  }

  void log_call(const bcap::Packet& p) {
    if (n_calls >= kCalls) return;
    const char* names[] = {"", "Service_Start", "Service_Stop", "Controller_Connect", "Controller_Disconnect"};
    char what[40] = {};
    const std::int32_t id = static_cast<std::int32_t>(p.id);
    if (id >= 1 && id <= 4) std::snprintf(what, sizeof what, "%s", names[id]);
    else if (id == bcap::kControllerGetRobot) std::snprintf(what, sizeof what, "Controller_GetRobot");
    else if (id == bcap::kControllerGetTask) std::snprintf(what, sizeof what, "Controller_GetTask");
    else if (id == bcap::kControllerGetVariable) std::snprintf(what, sizeof what, "Controller_GetVariable");
    else if (id == bcap::kRobotGetVariable) std::snprintf(what, sizeof what, "Robot_GetVariable");
    else if (id == bcap::kVariableGetValue) std::snprintf(what, sizeof what, "Variable_GetValue");
    else if (id == bcap::kVariableRelease) std::snprintf(what, sizeof what, "Variable_Release");
    else if (id == bcap::kTaskStart) std::snprintf(what, sizeof what, "Task_Start");
    else if (id == bcap::kTaskStop) std::snprintf(what, sizeof what, "Task_Stop");
    else if (id == bcap::kTaskRelease) std::snprintf(what, sizeof what, "Task_Release");
    else if (id == bcap::kRobotRelease) std::snprintf(what, sizeof what, "Robot_Release");
    else if ((id == bcap::kRobotExecute || id == bcap::kControllerExecute) && p.argc > 1) {
      char cmd[24] = "?";
      (void)bcap::get_string(p.args[1], cmd, sizeof cmd);
      if (std::strcmp(cmd, "slvMove") == 0) {
        if (logged_move) return;
        logged_move = true;
      }
      std::snprintf(what, sizeof what, "%s %s", id == bcap::kRobotExecute ? "Robot_Execute" : "Controller_Execute", cmd);
    } else {
      std::snprintf(what, sizeof what, "id %d", id);
    }
    std::memcpy(calls[n_calls++], what, sizeof what);
  }

  /// The slvMove argument by the send format: a bare array of the pose (send
  /// format 0), or Denso's VARIANT array [pose R8, mini I/O I4, send user I/O
  /// (I4 offset, I4 size, UI1 array), receive user I/O (I4 offset, I4 size),
  /// hand I/O I4] in the order of its bits. False if it does not fit.
  bool move_target(const bcap::Arg& arg, double* v, bool& r4, int& nv) {
    int m = 0;
    if (send_fmt == 0 || !a.rc8) {
      const std::uint16_t base = arg.vt & ~bcap::kVtArray;
      r4 = base == bcap::kVtR4;
      if (!(arg.vt & bcap::kVtArray) || !(base == bcap::kVtR4 || base == bcap::kVtR8)) return false;
      if (!bcap::get_reals(arg, v, 8, m)) return false;
      nv = m;
      return a.rc8 ? (m == 8 && !r4) : (m == 7 || m == 8);  // RC8: J pose, 8 R8 values; RC7M: J1..J6 + 0 (+ 0)
    }
    const bool mini = send_fmt & 0x100, suser = send_fmt & 0x200, ruser = recv_fmt & 0x200, hand = send_fmt & 0x20;
    const int count = 1 + mini + 3 * suser + 2 * ruser + hand;
    if (arg.vt != (bcap::kVtVariant | bcap::kVtArray) || arg.count != static_cast<std::uint32_t>(count)) return false;
    bcap::Arg e;
    int k = 0;
    if (!bcap::variant_element(arg, k++, e) || e.vt != (bcap::kVtR8 | bcap::kVtArray) || !bcap::get_reals(e, v, 8, m) || m != 8)
      return false;
    r4 = false;
    nv = 8;
    std::int32_t iv = 0;
    auto int_elem = [&](std::int32_t& out) { return bcap::variant_element(arg, k++, e) && e.vt == bcap::kVtI4 && bcap::get_int(e, out); };
    if (mini && !int_elem(iv)) return false;
    if (suser) {
      std::int32_t off = 0, size = 0;
      if (!int_elem(off) || !int_elem(size)) return false;
      if (!bcap::variant_element(arg, k++, e) || e.vt != (bcap::kVtUi1 | bcap::kVtArray) || e.count != static_cast<std::uint32_t>(size))
        return false;
    }
    if (ruser) {
      std::int32_t off = 0, size = 0;
      if (!int_elem(off) || !int_elem(size) || size < 0 || size > 256) return false;
      recv_uio_size = size;
    }
    if (hand && !int_elem(iv)) return false;
    return true;
  }

  void handle_bcap(const bcap::Packet& p) {
    ++bc.requests;
    log_call(p);
    Client& cl = clients[cur_client];
    auto arg_int = [&](int k, std::int32_t& v) { return p.argc > k && bcap::get_int(p.args[k], v); };
    std::int32_t h = 0;
    switch (static_cast<std::int32_t>(p.id)) {
      case bcap::kServiceStart: {
        // option ",WDT=n,InvokeTimeout=n" (Denso's driver): WDT is the interval of
        // S_EXECUTING while a call runs (bcap_server.c), not a dead-client timer
        cl.started = true;
        char opt[128] = {};
        if (p.argc > 0 && !bcap::get_string(p.args[0], opt, sizeof opt)) return reply(p, bcap::kEInvalidArg, 0);
        if (const char* w = std::strstr(opt, "WDT=")) {
          const long v = std::strtol(w + 4, nullptr, 10);
          if (v < 1) return reply(p, bcap::kEInvalidArg, 0);
          cl.wdt_ms = static_cast<std::uint32_t>(v);
        }
        return reply(p, bcap::kSOk, 0);
      }
      case bcap::kServiceStop:
        release_client(cur_client);
        cl.started = false;
        return reply(p, bcap::kSOk, 0);
      case bcap::kControllerConnect: {
        // the provider names the controller kind
        const char* want = a.rc8 ? "CaoProv.DENSO.VRC" : "CaoProv.DENSO.RC7";
        if (p.argc < 2 || !bcap::string_equals(p.args[1], want)) return reply(p, bcap::kEInvalidArg, 0);
        return reply(p, bcap::kSOk, 1, 1);
      }
      case bcap::kControllerDisconnect: case bcap::kRobotRelease:
        return reply(p, arg_int(0, h) ? bcap::kSOk : bcap::kEInvalidArg, 0);
      case bcap::kTaskStart: case bcap::kTaskStop: case bcap::kTaskRelease:
        if (!(arg_int(0, h) && h == 2)) return reply(p, bcap::kEHandle, 0);
        if (static_cast<std::int32_t>(p.id) == bcap::kTaskStart) cl.task_running = true;
        else cl.task_running = false;
        return reply(p, bcap::kSOk, 0);
      case bcap::kVariableRelease:
        return reply(p, arg_int(0, h) && (h == 4 || h == 5) ? bcap::kSOk : bcap::kEHandle, 0);
      case bcap::kControllerGetTask: return reply(p, arg_int(0, h) && h == 1 ? bcap::kSOk : bcap::kEHandle, 1, 2);
      case bcap::kControllerGetRobot: return reply(p, arg_int(0, h) && h == 1 ? bcap::kSOk : bcap::kEHandle, 1, 3);
      case bcap::kControllerGetVariable:  // @VERSION, as Denso's driver reads it at start
        if (!(arg_int(0, h) && h == 1 && p.argc > 1 && bcap::string_equals(p.args[1], "@VERSION")))
          return reply(p, bcap::kEInvalidArg, 0);
        return reply(p, bcap::kSOk, 1, 5);
      case bcap::kRobotGetVariable:
        if (!(arg_int(0, h) && h == 3 && p.argc > 1 && bcap::string_equals(p.args[1], "@CURRENT_ANGLE")))
          return reply(p, bcap::kEInvalidArg, 0);
        return reply(p, bcap::kSOk, 1, 4);
      case bcap::kVariableGetValue: {
        if (arg_int(0, h) && h == 5) return reply(p, bcap::kSOk, 4, 0, nullptr, 0, false, a.rc8 ? "2.5.0" : "1.0.0");
        if (!(arg_int(0, h) && h == 4)) return reply(p, bcap::kEHandle, 0);
        double v[8];
        angles_deg(v);
        return reply(p, bcap::kSOk, 2, 0, v, 8, false);
      }
      case bcap::kControllerExecute: {
        if (!(arg_int(0, h) && h == 1 && p.argc > 1)) return reply(p, bcap::kEInvalidArg, 0);
        if (bcap::string_equals(p.args[1], "ClearError")) {
          ++bc.clear_errors;
          bcap_error = 0;
          return reply(p, bcap::kSOk, 0);
        }
        if (bcap::string_equals(p.args[1], "PutAutoMode")) return reply(p, bcap::kSOk, 0);
        ++bc.unknown;
        return reply(p, bcap::kENotImpl, 0);
      }
      case bcap::kRobotExecute: break;
      default:
        ++bc.unknown;
        return reply(p, bcap::kENotImpl, 0);
    }
    if (!(arg_int(0, h) && h == 3 && p.argc > 1)) return reply(p, bcap::kEHandle, 0);
    const bcap::Arg& c = p.args[1];
    std::int32_t param = 0;
    // While a client holds the arm, only it may move it (TakeArm's exclusivity)
    const bool moves_arm = bcap::string_equals(c, "Motor") || bcap::string_equals(c, "slvChangeMode") ||
                           bcap::string_equals(c, "slvMove") || bcap::string_equals(c, "slvSendFormat") ||
                           bcap::string_equals(c, "slvRecvFormat");
    if (moves_arm && arm_owner >= 0 && arm_owner != cur_client) {
      ++bc.arm_refusals;
      return reply(p, bcap::kEArmTaken, 0);
    }
    if (bcap::string_equals(c, "TakeArm")) {
      if (arm_owner >= 0 && arm_owner != cur_client) {
        ++bc.arm_refusals;
        return reply(p, bcap::kEArmTaken, 0);
      }
      arm_owner = cur_client;
      return reply(p, bcap::kSOk, 0);
    }
    if (bcap::string_equals(c, "GiveArm")) {
      if (arm_owner != cur_client) return reply(p, arm_owner < 0 ? bcap::kSOk : bcap::kEArmTaken, 0);
      if (slave_mode != kNoSlave) leave_slave(0);  // giving the arm back ends slave mode
      arm_owner = -1;
      return reply(p, bcap::kSOk, 0);
    }
    if (bcap::string_equals(c, "slvSendFormat") || bcap::string_equals(c, "slvRecvFormat")) {
      if (!a.rc8) return reply(p, bcap::kENotImpl, 0);  // the RC7M's slave mode has no formats (its driver sets none)
      if (slave_mode != kNoSlave) return reply(p, bcap::kEAccessDenied, 0);  // not while streaming
      const bool recv = bcap::string_equals(c, "slvRecvFormat");
      std::int32_t vals[2] = {0, 0};
      int m = 0;
      if (p.argc < 3 || !(bcap::get_int(p.args[2], vals[0]) || (bcap::get_ints(p.args[2], vals, 2, m) && m == 2)))
        return reply(p, bcap::kEInvalidArg, 0);
      if (!recv) {
        if (vals[0] & ~0x0320) return (void)++bc.bad_format, reply(p, bcap::kEInvalidArg, 0);
        send_fmt = vals[0];
      } else {
        const int pose = vals[0] & 0xF;
        if ((vals[0] & ~0x037F) || pose < 1 || pose > 5 || (m == 2 && (vals[1] < 0 || vals[1] > 1)))
          return (void)++bc.bad_format, reply(p, bcap::kEInvalidArg, 0);
        recv_fmt = vals[0];
        recv_time_fmt = m == 2 ? vals[1] : 0;
      }
      return reply(p, bcap::kSOk, 0);
    }
    if (bcap::string_equals(c, "Motor")) {
      ++bc.motor_cmds;
      if (!arg_int(2, param)) return reply(p, bcap::kEInvalidArg, 0);
      if (param && (estop_input || bcap_error)) return reply(p, bcap_error ? bcap_error : bcap::kEFail, 0);
      bcap_motor = param != 0;
      if (!bcap_motor) leave_slave(0);
      return reply(p, bcap::kSOk, 0);
    }
    if (bcap::string_equals(c, "slvGetMode")) return reply(p, bcap::kSOk, 1, slave_mode == kNoSlave ? 0 : mode_word);
    if (bcap::string_equals(c, "slvChangeMode")) {
      if (!arg_int(2, param)) return reply(p, bcap::kEInvalidArg, 0);
      ++bc.mode_changes;
      if (param == 0) {
        leave_slave(0);
        return reply(p, bcap::kSOk, 0);
      }
      const int mode = (param >> 8) & 0xF, pose = param & 0xF;
      if (pose != 2 || mode > 2 || (param & ~0xF0F)) return reply(p, bcap::kEInvalidArg, 0);  // joint pose type only
      if (!bcap_motor) return reply(p, bcap::kEMotorOff, 0);
      if (bcap_error) return reply(p, bcap_error, 0);
      if (a.rc8 && arm_owner != cur_client) return reply(p, bcap::kENotTakeArm, 0);
      if (!a.rc8 && !cl.task_running) return reply(p, bcap::kENoSlaveTask, 0);
      slave_mode = mode;
      slave_client = cur_client;
      mode_word = param;
      q_len = 0;
      held_n = 0;
      slot_new = false;
      slave_started = false;
      for (int i = 0; i < n; ++i) q_t(i) = plant.q()(i);
      q_t_prev = q_t;
      q_last = q_t;
      qd_t.setZero();
      qd_t_prev.setZero();
      have_target = true;
      return reply(p, bcap::kSOk, 0);
    }
    if (bcap::string_equals(c, "slvMove")) {
      ++bc.moves;
      double v[8] = {};
      bool r4 = false;
      int nv = 0;
      if (p.argc < 3 || !move_target(p.args[2], v, r4, nv)) return (void)++bc.bad_format, reply(p, bcap::kEInvalidArg, 0);
      for (int i = 0; i < n; ++i)
        if (!std::isfinite(v[i])) return reply(p, bcap::kEInvalidArg, 0);
      if (bcap_error) return reply(p, bcap_error, 0);
      if (slave_mode == kNoSlave) return reply(p, bcap::kENotSlave, 0);
      if (a.rc8 && arm_owner != cur_client) return reply(p, bcap::kENotTakeArm, 0);
      bc.last_move_tick = tick;
      if (slave_mode == 1) {  // one slot, overwritten
        std::memcpy(slot, v, sizeof slot);
        slot_new = true;
        slave_started = true;
        return reply(p, bcap::kSOk, 3, 0, nullptr, nv, r4);
      }
      if (q_len == 3) {
        if (slave_mode == 0) {
          ++bc.buf_full;
          return reply(p, bcap::kEBufFull, 3, 0, nullptr, nv, r4);
        }
        if (held_n == 3) return reply(p, bcap::kEBufFull, 3, 0, nullptr, nv, r4);
      }
      if (q_len < 3) {
        std::memcpy(queue[q_len++], v, sizeof queue[0]);
      } else {  // mode 2, full: keep it and hold the reply until a slot frees
        held[held_n++] = Held{p.serial, p.reserved, cur_client, r4};
        held_nv = nv;
        std::memcpy(queue[2], v, sizeof queue[0]);  // newest wins the last slot
        return;
      }
      slave_started = true;
      if (slave_mode == 0 && q_len == 3) {
        ++bc.s_buf_full;
        return reply(p, bcap::kSBufFull, 3, 0, nullptr, nv, r4);
      }
      return reply(p, bcap::kSOk, 3, 0, nullptr, nv, r4);
    }
    ++bc.unknown;
    return reply(p, bcap::kENotImpl, 0);
  }

  /// A client is gone (Service_Stop, or silent past the watchdog): what it held
  /// is released, as Denso's server releases a client's objects.
  void release_client(int ci) {
    if (ci < 0) return;
    if (slave_client == ci) {
      leave_slave(0);
      bcap_motor = false;  // densort's emulator: motor off (brakes), the safe reading of the release
    }
    if (arm_owner == ci) arm_owner = -1;
    clients[ci].task_running = false;
  }

  int client_for(const sockaddr_in& from, bool udp) {
    if (!udp) {  // TCP: the connection is the client
      clients[0].used = true;
      return 0;
    }
    int free_slot = -1;
    for (int k = 0; k < kClients; ++k) {
      if (clients[k].used && clients[k].addr.sin_addr.s_addr == from.sin_addr.s_addr && clients[k].addr.sin_port == from.sin_port)
        return k;
      if (!clients[k].used && free_slot < 0) free_slot = k;
    }
    if (free_slot < 0) {  // the oldest silent client that holds nothing makes room
      for (int k = 0; k < kClients; ++k)
        if (k != slave_client && k != arm_owner && (free_slot < 0 || clients[k].last_tick < clients[free_slot].last_tick))
          free_slot = k;
      if (free_slot < 0) return -1;
    }
    clients[free_slot] = Client{};
    clients[free_slot].used = true;
    clients[free_slot].addr = from;
    return free_slot;
  }

  void bcap_receive() {
    const bool udp = a.bcap == "udp";
    long len;
    while ((len = bcap_link.recv(rx, sizeof rx)) > 0) {
      if (!udp && !bcap_link.from_peer()) {
        if (bcap_link.has_peer()) continue;  // one TCP client; a second connection is never served
        bcap_link.promote();
        clients[0] = Client{};
      }
      const sockaddr_in from = bcap_link.last_sender();
      bcap_in.push(tick, rx, static_cast<std::size_t>(len), &from);
    }
    std::size_t m;
    bcap::Packet p;
    sockaddr_in from{};
    while ((m = bcap_in.pop(tick, rx, &from)) > 0) {
      if (bcap::decode(rx, m, p) != bcap::Error::kNone) {
        ++bc.malformed;  // refused, no reply: the client times out or resends
        continue;
      }
      cur_client = client_for(from, udp);
      if (cur_client < 0) {
        ++bc.clients_refused;
        continue;
      }
      Client& c = clients[cur_client];
      c.last_tick = tick;
      bc.last_request_tick = tick;
      // Denso's retry rule: reserved (or, when 0, the serial) naming the request
      // answered last is a retry: the same answer under the new serial, not a second run
      const std::uint16_t names = p.reserved ? p.reserved : p.serial;
      if (c.cached && names == c.answered && p.id != bcap::kServiceStart) {
        ++bc.retries;
        std::memcpy(tx, c.cache, c.cache_n);
        wire_put16(tx + 5, p.serial);
        bcap_out.push(tick, tx, c.cache_n, &c.addr);
        continue;
      }
      handle_bcap(p);
    }
    cur_client = -1;
  }

  static void wire_put16(std::uint8_t* b, std::uint16_t v) {
    b[0] = static_cast<std::uint8_t>(v);
    b[1] = static_cast<std::uint8_t>(v >> 8);
  }

  void bcap_send() {
    std::size_t m;
    sockaddr_in to{};
    while ((m = bcap_out.pop(tick, tx, &to)) > 0) {
      if (a.bcap == "udp") bcap_link.send_to(tx, m, to);
      else bcap_link.send(tx, m);
    }
  }

  /// The b-CAP watchdog: the client that holds slave mode sent nothing for
  /// bcap_watchdog_ms: it is released (slave mode left with 0x83201487, motor
  /// off, the arm given back). Outside slave mode nothing streams, so nothing
  /// is watched (a set-up call may take its time).
  void bcap_watchdog() {
    const int ci = slave_client;
    if (ci < 0) return;
    const std::int64_t limit = std::max<std::int64_t>(1, std::llround(a.bcap_watchdog_ms * 1e-3 / dt));
    if (tick - clients[ci].last_tick < limit) return;
    ++bc.watchdog_trips;
    bc.watchdog_trip_tick = tick;
    for (int i = 0; i < n; ++i) q_trip_deg[i] = plant.q()(i) / kDeg;
    bcap_error = bcap::kEClientLost;
    release_client(ci);
  }

  /// One servo tick of slave mode: take a target per the mode's buffer rule.
  void bcap_servo_tick() {
    if (slave_mode == kNoSlave) return;
    if (a.bcap_period > 1 && tick % a.bcap_period != 0) {  // RC8: between slave cycles, interpolate
      q_t += qd_t * dt;
      qdd_t.setZero();
      return;
    }
    if (hiccup_left > 0) {
      --hiccup_left;
      return;
    }
    if (a.hiccup_every > 0 && a.hiccup_ticks > 0 && tick > 0 &&
        tick % std::max<std::int64_t>(1, std::llround(a.hiccup_every / dt)) == 0) {
      hiccup_left = a.hiccup_ticks - 1;
      return;
    }
    double next[8];
    bool have = false;
    if (slave_mode == 1) {
      if (slot_new) {
        std::memcpy(next, slot, sizeof next);
        slot_new = false;
        have = true;
      }
    } else if (q_len > 0) {
      std::memcpy(next, queue[0], sizeof next);
      for (int k = 1; k < q_len; ++k) std::memcpy(queue[k - 1], queue[k], sizeof queue[0]);
      --q_len;
      have = true;
      if (held_n > 0) {  // mode 2: a slot freed, release the oldest held reply
        bcap::Packet p;
        p.serial = held[0].serial;
        p.reserved = held[0].reserved;
        const Held h = held[0];
        for (int k = 1; k < held_n; ++k) held[k - 1] = held[k];
        --held_n;
        ++q_len;  // its target already sits in the last slot
        reply(p, bcap::kSOk, 3, 0, nullptr, held_nv, h.r4, nullptr, h.client);  // in the request's own type (R8 to R8)
      }
    } else if (slave_started) {
      ++bc.delay_errors;
      leave_slave(bcap::kECmdDelay);  // "command value creation delay"
      return;
    }
    const double T = dt * a.bcap_period;  // the slave cycle
    qd_t_prev = qd_t;
    if (a.bcap_period > 1) {
      // RC8 (8 ms): the segment from the last target to this one is interpolated
      // over the coming cycle (one slave cycle of latency)
      q_t_prev = q_last;
      if (have)
        for (int i = 0; i < n; ++i) q_last(i) = next[i] * kDeg;
      q_t = q_t_prev;
      qd_t = (q_last - q_t_prev) / T;
    } else {
      q_t_prev = q_t;
      if (have)
        for (int i = 0; i < n; ++i) q_t(i) = next[i] * kDeg;
      qd_t = (q_t - q_t_prev) / T;
    }
    qdd_t = (qd_t - qd_t_prev) / T;
    const VectorJ qd_max = cfg.scenario.plant.qd_max();
    for (int i = 0; i < n; ++i)
      if (std::abs(qd_t(i)) > qd_max(i)) {
        ++bc.speed_errors;
        if (!a.quiet)
          std::fprintf(stderr, "densort-rc7m-emu: speed limit on joint %d: target %.4f -> %.4f deg, %.3f rad/s > %.3f (tick %lld)\n",
                       i + 1, q_t_prev(i) / kDeg, q_t(i) / kDeg, qd_t(i), qd_max(i), static_cast<long long>(tick));
        q_t = q_t_prev;
        qd_t.setZero();
        leave_slave(bcap::kESpeedLimit);
        return;
      }
  }

  /// The RC7M's own position servo: computed torque with the true model,
  /// 20 Hz critically damped, on the slave-mode target.
  void bcap_servo_current(CurrentCommand& c) {
    const double w = 2 * M_PI * 20.0;
    acc = qdd_t + w * w * (q_t - plant.q()) + 2 * w * (qd_t - plant.qd());
    if (slave_mode == kNoSlave) acc = w * w * (q_t - plant.q()) - 2 * w * plant.qd();  // hold
    plant.dynamics().inverse_dynamics(plant.q(), plant.qd(), acc, tau);
    const RobotModel& m = cfg.scenario.plant;
    for (int i = 0; i < n; ++i) c.current(i) = tau(i) / (m.drive[i].gear_ratio * m.drive[i].torque_constant);
  }

  // ---------------------------------------------------------------- tick
  void step() {
    estop_input = g_estop.load();
    if (estop_input && !estop_latched) {
      estop_latched = true;
      ++sc.estops;
      bcap_motor = false;
      leave_slave(0);
    }
    if (a.stream != "off") stream_receive();
    if (a.bcap != "off") bcap_receive();
    // watchdog: motor power on and no valid new command for watchdog_ticks ticks
    const bool stream_on = stream_motor_on();
    if (stream_on && since_cmd >= watchdog_ticks && !watchdog_latched) {
      watchdog_latched = true;
      ++sc.watchdog_trips;
      sc.last_trip_ticks = since_cmd;
      sc.last_trip_wall_ms = (wall_us() - last_cmd_wall_us) * 1e-3;
    }
    if (a.bcap != "off") {
      bcap_watchdog();
      bcap_servo_tick();
    }
    // plant
    const bool bcap_on = bcap_motor && have_target && !estop_latched;
    if (bcap_on) {
      bcap_servo_current(cmd);
      cmd.motor_on = true;
    } else if (stream_motor_on()) {
      // feed-forward current, plus the RC7M's own servo PID on q_target when the
      // command says POSITION_VALID (gains 0 by default, as the manufacturer advises)
      const bool velocity = vel_active && (applied.flags & stream::kCmdVelocityValid) != 0;
      const bool servo = velocity || (applied.flags & stream::kCmdPositionValid) != 0;
      for (int i = 0; i < n; ++i) {
        double c = applied.current[i];
        if (servo) {
          const double e = (velocity ? q_vel(i) : applied.q_target[i]) - st.q(i);
          servo_int(i) += e * dt;
          c += applied.kp[i] * e + applied.ki[i] * servo_int(i) - applied.kd[i] * plant.qd()(i);
        }
        cmd.current(i) = c;
      }
      if (velocity) ++sc.velocity_ticks;
      if (servo) ++sc.servo_ticks;
      else servo_int.setZero();
      cmd.motor_on = true;
    } else {
      servo_int.setZero();
      cmd.current.setZero();
      cmd.motor_on = false;
    }
    sim.write_current(cmd.current, cmd.motor_on);
    sim.read(st);
    stream_send();
    if (a.bcap != "off") bcap_send();
    ++tick;
  }
};

void print_stats(const Emu& e, const Args& a, double wall_s) {
  std::FILE* f = a.stats.empty() ? stdout : std::fopen(a.stats.c_str(), "w");
  if (!f) {
    std::fprintf(stderr, "densort-rc7m-emu: cannot write %s\n", a.stats.c_str());
    return;
  }
  const auto& si = e.stream_in.counts();
  const auto& so = e.stream_out.counts();
  std::fprintf(f, "{\"ticks\": %lld, \"wall_s\": %.3f, \"max_tick_gap_ms\": %.3f, \"watchdog_ms\": %.3f, \"motor_on\": %s, \"q_deg\": [",
               static_cast<long long>(e.tick), wall_s, e.max_tick_gap_ms, e.watchdog_ticks * e.dt * 1e3,
               (e.st.status & kStatusMotorOn) ? "true" : "false");
  for (int i = 0; i < e.n; ++i) std::fprintf(f, "%s%.6f", i ? ", " : "", e.plant.q()(i) / kDeg);
  std::fprintf(f,
               "],\n \"stream\": {\"received\": %llu, \"applied\": %llu, \"corrupt\": %llu, \"stale\": %llu, "
               "\"out_of_order_applied\": %llu, \"states_sent\": %llu, \"last_applied_seq\": %u, \"watchdog_trips\": %llu, "
               "\"last_trip_ticks\": %d, \"last_trip_wall_ms\": %.3f, \"estops\": %llu, \"acks\": %llu, \"servo_ticks\": %llu,\n"
               "   \"velocity_ticks\": %llu, \"foreign\": %llu, \"peer_locks\": %llu, \"other_session\": %llu, \"hellos\": %llu,\n"
               "   \"inject_in\": {\"dropped\": %llu, \"duplicated\": %llu, \"reordered\": %llu, \"corrupted\": %llu, \"delayed\": %llu},\n"
               "   \"inject_out\": {\"dropped\": %llu, \"duplicated\": %llu, \"reordered\": %llu, \"corrupted\": %llu, \"delayed\": %llu}},\n",
               (unsigned long long)e.sc.received, (unsigned long long)e.sc.applied, (unsigned long long)e.sc.corrupt,
               (unsigned long long)e.sc.stale, (unsigned long long)e.sc.out_of_order_applied,
               (unsigned long long)e.sc.states_sent, e.last_applied, (unsigned long long)e.sc.watchdog_trips,
               e.sc.last_trip_ticks, e.sc.last_trip_wall_ms, (unsigned long long)e.sc.estops,
               (unsigned long long)e.sc.acks, (unsigned long long)e.sc.servo_ticks, (unsigned long long)e.sc.velocity_ticks,
               (unsigned long long)e.sc.foreign, (unsigned long long)e.sc.peer_locks, (unsigned long long)e.sc.other_session,
               (unsigned long long)e.sc.hellos, (unsigned long long)si.dropped, (unsigned long long)si.duplicated,
               (unsigned long long)si.reordered, (unsigned long long)si.corrupted, (unsigned long long)si.delayed,
               (unsigned long long)so.dropped, (unsigned long long)so.duplicated, (unsigned long long)so.reordered,
               (unsigned long long)so.corrupted, (unsigned long long)so.delayed);
  const auto& bi = e.bcap_in.counts();
  const auto& bo = e.bcap_out.counts();
  std::fprintf(f,
               " \"bcap\": {\"controller\": \"%s\", \"requests\": %llu, \"malformed\": %llu, \"moves\": %llu, \"e_buf_full\": %llu, "
               "\"s_buf_full\": %llu, \"delay_errors\": %llu, \"speed_errors\": %llu, \"clear_errors\": %llu, "
               "\"mode_changes\": %llu, \"motor_cmds\": %llu, \"unknown\": %llu, \"slave_mode\": %d, \"error\": %u, "
               "\"motor\": %s,\n   \"retries\": %llu, \"watchdog_ms\": %.1f, \"watchdog_trips\": %llu, \"watchdog_trip_tick\": %lld, "
               "\"last_request_tick\": %lld, \"last_move_tick\": %lld, \"arm_refusals\": %llu, \"bad_format\": %llu, "
               "\"clients_refused\": %llu, \"send_format\": %d, \"recv_format\": %d,\n"
               "   \"inject_in\": {\"dropped\": %llu, \"duplicated\": %llu, \"reordered\": %llu, \"corrupted\": %llu, \"delayed\": %llu},\n"
               "   \"inject_out\": {\"dropped\": %llu, \"duplicated\": %llu, \"reordered\": %llu, \"corrupted\": %llu, \"delayed\": %llu},\n"
               "   \"calls\": [",
               a.rc8 ? "rc8" : "rc7m", (unsigned long long)e.bc.requests, (unsigned long long)e.bc.malformed, (unsigned long long)e.bc.moves,
               (unsigned long long)e.bc.buf_full, (unsigned long long)e.bc.s_buf_full,
               (unsigned long long)e.bc.delay_errors, (unsigned long long)e.bc.speed_errors,
               (unsigned long long)e.bc.clear_errors, (unsigned long long)e.bc.mode_changes,
               (unsigned long long)e.bc.motor_cmds, (unsigned long long)e.bc.unknown, e.slave_mode, e.bcap_error,
               e.bcap_motor ? "true" : "false", (unsigned long long)e.bc.retries, a.bcap_watchdog_ms,
               (unsigned long long)e.bc.watchdog_trips, (long long)e.bc.watchdog_trip_tick, (long long)e.bc.last_request_tick,
               (long long)e.bc.last_move_tick, (unsigned long long)e.bc.arm_refusals, (unsigned long long)e.bc.bad_format,
               (unsigned long long)e.bc.clients_refused, e.send_fmt, e.recv_fmt,
               (unsigned long long)bi.dropped, (unsigned long long)bi.duplicated, (unsigned long long)bi.reordered,
               (unsigned long long)bi.corrupted, (unsigned long long)bi.delayed, (unsigned long long)bo.dropped,
               (unsigned long long)bo.duplicated, (unsigned long long)bo.reordered, (unsigned long long)bo.corrupted,
               (unsigned long long)bo.delayed);
  for (int k = 0; k < e.n_calls; ++k) std::fprintf(f, "%s\"%s\"", k ? ", " : "", e.calls[k]);
  std::fprintf(f, "],\n   \"q_deg_at_trip\": [");
  for (int i = 0; i < e.n; ++i) std::fprintf(f, "%s%.6f", i ? ", " : "", e.q_trip_deg[i]);
  std::fprintf(f, "]}}\n");
  if (f != stdout) std::fclose(f);
  else std::fflush(stdout);
}

void add_ns(timespec& t, long ns) {
  t.tv_nsec += ns;
  while (t.tv_nsec >= 1000000000L) {
    t.tv_nsec -= 1000000000L;
    ++t.tv_sec;
  }
}

}  // namespace

int main(int argc, char** argv) {
  Args a;
  std::string err;
  if (!parse(argc, argv, a, err)) {
    std::fprintf(stderr, "densort-rc7m-emu: %s\n\n%s", err.c_str(), kUsage);
    return 2;
  }
  EngineConfig cfg;
  try {
    cfg = load_engine_config(a.config);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "densort-rc7m-emu: config refused: %s\n", e.what());
    return 2;
  }
  std::unique_ptr<Emu> emu;
  try {
    emu = std::make_unique<Emu>(a, cfg);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "densort-rc7m-emu: %s\n", e.what());
    return 4;
  }
  std::signal(SIGINT, on_stop);
  std::signal(SIGTERM, on_stop);
  std::signal(SIGUSR1, on_estop);
  std::signal(SIGUSR2, on_estop);
  std::signal(SIGPIPE, SIG_IGN);
  if (a.realtime) {
    sched_param sp{};
    sp.sched_priority = 80;
    // lock memory first, under normal scheduling: populating every page takes
    // milliseconds in the kernel, and at SCHED_FIFO it would shut out whatever
    // shares this CPU
    const bool locked = mlockall(MCL_CURRENT | MCL_FUTURE) == 0;
    const bool ok = locked && pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp) == 0;
    if (!ok && !a.quiet) std::fprintf(stderr, "densort-rc7m-emu: warning: --realtime not permitted here\n");
  }
  std::printf("ready stream=%d bcap=%d\n", emu->stream_link.open() ? emu->stream_link.port() : 0,
              emu->bcap_link.open() ? emu->bcap_link.port() : 0);
  std::fflush(stdout);
  if (!a.quiet)
    std::fprintf(stderr, "densort-rc7m-emu: serving (stream %s, b-CAP %s, watchdog %.1f ms, scenario %s)\n",
                 a.stream.c_str(), a.bcap.c_str(), emu->watchdog_ticks * emu->dt * 1e3, cfg.scenario.name.c_str());
  const long period = std::lround(emu->dt * 1e9);
  const std::int64_t max_ticks = a.duration > 0 ? std::llround(a.duration / emu->dt) : -1;
  timespec next, start;
  clock_gettime(CLOCK_MONOTONIC, &next);
  start = next;
  timespec last_tick = start;
  bool frozen_done = false;
  while (!g_stop.load() && (max_ticks < 0 || emu->tick < max_ticks)) {
    const double t = emu->tick * emu->dt;
    if (a.die_after >= 0 && t >= a.die_after) {
      std::fflush(stdout);
      _exit(3);  // abrupt: no goodbye on any link
    }
    if (a.freeze_after >= 0 && t >= a.freeze_after && !frozen_done) {
      frozen_done = true;
      if (a.freeze_for < 0) {
        while (!g_stop.load()) pause();
        break;
      }
      timespec ts{static_cast<time_t>(a.freeze_for), static_cast<long>((a.freeze_for - std::floor(a.freeze_for)) * 1e9)};
      nanosleep(&ts, nullptr);
      clock_gettime(CLOCK_MONOTONIC, &next);
    }
    add_ns(next, period);
    // Until the next tick, answer b-CAP requests as they come (the controller's
    // network side replies at once; the servo tick consumes targets on its own clock).
    for (;;) {
      timespec now;
      clock_gettime(CLOCK_MONOTONIC, &now);
      const long left = (next.tv_sec - now.tv_sec) * 1000000000L + (next.tv_nsec - now.tv_nsec);
      if (left <= 0) break;
      if (!emu->bcap_link.open()) {
        clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &next, nullptr);
        break;
      }
      if (emu->bcap_link.wait(left)) {
        emu->bcap_receive();
        emu->bcap_send();
      }
    }
    timespec now;
    clock_gettime(CLOCK_MONOTONIC, &now);
    if ((now.tv_sec - next.tv_sec) * 1e9 + (now.tv_nsec - next.tv_nsec) > period) next = now;  // re-anchor after a stall
    const double gap = (now.tv_sec - last_tick.tv_sec) * 1e3 + (now.tv_nsec - last_tick.tv_nsec) * 1e-6;
    if (gap > emu->max_tick_gap_ms) emu->max_tick_gap_ms = gap;
    last_tick = now;
    emu->step();
  }
  timespec end;
  clock_gettime(CLOCK_MONOTONIC, &end);
  print_stats(*emu, a, (end.tv_sec - start.tv_sec) + 1e-9 * (end.tv_nsec - start.tv_nsec));
  return 0;
}
