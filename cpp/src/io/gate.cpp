#include "io/gate.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "densort/command_t.hpp"
#include "densort/gains_t.hpp"
#include "densort/network_t.hpp"
#include "densort/setpoint_t.hpp"

namespace densort::io {

namespace {

constexpr std::int64_t kFutureSlackMs = 1000;  // a client's echo of engine_time_ms may run this far ahead (clock reads)

std::uint64_t fingerprint_of(const std::uint8_t* d, std::size_t n) noexcept {
  if (n < 8) return 0;
  std::uint64_t f = 0;
  for (int k = 0; k < 8; ++k) f = (f << 8) | d[k];
  return f;
}

/// Size and fingerprint, then the generated decoder on a buffer of exactly the
/// type's (fixed) size.
template <class Msg>
Reason decode_exact(std::string_view channel, const std::uint8_t* d, std::size_t n, Msg& m) noexcept {
  static const std::size_t size = static_cast<std::size_t>(Msg().getEncodedSize());
  const std::uint64_t f = fingerprint_of(d, n);
  if (f != static_cast<std::uint64_t>(Msg::getHash())) {
    for (const OldFingerprint& o : kVersion1Fingerprints)
      if (channel == o.channel && f == o.fingerprint) return Reason::kOldVersion;
    return Reason::kUndecodable;
  }
  if (n < size) return Reason::kUndecodable;  // truncated
  if (n > size) return Reason::kWrongLength;  // oversized
  const int used = m.decode(d, 0, static_cast<int>(n));
  if (used != static_cast<int>(size)) return Reason::kUndecodable;
  return Reason::kNone;
}

template <class Msg>
Requester who_of(const Msg& m) noexcept {
  return Requester{m.client_id, m.seq};
}

}  // namespace

Gate::Gate(Engine& engine, GateConfig cfg, NetworkLoader loader)
    : engine_(engine), cfg_(std::move(cfg)), loader_(std::move(loader)), tokens_(cfg_.unauthenticated_replies_per_s) {}

Answer Gate::refuse(const Requester& who, RequestKind kind, int command, Reason r, bool authenticated) noexcept {
  engine_.refuse(r);
  return answer(who, kind, command, r, authenticated);
}

Answer Gate::answer(const Requester& who, RequestKind kind, int command, Reason r, bool authenticated) noexcept {
  Answer a;
  a.send = who.client_id > 0;
  a.authenticated = authenticated;
  a.ev.who = who;
  a.ev.request = static_cast<std::int8_t>(kind);
  a.ev.command = static_cast<std::int8_t>(command);
  a.ev.result = static_cast<std::int32_t>(r);
  a.ev.state = static_cast<std::int8_t>(engine_.state());
  a.ev.cycle = engine_.cycles() - 1;
  return a;
}

bool Gate::holds_lease(std::int64_t client, std::int64_t now_ms) const noexcept {
  return holder_ != 0 && client == holder_ && now_ms <= deadline_ms_;
}

void Gate::renew(std::int64_t client, std::int64_t now_ms) noexcept {
  // from the message's arrival, not its handling: a burst queued ahead of a
  // renewal must not let the lease run out
  const std::int64_t arrived_ms = now_ms - waited_ms_;
  const std::int64_t deadline = arrived_ms + static_cast<std::int64_t>(std::llround(cfg_.lease_timeout_s * 1e3));
  if (client == holder_ && deadline <= deadline_ms_) return;  // never shortens it
  holder_ = client;
  deadline_ms_ = deadline;
  timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  const std::int64_t now_ns = static_cast<std::int64_t>(t.tv_sec) * 1000000000LL + t.tv_nsec;
  engine_.set_lease(holder_, now_ns + (deadline_ms_ - now_ms) * 1000000LL);
}

Answer Gate::handle(std::string_view channel, const std::uint8_t* data, std::size_t n, std::int64_t now_ms,
                    std::int64_t waited_ms) noexcept {
  ++n_.messages;
  waited_ms_ = std::clamp<std::int64_t>(waited_ms, 0, 60000);
  // 1. size and fingerprint; decode (fixed size: reads fixed offsets only)
  RequestKind kind;
  Reason r;
  Requester who;
  int command = 0;
  densort::setpoint_t sp;
  densort::gains_t ga;
  densort::command_t cm;
  densort::network_t nw;
  if (channel == kSetpointChannel) {
    kind = RequestKind::kSetpoint;
    r = decode_exact(channel, data, n, sp);
    who = who_of(sp);
  } else if (channel == kGainsChannel) {
    kind = RequestKind::kGains;
    r = decode_exact(channel, data, n, ga);
    who = who_of(ga);
  } else if (channel == kCommandChannel || channel == kStopChannel) {
    kind = RequestKind::kCommand;
    r = decode_exact(channel, data, n, cm);
    who = who_of(cm);
    command = cm.command;
  } else if (channel == kNetworkChannel) {
    kind = RequestKind::kNetwork;
    r = decode_exact(channel, data, n, nw);
    who = who_of(nw);
  } else {
    ++n_.malformed;
    engine_.refuse(Reason::kUndecodable);
    return {};
  }
  if (r != Reason::kNone) {  // nothing in it can be trusted, not even who sent it: no reply
    ++(r == Reason::kOldVersion ? n_.old_version : n_.malformed);
    engine_.refuse(r);
    return {};
  }
  if (who.client_id <= 0) {
    ++n_.malformed;
    engine_.refuse(Reason::kUndecodable);
    return {};
  }
  // 2. the MAC over "CHANNEL\0" + every byte before it
  if (cfg_.authenticate && !auth::verify(cfg_.key, channel, data, n - auth::kMacBytes, data + n - auth::kMacBytes)) {
    ++n_.unauthenticated;
    tokens_ = std::min(cfg_.unauthenticated_replies_per_s,
                       tokens_ + (now_ms - tokens_ms_) * 1e-3 * cfg_.unauthenticated_replies_per_s);
    tokens_ms_ = now_ms;
    Answer a = refuse(who, kind, command, Reason::kUnauthenticated, false);
    if (tokens_ >= 1.0) tokens_ -= 1.0;
    else a.send = false;  // no reply amplifier for a flood of forgeries
    return a;
  }
  // 3. instance, freshness, replay
  std::int64_t instance = 0, echo_ms = 0;
  switch (kind) {
    case RequestKind::kSetpoint: instance = sp.instance, echo_ms = sp.engine_time_ms; break;
    case RequestKind::kGains: instance = ga.instance, echo_ms = ga.engine_time_ms; break;
    case RequestKind::kCommand: instance = cm.instance, echo_ms = cm.engine_time_ms; break;
    case RequestKind::kNetwork: instance = nw.instance, echo_ms = nw.engine_time_ms; break;
  }
  if (instance != cfg_.instance) {
    ++n_.wrong_instance;
    return refuse(who, kind, command, Reason::kWrongInstance);
  }
  if (echo_ms < now_ms - cfg_.window_ms || echo_ms > now_ms + kFutureSlackMs) {
    ++n_.replayed;
    return refuse(who, kind, command, Reason::kReplayed);
  }
  if (now_ms >= next_sweep_ms_) {  // forget clients silent for a whole window: their old messages are stale now
    for (auto it = clients_.begin(); it != clients_.end();)
      it = it->second.ms < now_ms - cfg_.window_ms - kFutureSlackMs ? clients_.erase(it) : std::next(it);
    next_sweep_ms_ = now_ms + 1000;
  }
  auto it = clients_.find(who.client_id);
  if (it == clients_.end()) {
    if (clients_.size() >= cfg_.max_clients) return refuse(who, kind, command, Reason::kTooManyClients);
    clients_.emplace(who.client_id, Seen{who.seq, now_ms});
  } else {
    if (who.seq <= it->second.seq) {
      ++n_.replayed;
      return refuse(who, kind, command, Reason::kReplayed);
    }
    it->second = Seen{who.seq, now_ms};
  }
  // 4. authority and 5. the engine's validation
  if (kind == RequestKind::kCommand) return on_command(channel, cm, who, now_ms);
  if (!holds_lease(who.client_id, now_ms)) {
    ++n_.not_holder;
    return refuse(who, kind, 0, Reason::kNotLeaseHolder);
  }
  renew(who.client_id, now_ms);  // every message from the holder keeps its lease
  Reason res = Reason::kNone;
  if (kind == RequestKind::kSetpoint) {
    res = engine_.submit_setpoint(who, sp.q, engine_.dof(), sp.duration);
  } else if (kind == RequestKind::kGains) {
    PidGains pid;
    VsGains vs;
    unpack_gains(ga, engine_.dof(), pid, vs);
    const bool finite = pid.kp.allFinite() && pid.kv.allFinite() && pid.ki.allFinite() && vs.f_eps.allFinite() &&
                        vs.f_e.allFinite() && vs.f_ed.allFinite() && vs.alpha.allFinite() && vs.beta.allFinite() &&
                        std::isfinite(vs.boundary_layer);
    if (ga.vs_injection != 0 && ga.vs_injection != 1) res = Reason::kBadGains;
    else res = finite ? engine_.submit_gains(who, pid, vs, ga.force) : Reason::kNotFinite;
    if (res != Reason::kNone && (!finite || res == Reason::kBadGains)) engine_.refuse(res);
  } else {
    const void* nul = std::memchr(nw.path, 0, sizeof nw.path);
    const std::string path = nul ? std::string(reinterpret_cast<const char*>(nw.path)) : std::string();
    // not NUL-terminated, empty, or not an absolute path
    res = path.empty() || path[0] != '/' ? Reason::kBadNetwork : loader_ ? loader_(who, path) : Reason::kBadNetwork;
    if (res != Reason::kNone) engine_.refuse(res);
  }
  if (res != Reason::kNone) return answer(who, kind, 0, res);  // counted once, by the engine
  ++n_.accepted;
  return {};  // the loop (or the loader) answers
}

Answer Gate::on_command(std::string_view channel, const densort::command_t& m, const Requester& who,
                        std::int64_t now_ms) noexcept {
  const int c = m.command;
  const auto cmd = static_cast<Command>(m.command);
  const bool holder = holds_lease(who.client_id, now_ms);
  if (channel == kStopChannel && cmd != Command::kHold && cmd != Command::kEstop)
    return refuse(who, RequestKind::kCommand, c, Reason::kUnknownCommand);  // the stop channel carries stops only
  switch (cmd) {
    case Command::kHold:
    case Command::kEstop: {  // any authenticated client; never queued (Engine::request_estop)
      if (holder) renew(who.client_id, now_ms);
      const std::uint64_t gen = cmd == Command::kEstop ? engine_.request_estop() : engine_.request_hold();
      stops_.push_back(PendingStop{who, cmd == Command::kEstop, gen, c});
      ++n_.accepted;
      return {};  // answered by poll() once the loop has applied it
    }
    case Command::kAcquire:
      if (holder_ != 0 && !holder && now_ms <= deadline_ms_) {
        ++n_.not_holder;
        return refuse(who, RequestKind::kCommand, c, Reason::kLeaseBusy);
      }
      renew(who.client_id, now_ms);
      ++n_.accepted;
      return answer(who, RequestKind::kCommand, c, Reason::kNone);
    case Command::kRenew:
    case Command::kRelease:
      if (!holder) {
        ++n_.not_holder;
        return refuse(who, RequestKind::kCommand, c, Reason::kNotLeaseHolder);
      }
      if (cmd == Command::kRenew) {
        renew(who.client_id, now_ms);
      } else {
        holder_ = 0;
        deadline_ms_ = 0;
        engine_.set_lease(0, 0);
      }
      ++n_.accepted;
      return answer(who, RequestKind::kCommand, c, Reason::kNone);
    default: break;
  }
  if (!holder) {
    ++n_.not_holder;
    return refuse(who, RequestKind::kCommand, c, Reason::kNotLeaseHolder);
  }
  renew(who.client_id, now_ms);
  const Reason r = engine_.submit_command(who, m.command, m.controller);
  if (r != Reason::kNone) return answer(who, RequestKind::kCommand, c, r);  // counted by submit_command
  ++n_.accepted;
  return {};  // the loop answers
}

void Gate::poll(std::int64_t now_ms, std::vector<ReplyEvent>& out) {
  // stops the loop has applied
  const std::uint64_t est = engine_.estops_applied(), hol = engine_.holds_applied();
  for (auto it = stops_.begin(); it != stops_.end();) {
    if ((it->estop ? est : hol) >= it->gen) {
      ReplyEvent e;
      e.who = it->who;
      e.request = static_cast<std::int8_t>(RequestKind::kCommand);
      e.command = static_cast<std::int8_t>(it->command);
      e.result = 0;
      e.state = static_cast<std::int8_t>(engine_.state());
      e.cycle = engine_.cycles() - 1;
      out.push_back(e);
      it = stops_.erase(it);
    } else {
      ++it;
    }
  }
  // the lease's expiry: HOLD through the stop path too (the loop also holds on
  // its own when the deadline passes, should this thread stall)
  if (holder_ != 0 && now_ms > deadline_ms_) {
    holder_ = 0;
    deadline_ms_ = 0;
    (void)engine_.request_hold();
    engine_.set_lease(0, 0);
    ++n_.lease_expiries;
  }
  std::lock_guard<std::mutex> lk(loaded_mu_);
  for (const ReplyEvent& e : loaded_) out.push_back(e);
  loaded_.clear();
}

void Gate::post_network_result(const Requester& who, Reason r) {
  ReplyEvent e;
  e.who = who;
  e.request = static_cast<std::int8_t>(RequestKind::kNetwork);
  e.result = static_cast<std::int32_t>(r);
  e.state = static_cast<std::int8_t>(engine_.state());
  e.cycle = engine_.cycles() - 1;
  std::lock_guard<std::mutex> lk(loaded_mu_);
  loaded_.push_back(e);
}

}  // namespace densort::io
