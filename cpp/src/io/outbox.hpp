// The engine's outbound messages, encoded and signed in one place (I/O thread):
// status_t from a StatusSample, reply_t from a ReplyEvent, timing_t. Each is
// fixed-size; its mac, the last 32 bytes, is HMAC-SHA-256 under the key over
// "CHANNEL\0" + every byte before it (zero with --insecure).
#pragma once

#include <cstdint>
#include <vector>

#include "densort/auth.hpp"
#include "densort/engine.hpp"

namespace densort {
class timing_t;
}

namespace densort::io {

/// The WIRE fields' sources (densort/status.hpp) as the engine publishes them now.
WireSources wire_sources(const Engine& e, std::int64_t instance, std::int64_t engine_time_ms,
                         bool authenticated) noexcept;

class Outbox {
 public:
  Outbox(bool sign, const auth::Key& key, std::int64_t instance);
  /// status_t bytes for one sample; refusal counters and the clock from the engine.
  const std::vector<std::uint8_t>& status(const StatusSample& s, const Engine& e, std::int64_t engine_time_ms);
  const std::vector<std::uint8_t>& reply(const ReplyEvent& r, std::int64_t lease_holder, std::int64_t utime);
  const std::vector<std::uint8_t>& timing(densort::timing_t& t);
  std::int64_t instance() const noexcept { return instance_; }

 private:
  template <class Msg>
  const std::vector<std::uint8_t>& seal(const Msg& m, const char* channel);
  bool sign_;
  auth::Key key_;
  std::int64_t instance_;
  std::vector<std::uint8_t> buf_;
};

}  // namespace densort::io
