#include "io/outbox.hpp"

#include <cstring>

#include "densort/reply_t.hpp"
#include "densort/status_t.hpp"
#include "densort/timing_t.hpp"
#include "io/gate.hpp"

namespace densort::io {

Outbox::Outbox(bool sign, const auth::Key& key, std::int64_t instance) : sign_(sign), key_(key), instance_(instance) {
  buf_.reserve(4096);
}

template <class Msg>
const std::vector<std::uint8_t>& Outbox::seal(const Msg& m, const char* channel) {
  const int n = m.getEncodedSize();
  buf_.resize(static_cast<std::size_t>(n));
  m.encode(buf_.data(), 0, n);
  std::uint8_t* mac = buf_.data() + n - auth::kMacBytes;
  if (sign_) auth::sign(key_, channel, buf_.data(), static_cast<std::size_t>(n) - auth::kMacBytes, mac);
  else std::memset(mac, 0, auth::kMacBytes);
  return buf_;
}

const std::vector<std::uint8_t>& Outbox::status(const StatusSample& s, const Engine& e, std::int64_t engine_time_ms) {
  densort::status_t m;
  m.utime = s.utime;
  m.cycle = s.cycle;
  m.njoints = static_cast<int8_t>(e.dof());
  std::memcpy(m.q, s.q, sizeof m.q);
  std::memcpy(m.qd, s.qd, sizeof m.qd);
  std::memcpy(m.q_ref, s.q_ref, sizeof m.q_ref);
  std::memcpy(m.qd_ref, s.qd_ref, sizeof m.qd_ref);
  std::memcpy(m.qdd_ref, s.qdd_ref, sizeof m.qdd_ref);
  std::memcpy(m.target, s.target, sizeof m.target);
  std::memcpy(m.tau_cmd, s.tau_cmd, sizeof m.tau_cmd);
  std::memcpy(m.current_cmd, s.current_cmd, sizeof m.current_cmd);
  std::memcpy(m.e, s.e, sizeof m.e);
  std::memcpy(m.Y, s.Y, sizeof m.Y);
  m.controller = s.controller;
  m.state = s.state;
  m.fault_code = s.fault_code;
  m.last_refusal = static_cast<int32_t>(e.last_refusal());
  m.refusals = e.refusals();
  m.accepted = e.accepted();
  m.last_setpoint_seq = s.last_setpoint_seq;
  m.last_command_seq = s.last_command_seq;
  m.last_gains_seq = s.last_gains_seq;
  m.last_network_seq = s.last_network_seq;
  m.moving = s.moving;
  m.saturated = s.saturated;
  m.blending = s.blending;
  m.drive = s.drive;
  m.drive_fresh = s.drive_fresh;
  m.drive_misses = s.drive_misses;
  m.drive_rtt_us = s.drive_rtt_us;
  m.drive_missed = s.drive_missed;
  m.drive_lost = s.drive_lost;
  m.drive_received = s.drive_received;
  m.drive_rejected = s.drive_rejected;
  m.drive_resends = s.drive_resends;
  m.drive_error = s.drive_error;
  m.current_measured = s.current_measured;
  std::memcpy(m.current_meas, s.current_meas, sizeof m.current_meas);
  std::memcpy(m.tau_meas, s.tau_meas, sizeof m.tau_meas);
  std::memcpy(m.joint_status, s.joint_status, sizeof m.joint_status);
  std::memcpy(m.joint_error, s.joint_error, sizeof m.joint_error);
  m.drive_slave_misses = s.drive_slave_misses;
  m.drive_foreign = s.drive_foreign;
  m.drive_stamp_us = s.drive_stamp_us;
  m.instance = instance_;
  m.engine_time_ms = engine_time_ms;
  m.lease_holder = s.lease_holder;
  m.lease_left_ms = s.lease_left_ms;
  m.authenticated = sign_;
  m.move_duration = s.move_duration;
  std::memset(m.mac, 0, sizeof m.mac);
  return seal(m, kStatusChannel);
}

const std::vector<std::uint8_t>& Outbox::reply(const ReplyEvent& r, std::int64_t lease_holder, std::int64_t utime) {
  densort::reply_t m;
  m.utime = utime;
  m.instance = instance_;
  m.client_id = r.who.client_id;
  m.seq = r.who.seq;
  m.cycle = r.cycle;
  m.request = r.request;
  m.command = r.command;
  m.result = r.result;
  m.state = r.state;
  m.lease_holder = lease_holder;
  m.duration = r.duration;
  std::memset(m.mac, 0, sizeof m.mac);
  return seal(m, kReplyChannel);
}

const std::vector<std::uint8_t>& Outbox::timing(densort::timing_t& t) {
  t.instance = instance_;
  std::memset(t.mac, 0, sizeof t.mac);
  return seal(t, kTimingChannel);
}

}  // namespace densort::io
