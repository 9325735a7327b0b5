// The engine's inbound path (docs/engine.md, "Authentication and authority"):
// raw LCM bytes in, a decision out, on the I/O thread. Nothing here runs on
// the RT thread; nothing here can be crashed or hung by any byte sequence
// (every inbound type has a fixed size, so decoding reads fixed offsets of a
// buffer whose size was checked first; tests/cpp/test_gate.cpp fuzzes it under
// AddressSanitizer and UBSan).
//
// One message, in this order:
//   1. size and fingerprint: the channel's type exactly (an older densort
//      version's fingerprint is refused as such, 31);
//   2. the MAC, HMAC-SHA-256 under the key over "CHANNEL\0" + the bytes before
//      it (14) — unless the engine runs --insecure;
//   3. the addressed instance (35), freshness against the engine's clock and
//      a strictly increasing seq per client (15; the client table forgets a
//      client only after the freshness window, so nothing can be replayed);
//   4. authority: the lease holder may command; HOLD and ESTOP are open to any
//      authenticated client (16, 17);
//   5. the engine's own validation and hand-off (Engine::submit_*).
// Every message that names a client gets one reply (DENSORT_REPLY): here when
// it is refused, from the loop when it is applied.
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>
#include <unordered_map>
#include <vector>

#include "densort/auth.hpp"
#include "densort/engine.hpp"

namespace densort {
class command_t;
}

namespace densort::io {

/// Channels (lcm_types/densort; docs/engine.md, "Messages").
inline constexpr const char* kSetpointChannel = "DENSORT_SETPOINT";
inline constexpr const char* kGainsChannel = "DENSORT_GAINS";
inline constexpr const char* kCommandChannel = "DENSORT_COMMAND";
inline constexpr const char* kStopChannel = "DENSORT_STOP";
inline constexpr const char* kNetworkChannel = "DENSORT_NETWORK";
inline constexpr const char* kStatusChannel = "DENSORT_STATUS";
inline constexpr const char* kReplyChannel = "DENSORT_REPLY";
inline constexpr const char* kTimingChannel = "DENSORT_TIMING";

struct GateConfig {
  bool authenticate = true;        ///< false: --insecure (no MAC checked)
  auth::Key key;                   ///< the shared key
  std::int64_t instance = 0;       ///< this engine's instance id
  double lease_timeout_s = 0.5;    ///< the lease expires after this long without a message from its holder
  std::int64_t window_ms = 10000;  ///< freshness window of engine_time_ms, and how long a client is remembered
  std::size_t max_clients = 1024;  ///< clients remembered at once (more: 32, too many clients)
  double unauthenticated_replies_per_s = 50;  ///< answers to bad-MAC messages, at most (no amplifier)
};

/// An answer to publish on DENSORT_REPLY.
struct Answer {
  bool send = false;
  bool authenticated = true;  ///< false: the request's MAC failed (the reply still is signed by the engine)
  ReplyEvent ev;
};

class Gate {
 public:
  /// Queue a network load on the loader thread (kNone) or refuse it. The
  /// loader's result comes back through post_network_result().
  using NetworkLoader = std::function<Reason(const Requester&, const std::string& path)>;
  Gate(Engine& engine, GateConfig cfg, NetworkLoader loader);

  /// One inbound message (I/O thread), that arrived `waited_ms` ago (time in
  /// LCM's queue: a renewal counts from its arrival). Never throws.
  Answer handle(std::string_view channel, const std::uint8_t* data, std::size_t n, std::int64_t now_ms,
                std::int64_t waited_ms = 0) noexcept;
  /// Every I/O iteration: replies for the stops the loop has applied and the
  /// loader's results, and the lease's expiry (which HOLDs the engine).
  void poll(std::int64_t now_ms, std::vector<ReplyEvent>& out);
  /// From the loader thread: the result of a network load that failed (a good
  /// one is answered by the loop when it swaps it in).
  void post_network_result(const Requester& who, Reason r);

  std::int64_t lease_holder() const noexcept { return holder_; }
  bool authenticate() const noexcept { return cfg_.authenticate; }
  const GateConfig& config() const noexcept { return cfg_; }
  struct Counters {
    std::int64_t messages = 0, malformed = 0, old_version = 0, unauthenticated = 0, replayed = 0, wrong_instance = 0,
                 not_holder = 0, accepted = 0, lease_expiries = 0;
  };
  const Counters& counters() const noexcept { return n_; }

 private:
  /// Count the refusal (status) and answer it.
  Answer refuse(const Requester& who, RequestKind kind, int command, Reason r, bool authenticated = true) noexcept;
  /// Answer without counting (applied, or counted elsewhere).
  Answer answer(const Requester& who, RequestKind kind, int command, Reason r, bool authenticated = true) noexcept;
  bool holds_lease(std::int64_t client, std::int64_t now_ms) const noexcept;
  void renew(std::int64_t client, std::int64_t now_ms) noexcept;
  std::int64_t waited_ms_ = 0;  // of the message being handled
  // handle()'s steps, in order (the file's header): each refusal is an answer
  struct Inbound;  // one decoded message (gate.cpp)
  bool decode(std::string_view channel, const std::uint8_t* data, std::size_t n, Inbound& in) noexcept;
  std::optional<Answer> check_mac(std::string_view channel, const std::uint8_t* data, std::size_t n,
                                  std::int64_t now_ms, const Inbound& in) noexcept;
  std::optional<Answer> check_fresh(const Inbound& in, std::int64_t now_ms) noexcept;
  Answer submit(std::string_view channel, const Inbound& in, std::int64_t now_ms) noexcept;
  Reason submit_gains(const Inbound& in) noexcept;
  Reason submit_network(const Inbound& in) noexcept;
  Answer on_command(std::string_view channel, const densort::command_t& m, const Requester& who,
                    std::int64_t now_ms) noexcept;

  Engine& engine_;
  GateConfig cfg_;
  NetworkLoader loader_;
  Counters n_;
  // replay protection: the newest seq and the last time seen, per client
  struct Seen {
    std::int64_t seq, ms;
  };
  std::unordered_map<std::int64_t, Seen> clients_;
  std::int64_t next_sweep_ms_ = 0;
  // the lease
  std::int64_t holder_ = 0, deadline_ms_ = 0;
  // stops waiting for the loop (generation of the request)
  struct PendingStop {
    Requester who;
    bool estop;
    std::uint64_t gen;
    int command;
  };
  std::vector<PendingStop> stops_;
  // unauthenticated replies: a token bucket
  double tokens_ = 0;
  std::int64_t tokens_ms_ = 0;
  // loader results (loader thread -> I/O thread)
  std::mutex loaded_mu_;
  std::vector<ReplyEvent> loaded_;
};

/// The fingerprints of densort 0.1's message types (before authentication),
/// so that an old client is told why it is refused (31).
struct OldFingerprint {
  const char* channel;
  std::uint64_t fingerprint;
};
inline constexpr OldFingerprint kVersion1Fingerprints[] = {{kSetpointChannel, 0xaf938a9f28d29a15ULL},
                                                           {kGainsChannel, 0x4d5e71baf458e087ULL},
                                                           {kCommandChannel, 0xabf2d2756e659432ULL},
                                                           {kNetworkChannel, 0x5c2dc84a79c89a65ULL}};

}  // namespace densort::io
