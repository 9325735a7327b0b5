#include "bcap_server.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>

namespace densort::emu {

BcapServer::BcapServer(const Options& o, Arm& arm, Estop& estop, const std::int64_t& tick)
    : o_(o),
      arm_(arm),
      estop_(estop),
      tick_(tick),
      n_(arm.joints()),
      dt_(arm.dt()),
      link_(FrameLink::listen(parse_transport(o.bcap), o.host, o.bcap_port, &bcap::peek_length)),
      in_(o.misbehave, o.seed + 2),
      out_(o.misbehave, o.seed + 3),
      q_t_(VectorJ::Zero(n_)),
      qd_t_(VectorJ::Zero(n_)),
      qdd_t_(VectorJ::Zero(n_)),
      q_t_prev_(VectorJ::Zero(n_)),
      qd_t_prev_(VectorJ::Zero(n_)),
      q_last_(VectorJ::Zero(n_)),
      target_prev_(VectorJ::Zero(n_)),
      step_prev_(VectorJ::Zero(n_)),
      lag_(VectorJ::Zero(n_)) {
  for (int k = 0; k < kMaxSmooth; ++k) ring_q0_[k] = ring_v0_[k] = ring_q1_[k] = ring_v1_[k] = VectorJ::Zero(n_);
  sum_q0_ = sum_v0_ = sum_q1_ = sum_v1_ = q_f_ = qd_f_ = qdd_f_ = VectorJ::Zero(n_);
}

void BcapServer::reply(const bcap::Packet& req, std::uint32_t hr, Answer kind, std::int32_t ival, const double* v,
                       int nv, bool r4, const char* str, int client) noexcept {
  bcap::Writer w(tx_, sizeof tx_);
  w.begin(req.serial, 0, hr);  // Denso's server answers with reserved 0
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
  const std::size_t len = w.finish();
  if (!len) return;
  const int ci = client == -2 ? cur_client_ : client;
  if (ci < 0) {
    out_.push(tick_, tx_, len);
    return;
  }
  Client& c = clients_[ci];
  std::memcpy(c.cache, tx_, len);
  c.cache_n = len;
  c.answered = req.serial;
  c.cached = true;
  out_.push(tick_, tx_, len, &c.addr);
}

int BcapServer::client_for(const sockaddr_in& from, bool udp) noexcept {
  if (!udp) {  // TCP: the connection is the client
    clients_[0].used = true;
    return 0;
  }
  int free_slot = -1;
  for (int k = 0; k < kClients; ++k) {
    if (clients_[k].used && clients_[k].addr.sin_addr.s_addr == from.sin_addr.s_addr &&
        clients_[k].addr.sin_port == from.sin_port)
      return k;
    if (!clients_[k].used && free_slot < 0) free_slot = k;
  }
  if (free_slot < 0) {  // the oldest silent client that holds nothing makes room
    for (int k = 0; k < kClients; ++k)
      if (k != slave_client_ && k != arm_owner_ &&
          (free_slot < 0 || clients_[k].last_tick < clients_[free_slot].last_tick))
        free_slot = k;
    if (free_slot < 0) return -1;
  }
  clients_[free_slot] = Client{};
  clients_[free_slot].used = true;
  clients_[free_slot].addr = from;
  return free_slot;
}

void BcapServer::release_client(int ci) noexcept {
  // A client is gone (Service_Stop, or silent past the watchdog): what it held
  // is released, as Denso's server releases a client's objects.
  if (ci < 0) return;
  if (slave_client_ == ci) {
    leave_slave(0);
    if (motor_) event(o_, "bcap_motor on=0");
    motor_ = false;  // densort's emulator: motor off (brakes), the safe reading of the release
  }
  if (arm_owner_ == ci) arm_owner_ = -1;
  clients_[ci].task_running = false;
}

void BcapServer::receive() noexcept {
  const bool udp = o_.bcap == "udp";
  long len;
  while ((len = link_.recv(rx_, sizeof rx_)) > 0) {
    if (!udp && !link_.from_peer()) {
      if (link_.has_peer()) continue;  // one TCP client; a second connection is never served
      link_.promote();
      clients_[0] = Client{};
    }
    const sockaddr_in from = link_.last_sender();
    in_.push(tick_, rx_, static_cast<std::size_t>(len), &from);
  }
  std::size_t m;
  bcap::Packet p;
  sockaddr_in from{};
  while ((m = in_.pop(tick_, rx_, &from)) > 0) {
    if (bcap::decode(rx_, m, p) != bcap::Error::kNone) {
      ++c_.malformed;  // refused, no reply: the client times out or resends
      continue;
    }
    cur_client_ = client_for(from, udp);
    if (cur_client_ < 0) {
      ++c_.clients_refused;
      continue;
    }
    Client& c = clients_[cur_client_];
    c.last_tick = tick_;
    c_.last_request_tick = tick_;
    // Denso's retry rule: reserved (or, when 0, the serial) naming the request
    // answered last is a retry: the same answer under the new serial, not a second run
    const std::uint16_t names = p.reserved ? p.reserved : p.serial;
    if (c.cached && names == c.answered && p.id != bcap::kServiceStart) {
      ++c_.retries;
      std::memcpy(tx_, c.cache, c.cache_n);
      tx_[5] = static_cast<std::uint8_t>(p.serial);  // the serial field, little-endian
      tx_[6] = static_cast<std::uint8_t>(p.serial >> 8);
      out_.push(tick_, tx_, c.cache_n, &c.addr);
      continue;
    }
    handle(p);
  }
  cur_client_ = -1;
}

void BcapServer::send() noexcept {
  std::size_t m;
  sockaddr_in to{};
  while ((m = out_.pop(tick_, tx_, &to)) > 0) {
    if (o_.bcap == "udp") link_.send_to(tx_, m, to);
    else link_.send(tx_, m);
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
  error_ = bcap::kEClientLost;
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

nlohmann::ordered_json BcapServer::stats() const {
  nlohmann::ordered_json calls = nlohmann::ordered_json::array();
  for (int k = 0; k < n_calls_; ++k) calls.push_back(calls_[k]);
  nlohmann::ordered_json trip = nlohmann::ordered_json::array();
  for (int i = 0; i < n_; ++i) trip.push_back(q_trip_deg_[i]);
  return {{"controller", o_.rc8 ? "rc8" : "rc7m"},
          {"requests", c_.requests},
          {"malformed", c_.malformed},
          {"moves", c_.moves},
          {"e_buf_full", c_.buf_full},
          {"s_buf_full", c_.s_buf_full},
          {"delay_errors", c_.delay_errors},
          {"speed_errors", c_.speed_errors},
          {"stall_steps", c_.stall_steps},
          {"predicted_steps", c_.predicted_steps},
          {"clear_errors", c_.clear_errors},
          {"mode_changes", c_.mode_changes},
          {"motor_cmds", c_.motor_cmds},
          {"unknown", c_.unknown},
          {"slave_mode", slave_mode_},
          {"error", error_},
          {"motor", motor_},
          {"retries", c_.retries},
          {"watchdog_ms", o_.bcap_watchdog_ms},
          {"watchdog_trips", c_.watchdog_trips},
          {"watchdog_trip_tick", c_.watchdog_trip_tick},
          {"last_request_tick", c_.last_request_tick},
          {"last_move_tick", c_.last_move_tick},
          {"first_move_wait_ms", c_.first_move_wait_ticks < 0 ? -1.0 : c_.first_move_wait_ticks * dt_ * 1e3},
          {"arm_refusals", c_.arm_refusals},
          {"bad_format", c_.bad_format},
          {"clients_refused", c_.clients_refused},
          {"send_format", send_fmt_},
          {"recv_format", recv_fmt_},
          {"current_quantum", o_.current_quantum},
          {"inject_in", in_.stats()},
          {"inject_out", out_.stats()},
          {"calls", calls},
          {"q_deg_at_trip", trip}};
}

}  // namespace densort::emu
