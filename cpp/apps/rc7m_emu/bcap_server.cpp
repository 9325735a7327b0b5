#include "bcap_server.hpp"

#include <poll.h>
#include <strings.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <new>
#include <stdexcept>

namespace densort::emu {

BcapServer::BcapServer(const Options& o, Arm& arm, Estop& estop, const std::int64_t& tick)
    : o_(o),
      arm_(arm),
      estop_(estop),
      tick_(tick),
      n_(arm.joints()),
      dt_(arm.dt()),
      in_(o.misbehave, o.seed + 2),
      out_(o.misbehave, o.seed + 3),
      target_prev_(VectorJ::Zero(n_)),
      step_prev_(VectorJ::Zero(n_)),
      lag_(VectorJ::Zero(n_)),
      q_t_(VectorJ::Zero(n_)),
      qd_t_(VectorJ::Zero(n_)),
      qdd_t_(VectorJ::Zero(n_)),
      q_t_prev_(VectorJ::Zero(n_)),
      qd_t_prev_(VectorJ::Zero(n_)),
      q_last_(VectorJ::Zero(n_)) {
  for (int k = 0; k < kMaxSmooth; ++k) ring_q0_[k] = ring_v0_[k] = ring_q1_[k] = ring_v1_[k] = VectorJ::Zero(n_);
  sum_q0_ = sum_v0_ = sum_q1_ = sum_v1_ = q_f_ = qd_f_ = qdd_f_ = VectorJ::Zero(n_);
  open_links();
}

void BcapServer::open_links() {
  // A controller serves b-CAP over UDP and TCP on one port (Denso's driver opens
  // one service of each to it). Asked for any free port: the UDP one, then TCP on
  // the same number; if that one is taken, another pair.
  const bool udp = o_.bcap != "tcp", tcp = o_.bcap != "udp";
  for (int attempt = 0;; ++attempt) {
    try {
      if (udp) udp_ = FrameLink::listen(Transport::kUdp, o_.host, o_.bcap_port, &bcap::peek_length);
      if (tcp) tcp_.listen(o_.host, udp ? udp_.port() : o_.bcap_port);
      port_ = udp ? udp_.port() : tcp_.port();
      return;
    } catch (const std::runtime_error&) {
      if (o_.bcap_port != 0 || !(udp && tcp) || attempt >= 20) throw;
      udp_ = FrameLink{};
      tcp_.close_all();
    }
  }
}

bool BcapServer::wait(long timeout_ns) noexcept {
  pollfd p[2 + TcpClients::kMax];
  int np = 0;
  if (udp_.open()) p[np++] = pollfd{udp_.fd(), POLLIN, 0};
  const int m = tcp_.poll_fds(p + np);
  if (m < 0) return true;  // a whole request waits in a TCP buffer already
  np += m;
  if (np == 0) return false;
  timespec ts{timeout_ns / 1000000000L, timeout_ns % 1000000000L};
  return ::ppoll(p, static_cast<nfds_t>(np), &ts, nullptr) > 0;
}

void BcapServer::reply(const bcap::Packet& req, std::uint32_t hr, Answer kind, std::int32_t ival, const double* v,
                       int nv, bool r4, const char* str, int client) noexcept {
  reply_with(
      req, hr,
      [&](bcap::Writer& w) {
        switch (kind) {
          case Answer::kEmpty: w.add_empty(); break;
          case Answer::kI4: w.add_i4(ival); break;
          case Answer::kReals:
            if (r4) w.add_r4_array(v, nv);
            else w.add_r8_array(v, nv);
            break;
          case Answer::kMove: move_answer(w, r4, nv); break;
          case Answer::kString: w.add_bstr(str ? str : ""); break;
        }
      },
      client);
}

void BcapServer::deliver(const bcap::Packet& req, std::size_t len, int client) noexcept {
  if (!len || silent_) return;  // past InvokeTimeout the call ends unanswered (Denso's server)
  const int ci = client == -2 ? cur_client_ : client;
  if (ci < 0) return;
  Client& c = clients_[ci];
  std::memcpy(c.cache, tx_, len);
  c.cache_n = len;
  c.answered = req.serial;
  c.cached = true;
  out_.push(tick_, tx_, len, &c.addr, c.tag);
}

int BcapServer::client_for(const sockaddr_in& from, int tag) noexcept {
  if (tag >= kTcp) {  // the connection is the client
    const int ci = kUdpClients + (tag - kTcp);
    clients_[ci].used = true;
    clients_[ci].tag = tag;
    return ci;
  }
  int free_slot = -1;
  for (int k = 0; k < kUdpClients; ++k) {
    if (clients_[k].used && clients_[k].addr.sin_addr.s_addr == from.sin_addr.s_addr &&
        clients_[k].addr.sin_port == from.sin_port)
      return k;
    if (!clients_[k].used && free_slot < 0) free_slot = k;
  }
  if (free_slot < 0) {  // the oldest silent client that holds nothing and runs nothing makes room
    for (int k = 0; k < kUdpClients; ++k)
      if (k != slave_client_ && k != arm_owner_ && clients_[k].pending.kind == Pending::Kind::kNone &&
          (free_slot < 0 || clients_[k].last_tick < clients_[free_slot].last_tick))
        free_slot = k;
    if (free_slot < 0) return -1;
  }
  clients_[free_slot].~Client();
  new (&clients_[free_slot]) Client{};
  clients_[free_slot].used = true;
  clients_[free_slot].addr = from;
  return free_slot;
}

void BcapServer::release_client(int ci) noexcept {
  // A client is gone (Service_Stop, its TCP connection closed, or silent past the
  // watchdog): what it held is released, as Denso's server releases a client's objects.
  if (ci < 0) return;
  if (slave_client_ == ci) {
    leave_slave(0);
    if (motor_) event(o_, "bcap_motor on=0");
    motor_ = false;  // densort's emulator: motor off (brakes), the safe reading of the release
  }
  if (arm_owner_ == ci) arm_owner_ = -1;
  clients_[ci].task_running = false;
}

void BcapServer::read_links() noexcept {
  long len;
  int conn = 0;
  while ((len = tcp_.recv(rx_, sizeof rx_, conn)) > 0) {
    const sockaddr_in none{};
    in_.push(tick_, rx_, static_cast<std::size_t>(len), &none, kTcp + conn);
  }
  for (int closed; (closed = tcp_.take_closed()) >= 0;) tcp_closed(closed);
  while (udp_.open() && (len = udp_.recv(rx_, sizeof rx_)) > 0) {
    const sockaddr_in from = udp_.last_sender();
    in_.push(tick_, rx_, static_cast<std::size_t>(len), &from, kUdp);
  }
}

void BcapServer::tcp_closed(int conn) noexcept {
  // A TCP client's connection ended (closed, or reset): its objects go, as Denso's server's do.
  const int ci = kUdpClients + conn;
  ++c_.tcp_closed;
  release_client(ci);
  clients_[ci].~Client();
  new (&clients_[ci]) Client{};
  event(o_, "bcap_client_closed client=%d", ci);
}

void BcapServer::receive() noexcept {
  read_links();
  std::size_t m;
  sockaddr_in from{};
  int tag = kUdp;
  while ((m = in_.pop(tick_, rx_, &from, &tag)) > 0) {
    const int ci = client_for(from, tag);
    if (ci < 0) {
      ++c_.clients_refused;
      continue;
    }
    Client& c = clients_[ci];
    c.addr = from;
    c.last_tick = tick_;
    c_.last_request_tick = tick_;
    if (c.pending.kind == Pending::Kind::kNone) {
      dispatch(ci, rx_, m);
      continue;
    }
    // A call of this client runs: Denso's server reads the client's next request only after it.
    if (c.pending.kind == Pending::Kind::kHung) continue;  // hung: nothing is answered any more
    if (c.pending.timed_out) {                             // the server still runs the timed-out call: "busy"
      bcap::Packet p;
      if (bcap::decode(rx_, m, p) == bcap::Error::kNone) {
        ++c_.busy_replies;
        bcap::Writer w(tx_, sizeof tx_);
        w.begin(p.serial, 0, bcap::kEBusyProc);
        if (const std::size_t len = w.finish()) out_.push(tick_, tx_, len, &c.addr, c.tag);
      }
      continue;
    }
    if (c.backlog_len == Client::kBacklog) {
      ++c_.backlog_dropped;  // a full socket buffer: the request is lost, the client retries
      continue;
    }
    std::memcpy(c.backlog[c.backlog_len], rx_, m);
    c.backlog_n[c.backlog_len++] = m;
  }
}

void BcapServer::dispatch(int ci, const std::uint8_t* raw, std::size_t n) noexcept {
  bcap::Packet p;
  if (bcap::decode(raw, n, p) != bcap::Error::kNone) {
    ++c_.malformed;  // refused, no reply: the client times out or resends
    return;
  }
  Client& c = clients_[ci];
  cur_client_ = ci;
  // Denso's retry rule (UDP): reserved (or, when 0, the serial) naming the request
  // answered last is a retry: the same answer under the new serial, not a second run
  const std::uint16_t names = p.reserved ? p.reserved : p.serial;
  if (c.tag == kUdp && c.cached && names == c.answered && p.id != bcap::kServiceStart) {
    ++c_.retries;
    std::memcpy(tx_, c.cache, c.cache_n);
    tx_[5] = static_cast<std::uint8_t>(p.serial);  // the serial field, little-endian
    tx_[6] = static_cast<std::uint8_t>(p.serial >> 8);
    out_.push(tick_, tx_, c.cache_n, &c.addr, c.tag);
    cur_client_ = -1;
    return;
  }
  if (const CallFault* f = fault_for(p)) {
    switch (f->kind) {
      case CallFault::Kind::kFail:
        ++c_.failed_calls;
        log_call(p);
        reply(p, f->hr);
        break;
      case CallFault::Kind::kHang:
        ++c_.hung_calls;
        log_call(p);
        c.pending.kind = Pending::Kind::kHung;
        break;
      case CallFault::Kind::kSlow: start_slow(ci, p, raw, n, f->ms); break;
    }
    cur_client_ = -1;
    return;
  }
  handle(p);
  cur_client_ = -1;
}

const CallFault* BcapServer::fault_for(const bcap::Packet& p) noexcept {
  if (o_.faults.empty() || resuming_) return nullptr;
  char name[40];
  call_name(p, name, sizeof name);
  const CallFault* hit = nullptr;
  for (std::size_t k = 0; k < o_.faults.size() && k < std::size(fault_runs_); ++k) {
    const CallFault& f = o_.faults[k];
    if (strcasecmp(f.name.c_str(), name) != 0) continue;
    const int run = ++fault_runs_[k];  // this call's run, counted per --*-call
    if (!hit && (f.nth == 0 || f.nth == run)) hit = &f;
  }
  return hit;
}

void BcapServer::start_slow(int ci, const bcap::Packet& p, const std::uint8_t* raw, std::size_t n, double ms) noexcept {
  Client& c = clients_[ci];
  Pending& q = c.pending;
  q.kind = Pending::Kind::kSlow;
  q.serial = p.serial;
  q.reserved = p.reserved;
  q.start = tick_;
  q.end = tick_ + std::max<std::int64_t>(0, std::llround(ms * 1e-3 / dt_));
  q.next_executing = c.wdt_ms ? tick_ + std::llround(c.wdt_ms * 1e-3 / dt_) : -1;
  q.timed_out = false;
  std::memcpy(q.req, raw, n);
  q.req_n = n;
  ++c_.slow_calls;
  char name[40];
  call_name(p, name, sizeof name);
  event(o_, "bcap_call_started name=%s ms=%.0f", name, ms);
}

void BcapServer::send_executing(int ci) noexcept {
  // S_EXECUTING: the request's serial, reserved 0, HRESULT 0x900, no argument (16 bytes)
  Client& c = clients_[ci];
  bcap::Writer w(tx_, sizeof tx_);
  w.begin(c.pending.serial, 0, bcap::kSExecuting);
  if (const std::size_t len = w.finish()) {
    out_.push(tick_, tx_, len, &c.addr, c.tag);
    ++c_.executing_sent;
  }
}

void BcapServer::run_pending() noexcept {
  for (int ci = 0; ci < kClients; ++ci) {
    Client& c = clients_[ci];
    Pending& q = c.pending;
    if (q.kind != Pending::Kind::kSlow) continue;
    if (tick_ >= q.end) {
      finish_pending(ci);
      continue;
    }
    if (!q.timed_out && tick_ - q.start >= std::llround(c.invoke_ms * 1e-3 / dt_)) {
      q.timed_out = true;  // Denso's server stops waiting: no S_EXECUTING, no reply
      ++c_.invoke_timeouts;
    }
    if (!q.timed_out && q.next_executing >= 0 && tick_ >= q.next_executing) {
      send_executing(ci);
      q.next_executing += std::max<std::int64_t>(1, std::llround(c.wdt_ms * 1e-3 / dt_));
    }
  }
}

void BcapServer::finish_pending(int ci) noexcept {
  // the slow call's end: it runs now and its reply goes out (stored for retries)
  Client& c = clients_[ci];
  bcap::Packet p;
  const bool silent = c.pending.timed_out;
  c.pending.kind = Pending::Kind::kNone;
  std::uint8_t req[bcap::kMaxPacket];  // its own copy: the call may start another of this client's
  std::memcpy(req, c.pending.req, c.pending.req_n);
  if (bcap::decode(req, c.pending.req_n, p) == bcap::Error::kNone) {
    cur_client_ = ci;
    resuming_ = true;
    silent_ = silent;
    handle(p);
    silent_ = resuming_ = false;
    cur_client_ = -1;
    char name[40];
    call_name(p, name, sizeof name);
    event(o_, "bcap_call_done name=%s answered=%d", name, silent ? 0 : 1);
  }
  drain_backlog(ci);
}

void BcapServer::drain_backlog(int ci) noexcept {
  // what the client sent while its call ran, in order, until a call of it runs again
  Client& c = clients_[ci];
  if (c.draining) return;
  c.draining = true;
  while (c.backlog_len > 0 && c.pending.kind == Pending::Kind::kNone) {
    std::uint8_t req[bcap::kMaxPacket];
    const std::size_t n = c.backlog_n[0];
    std::memcpy(req, c.backlog[0], n);
    for (int k = 1; k < c.backlog_len; ++k) {
      std::memcpy(c.backlog[k - 1], c.backlog[k], c.backlog_n[k]);
      c.backlog_n[k - 1] = c.backlog_n[k];
    }
    --c.backlog_len;
    dispatch(ci, req, n);
  }
  c.draining = false;
}

void BcapServer::send() noexcept {
  std::size_t m;
  sockaddr_in to{};
  int tag = kUdp;
  while ((m = out_.pop(tick_, tx_, &to, &tag)) > 0) {
    if (tag >= kTcp) tcp_.send(tag - kTcp, tx_, m);
    else udp_.send_to(tx_, m, to);
  }
}

void BcapServer::watchdog() noexcept {
  // Outside slave mode nothing streams, so nothing is watched (a set-up call may take its time).
  const int ci = slave_client_;
  if (ci < 0) return;
  const std::int64_t limit = std::max<std::int64_t>(1, std::llround(o_.bcap_watchdog_ms * 1e-3 / dt_));
  if (tick_ - clients_[ci].last_tick < limit) return;
  ++c_.watchdog_trips;
  c_.watchdog_trip_tick = tick_;
  for (int i = 0; i < n_; ++i) q_trip_deg_[i] = arm_.plant().q()(i) / kDeg;
  latch(bcap::kEClientLost);
  event(o_, "bcap_client_lost client=%d", ci);
  release_client(ci);
}

void BcapServer::estop() noexcept {
  if (motor_) event(o_, "bcap_motor on=0");
  motor_ = false;
  leave_slave(0);
}

bool BcapServer::drives_arm() const noexcept { return motor_ && have_target_ && !estop_.latched; }

void BcapServer::command(VectorJ& current) noexcept {
  if (o_.bcap_period > 1 && slave_mode_ != kNoSlave) return arm_.servo_current(q_f_, qd_f_, qdd_f_, false, current);
  arm_.servo_current(q_t_, qd_t_, qdd_t_, slave_mode_ == kNoSlave, current);
}

void BcapServer::record_current() noexcept {
  const int P = std::clamp(o_.bcap_period, 1, kMaxPeriod);
  for (int i = 0; i < n_; ++i) tick_current_[cur_head_][i] = arm_.state().current(i);
  cur_head_ = (cur_head_ + 1) % P;
  cur_fill_ = std::min(cur_fill_ + 1, P);
}

void BcapServer::readback_current(double* out) const noexcept {
  const double q = o_.current_quantum;
  for (int i = 0; i < 8; ++i) out[i] = 0.0;
  for (int i = 0; i < n_; ++i) {
    double sum = 0.0;
    for (int m = 0; m < cur_fill_; ++m) sum += tick_current_[m][i];
    const double mean = cur_fill_ > 0 ? sum / cur_fill_ : 0.0;
    out[i] = q > 0 ? q * std::round(mean / q) : mean;
  }
}

}  // namespace densort::emu
