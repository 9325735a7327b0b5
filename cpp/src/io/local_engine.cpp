#include "io/local_engine.hpp"

#include "io/outbox.hpp"

#include <time.h>

#include <chrono>
#include <cmath>
#include <cstring>
#include <stdexcept>
#include <thread>

#include "densort/command_t.hpp"
#include "densort/error.hpp"
#include "densort/gains_t.hpp"
#include "densort/network_t.hpp"
#include "densort/setpoint_t.hpp"

namespace densort::io {

namespace {
std::int64_t mono_ms() {
  timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return static_cast<std::int64_t>(t.tv_sec) * 1000 + t.tv_nsec / 1000000;
}
}  // namespace

LocalEngine::LocalEngine(const EngineConfig& cfg, ClockKind clock, bool realtime)
    : engine_(std::make_unique<Engine>(cfg)),
      clock_(clock),
      key_(auth::random_key()),
      client_(auth::random_id()),
      instance_(auth::random_id()) {
  GateConfig gc;
  gc.key = key_;
  gc.instance = instance_;
  // The local client lives and dies with the engine (one process): its lease
  // does not run out between two calls of a notebook user.
  gc.lease_timeout_s = 1e7;
  gate_ = std::make_unique<Gate>(*engine_, gc, [this](const Requester& who, const std::string& path) {
    // in-process: the caller's own thread loads (a Python call may take its time)
    const Reason r = engine_->submit_network(who, path);
    if (r != Reason::kNone) gate_->post_network_result(who, r);
    return Reason::kNone;
  });
  latest_.cycle = -1;
  if (clock_ == ClockKind::kWall) {
    LoopOptions lo;
    lo.clock = ClockKind::kWall;
    lo.realtime = realtime;
    loop_ = std::make_unique<Loop>(*engine_, lo);
    loop_->start();
  } else {
    pacer_ = make_pacer(ClockKind::kVirtual, *engine_);  // throws for a drive that paces itself
    pacer_->start();
  }
  step(1);  // a first status: the engine's clock for the freshness echo
  ReplyEvent r;
  if (!reply(command(static_cast<int>(Command::kAcquire)), r) || r.result != 0)
    throw AuthError("the in-process engine refused its own client the lease");
}

LocalEngine::~LocalEngine() { close(); }

void LocalEngine::close() {
  if (closed_) return;
  if (loop_) {
    loop_->stop();
    loop_->join();
  } else {  // virtual: the same final stop, and a few cycles to latch it
    engine_->request_stop();
    step(20);
  }
  pump();
  closed_ = true;
}

template <class Msg>
std::int64_t LocalEngine::send(const char* channel, Msg& m) {
  m.utime = 0;
  m.client_id = client_;
  m.seq = ++seq_;
  m.instance = instance_;
  m.engine_time_ms = mono_ms();
  std::memset(m.mac, 0, sizeof m.mac);
  std::vector<std::uint8_t> b(static_cast<std::size_t>(m.getEncodedSize()));
  m.encode(b.data(), 0, static_cast<int>(b.size()));
  auth::sign(key_, channel, b.data(), b.size() - auth::kMacBytes, b.data() + b.size() - auth::kMacBytes);
  const Answer a = gate_->handle(channel, b.data(), b.size(), mono_ms());
  if (a.send) replies_.push_back(a.ev);
  return m.seq;
}

std::int64_t LocalEngine::setpoint(const double* q, int n, double duration) {
  densort::setpoint_t m{};
  for (int i = 0; i < 6; ++i) m.q[i] = i < n ? q[i] : 0.0;
  m.duration = duration;
  if (n != engine_->dof()) {  // the wire type carries 6; a wrong count is refused as the engine would
    engine_->refuse(Reason::kWrongJointCount);
    ReplyEvent e;
    e.who = Requester(client_, ++seq_);
    e.request = static_cast<std::int8_t>(RequestKind::kSetpoint);
    e.result = static_cast<std::int32_t>(Reason::kWrongJointCount);
    replies_.push_back(e);
    return seq_;
  }
  return send(kSetpointChannel, m);
}

std::int64_t LocalEngine::gains(const PidGains& pid, const VsGains& vs, bool force) {
  densort::gains_t m{};
  pack_gains(pid, vs, engine_->dof(), m);
  m.force = force;
  return send(kGainsChannel, m);
}

std::int64_t LocalEngine::command(int command, int controller) {
  densort::command_t m{};
  m.command = static_cast<std::int8_t>(command);
  m.controller = static_cast<std::int8_t>(controller);
  return send(kCommandChannel, m);
}

std::int64_t LocalEngine::stop(bool estop) {
  densort::command_t m{};
  m.command = static_cast<std::int8_t>(estop ? Command::kEstop : Command::kHold);
  return send(kStopChannel, m);
}

std::int64_t LocalEngine::network(const std::string& path) {
  densort::network_t m{};
  std::memcpy(m.path, path.data(), std::min(path.size(), sizeof m.path - 1));
  return send(kNetworkChannel, m);
}

void LocalEngine::pump() {
  StatusSample s;
  const WireSources w = wire_sources(*engine_, instance_, mono_ms(), true);
  while (engine_->pop_status(s)) {
    status_.samples.push_back(s);
    latest_ = s;
    fill_wire(w, latest_wire_);
    status_.wire.push_back(latest_wire_);
  }
  ReplyEvent r;
  while (engine_->pop_reply(r)) replies_.push_back(r);
  scratch_.clear();
  gate_->poll(mono_ms(), scratch_);
  replies_.insert(replies_.end(), scratch_.begin(), scratch_.end());
}

void LocalEngine::step(std::int64_t n) {
  if (closed_) throw StateError("the in-process engine is closed");
  for (std::int64_t k = 0; k < n; ++k) {
    if (pacer_) {
      run_paced_cycle(*engine_, *pacer_, cycle_++);
    } else {
      std::this_thread::sleep_for(std::chrono::microseconds(static_cast<long>(engine_->dt() * 1e6)));
    }
    pump();
  }
}

bool LocalEngine::reply(std::int64_t seq, ReplyEvent& out, int max_cycles) {
  for (int k = 0; k <= max_cycles; ++k) {
    for (auto it = replies_.begin(); it != replies_.end(); ++it)
      if (it->who.seq == seq) {
        out = *it;
        replies_.erase(it);
        return true;
      }
    if (k < max_cycles) step(1);
  }
  return false;
}

LocalEngine::Published LocalEngine::take_status() {
  if (clock_ == ClockKind::kWall) pump();
  Published out;
  std::swap(out, status_);
  return out;
}

}  // namespace densort::io
