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

// status_t from the field list (densort/status.hpp): the same names on both sides.
#define DENSORT_OUTBOX_COPY_S(name) m.name = from.name;
#define DENSORT_OUTBOX_COPY_J(name) std::memcpy(m.name, from.name, sizeof m.name);
#define DENSORT_OUTBOX_COPY_32(name) std::memset(m.name, 0, sizeof m.name);
#define DENSORT_OUTBOX_COPY(name, type, shape, source, doc) DENSORT_OUTBOX_COPY_##shape(name)

WireSources wire_sources(const Engine& e, std::int64_t instance, std::int64_t engine_time_ms,
                         bool authenticated) noexcept {
  return WireSources{static_cast<std::int8_t>(e.dof()),
                     static_cast<std::int32_t>(e.last_refusal()),
                     e.refusals(),
                     e.accepted(),
                     instance,
                     engine_time_ms,
                     authenticated};
}

namespace {
void copy_cycle(const StatusSample& from, densort::status_t& m) noexcept {
  DENSORT_STATUS_FIELDS(DENSORT_OUTBOX_COPY, DENSORT_STATUS_NONE, DENSORT_STATUS_NONE, DENSORT_STATUS_NONE)
}
void copy_wire(const StatusWire& from, densort::status_t& m) noexcept {
  DENSORT_STATUS_FIELDS(DENSORT_STATUS_NONE, DENSORT_STATUS_NONE, DENSORT_OUTBOX_COPY, DENSORT_STATUS_NONE)
}
}  // namespace

const std::vector<std::uint8_t>& Outbox::status(const StatusSample& s, const Engine& e, std::int64_t engine_time_ms) {
  densort::status_t m;
  copy_cycle(s, m);
  StatusWire w;
  fill_wire(wire_sources(e, instance_, engine_time_ms, sign_), w);
  copy_wire(w, m);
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
