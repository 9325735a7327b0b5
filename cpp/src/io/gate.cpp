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

/// One inbound message, decoded: its kind, sender, the engine instance it is
/// addressed to and the engine time it echoes (freshness).
struct Gate::Inbound {
  RequestKind kind = RequestKind::kSetpoint;
  Requester who;
  int command = 0;
  std::int64_t instance = 0, echo_ms = 0;
  densort::setpoint_t sp;
  densort::gains_t ga;
  densort::command_t cm;
  densort::network_t nw;
};

Answer Gate::handle(std::string_view channel, const std::uint8_t* data, std::size_t n, std::int64_t now_ms,
                    std::int64_t waited_ms) noexcept {
  ++n_.messages;
  waited_ms_ = std::clamp<std::int64_t>(waited_ms, 0, 60000);
  Inbound in;
  if (!decode(channel, data, n, in)) return {};  // nothing in it can be trusted, not even who sent it: no reply
  if (auto a = check_mac(channel, data, n, now_ms, in)) return *a;
  if (auto a = check_fresh(in, now_ms)) return *a;
  return submit(channel, in, now_ms);
}

/// 1. size and fingerprint; decode (fixed size: reads fixed offsets only).
bool Gate::decode(std::string_view channel, const std::uint8_t* data, std::size_t n, Inbound& in) noexcept {
  Reason r;
  if (channel == kSetpointChannel) {
    in.kind = RequestKind::kSetpoint;
    r = decode_exact(channel, data, n, in.sp);
    in.who = who_of(in.sp);
    in.instance = in.sp.instance, in.echo_ms = in.sp.engine_time_ms;
  } else if (channel == kGainsChannel) {
    in.kind = RequestKind::kGains;
    r = decode_exact(channel, data, n, in.ga);
    in.who = who_of(in.ga);
    in.instance = in.ga.instance, in.echo_ms = in.ga.engine_time_ms;
  } else if (channel == kCommandChannel || channel == kStopChannel) {
    in.kind = RequestKind::kCommand;
    r = decode_exact(channel, data, n, in.cm);
    in.who = who_of(in.cm);
    in.command = in.cm.command;
    in.instance = in.cm.instance, in.echo_ms = in.cm.engine_time_ms;
  } else if (channel == kNetworkChannel) {
    in.kind = RequestKind::kNetwork;
    r = decode_exact(channel, data, n, in.nw);
    in.who = who_of(in.nw);
    in.instance = in.nw.instance, in.echo_ms = in.nw.engine_time_ms;
  } else {
    r = Reason::kUndecodable;
  }
  if (r == Reason::kNone && in.who.client_id <= 0) r = Reason::kUndecodable;
  if (r == Reason::kNone) return true;
  ++(r == Reason::kOldVersion ? n_.old_version : n_.malformed);
  engine_.refuse(r);
  return false;
}

/// 2. the MAC over "CHANNEL\0" + every byte before it.
std::optional<Answer> Gate::check_mac(std::string_view channel, const std::uint8_t* data, std::size_t n,
                                      std::int64_t now_ms, const Inbound& in) noexcept {
  if (!cfg_.authenticate || auth::verify(cfg_.key, channel, data, n - auth::kMacBytes, data + n - auth::kMacBytes))
    return std::nullopt;
  ++n_.unauthenticated;
  tokens_ = std::min(cfg_.unauthenticated_replies_per_s,
                     tokens_ + (now_ms - tokens_ms_) * 1e-3 * cfg_.unauthenticated_replies_per_s);
  tokens_ms_ = now_ms;
  Answer a = refuse(in.who, in.kind, in.command, Reason::kUnauthenticated, false);
  if (tokens_ >= 1.0) tokens_ -= 1.0;
  else a.send = false;  // no reply amplifier for a flood of forgeries
  return a;
}

/// 3. instance, freshness, replay.
std::optional<Answer> Gate::check_fresh(const Inbound& in, std::int64_t now_ms) noexcept {
  if (in.instance != cfg_.instance) {
    ++n_.wrong_instance;
    return refuse(in.who, in.kind, in.command, Reason::kWrongInstance);
  }
  if (in.echo_ms < now_ms - cfg_.window_ms || in.echo_ms > now_ms + kFutureSlackMs) {
    ++n_.replayed;
    return refuse(in.who, in.kind, in.command, Reason::kReplayed);
  }
  if (now_ms >= next_sweep_ms_) {  // forget clients silent for a whole window: their old messages are stale now
    for (auto it = clients_.begin(); it != clients_.end();)
      it = it->second.ms < now_ms - cfg_.window_ms - kFutureSlackMs ? clients_.erase(it) : std::next(it);
    next_sweep_ms_ = now_ms + 1000;
  }
  auto it = clients_.find(in.who.client_id);
  if (it == clients_.end()) {
    if (clients_.size() >= cfg_.max_clients) return refuse(in.who, in.kind, in.command, Reason::kTooManyClients);
    clients_.emplace(in.who.client_id, Seen{in.who.seq, now_ms});
  } else {
    if (in.who.seq <= it->second.seq) {
      ++n_.replayed;
      return refuse(in.who, in.kind, in.command, Reason::kReplayed);
    }
    it->second = Seen{in.who.seq, now_ms};
  }
  return std::nullopt;
}

/// 4. authority and 5. the engine's validation.
Answer Gate::submit(std::string_view channel, const Inbound& in, std::int64_t now_ms) noexcept {
  if (in.kind == RequestKind::kCommand) return on_command(channel, in.cm, in.who, now_ms);
  if (!holds_lease(in.who.client_id, now_ms)) {
    ++n_.not_holder;
    return refuse(in.who, in.kind, 0, Reason::kNotLeaseHolder);
  }
  renew(in.who.client_id, now_ms);  // every message from the holder keeps its lease
  Reason res = Reason::kNone;
  if (in.kind == RequestKind::kSetpoint) res = engine_.submit_setpoint(in.who, in.sp.q, engine_.dof(), in.sp.duration);
  else if (in.kind == RequestKind::kGains) res = submit_gains(in);
  else res = submit_network(in);
  if (res != Reason::kNone) return answer(in.who, in.kind, 0, res);  // counted once, by the engine
  ++n_.accepted;
  return {};  // the loop (or the loader) answers
}

Reason Gate::submit_gains(const Inbound& in) noexcept {
  PidGains pid;
  VsGains vs;
  unpack_gains(in.ga, engine_.dof(), pid, vs);
  const bool finite = pid.kp.allFinite() && pid.kv.allFinite() && pid.ki.allFinite() && vs.f_eps.allFinite() &&
                      vs.f_e.allFinite() && vs.f_ed.allFinite() && vs.alpha.allFinite() && vs.beta.allFinite() &&
                      std::isfinite(vs.boundary_layer);
  Reason res;
  if (in.ga.vs_injection != 0 && in.ga.vs_injection != 1) res = Reason::kBadGains;
  else res = finite ? engine_.submit_gains(in.who, pid, vs, in.ga.force) : Reason::kNotFinite;
  if (res != Reason::kNone && (!finite || res == Reason::kBadGains)) engine_.refuse(res);
  return res;
}

Reason Gate::submit_network(const Inbound& in) noexcept {
  const void* nul = std::memchr(in.nw.path, 0, sizeof in.nw.path);
  const std::string path = nul ? std::string(reinterpret_cast<const char*>(in.nw.path)) : std::string();
  // not NUL-terminated, empty, or not an absolute path
  const Reason res = path.empty() || path[0] != '/' ? Reason::kBadNetwork
                     : loader_                      ? loader_(in.who, path)
                                                    : Reason::kBadNetwork;
  if (res != Reason::kNone) engine_.refuse(res);
  return res;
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
