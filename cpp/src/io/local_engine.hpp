// The engine in-process (densort.Engine in Python): the same Engine, Loop and
// Gate as densort-engine, with one local client in place of LCM. Every request
// is encoded as the LCM message it would be, signed with a key of this
// session, and goes through Gate::handle exactly as over the network — the
// same validation and the same authority rules (the local client takes the
// command lease at start and renews it with every request; HOLD and ESTOP need
// none). Status samples come back through the same RT -> I/O ring.
//
// Clocks (densort/pacer.hpp): virtual (step() runs paced cycles synchronously
// on the calling thread, a VirtualPacer: deterministic, as fast as the
// machine) or wall (a Loop on its own thread at 1 kHz, a WallPacer; the caller polls).
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "densort/engine.hpp"
#include "densort/loop.hpp"
#include "io/gate.hpp"

namespace densort::io {

class LocalEngine {
 public:
  /// Builds the engine (throws like Engine) and acquires the lease.
  LocalEngine(const EngineConfig& cfg, ClockKind clock, bool realtime = false);
  ~LocalEngine();

  Engine& engine() noexcept { return *engine_; }
  ClockKind clock() const noexcept { return clock_; }
  std::int64_t client_id() const noexcept { return client_; }
  std::int64_t instance() const noexcept { return instance_; }

  // ---- requests: each returns its seq; the answer comes through reply() ----
  std::int64_t setpoint(const double* q, int n, double duration);
  std::int64_t gains(const PidGains& pid, const VsGains& vs, bool force);
  std::int64_t command(int command, int controller = 0);
  std::int64_t stop(bool estop);
  std::int64_t network(const std::string& path);

  /// The reply to request `seq`, running the loop until it comes: virtual
  /// clock, at most `max_cycles` cycles; wall clock, at most max_cycles ms.
  /// Returns false if none came.
  bool reply(std::int64_t seq, ReplyEvent& out, int max_cycles = 1000);

  /// Virtual clock: run n cycles. Wall clock: wait n periods.
  void step(std::int64_t n);
  /// Status samples since the last call, each with the WIRE fields it would
  /// be published with (densort/status.hpp); the caller keeps what it needs.
  struct Published {
    std::vector<StatusSample> samples;
    std::vector<StatusWire> wire;
  };
  Published take_status();
  /// The latest sample and its WIRE fields (cycle -1 before the first).
  const StatusSample& latest() const noexcept { return latest_; }
  const StatusWire& latest_wire() const noexcept { return latest_wire_; }

  /// Wall clock: the safe stop (FAULT 25, final) and the loop's end.
  void close();

 private:
  template <class Msg>
  std::int64_t send(const char* channel, Msg& m);
  void pump();  // I/O side: status, replies, the gate's poll

  std::unique_ptr<Engine> engine_;
  std::unique_ptr<Gate> gate_;
  std::unique_ptr<Loop> loop_;
  std::unique_ptr<Pacer> pacer_;  // the virtual clock's
  ClockKind clock_;
  auth::Key key_;
  std::int64_t client_, instance_, seq_ = 0, cycle_ = 0;
  Published status_;
  std::vector<ReplyEvent> replies_;
  StatusSample latest_{};
  StatusWire latest_wire_{};
  std::vector<ReplyEvent> scratch_;
  bool closed_ = false;
};

}  // namespace densort::io
