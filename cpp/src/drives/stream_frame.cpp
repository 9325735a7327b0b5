#include "densort/drives/stream_frame.hpp"

#include <cmath>
#include <cstring>

#include "wire.hpp"

namespace densort::stream {

namespace {

void wf64(std::uint8_t* p, const double* v, int n) noexcept { std::memcpy(p, v, 8 * static_cast<std::size_t>(n)); }
bool rf64(const std::uint8_t* p, double* v, int n) noexcept {
  std::memcpy(v, p, 8 * static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i)
    if (!std::isfinite(v[i])) return false;
  return true;
}

Error check_header(const std::uint8_t* b, std::size_t len, std::size_t size, std::uint32_t magic, const auth::Key& key,
                   const char* prefix) noexcept {
  if (len != size) return Error::kWrongSize;
  if (wire::get32(b) != magic) return Error::kBadMagic;
  if (wire::get16(b + 4) != kVersion) return Error::kBadVersion;
  if (wire::get16(b + 6) != kJoints) return Error::kBadJoints;
  if (!auth::verify(key, prefix, b, size - auth::kMacBytes, b + size - auth::kMacBytes)) return Error::kBadMac;
  return Error::kNone;
}

std::uint64_t get64(const std::uint8_t* p) noexcept {
  return static_cast<std::uint64_t>(wire::get32(p)) | (static_cast<std::uint64_t>(wire::get32(p + 4)) << 32);
}
void put64(std::uint8_t* p, std::uint64_t v) noexcept {
  wire::put32(p, static_cast<std::uint32_t>(v));
  wire::put32(p + 4, static_cast<std::uint32_t>(v >> 32));
}

}  // namespace

const char* to_string(Error e) noexcept {
  switch (e) {
    case Error::kNone: return "ok";
    case Error::kWrongSize: return "wrong frame size";
    case Error::kBadMagic: return "bad magic";
    case Error::kBadVersion: return "unsupported version";
    case Error::kBadJoints: return "joint count is not 6";
    case Error::kBadMac: return "MAC mismatch (wrong key, or a corrupt frame)";
    case Error::kNotFinite: return "NaN or inf in a field";
  }
  return "?";
}

void encode(const CommandFrame& f, const auth::Key& key, std::uint8_t* b) noexcept {
  wire::put32(b, kCommandMagic);
  wire::put16(b + 4, kVersion);
  wire::put16(b + 6, kJoints);
  wire::put32(b + 8, f.seq);
  wire::put32(b + 12, f.flags);
  wf64(b + 16, f.current, kJoints);
  wf64(b + 64, f.q_target, kJoints);
  wf64(b + 112, f.kp, kJoints);
  wf64(b + 160, f.ki, kJoints);
  wf64(b + 208, f.kd, kJoints);
  put64(b + 256, f.session);
  wf64(b + 264, f.dq, kJoints);
  auth::sign(key, kCommandPrefix, b, kCommandSize - auth::kMacBytes, b + kCommandSize - auth::kMacBytes);
}

void encode(const StateFrame& f, const auth::Key& key, std::uint8_t* b) noexcept {
  wire::put32(b, kStateMagic);
  wire::put16(b + 4, kVersion);
  wire::put16(b + 6, kJoints);
  wire::put32(b + 8, f.seq);
  wire::put32(b + 12, f.ack);
  wire::put32(b + 16, f.flags);
  wire::put32(b + 20, f.watchdog_us);
  wf64(b + 24, f.q, kJoints);
  wf64(b + 72, f.current, kJoints);
  for (int i = 0; i < kJoints; ++i) {
    wire::put32(b + 120 + 4 * i, f.status[i]);
    wire::put32(b + 144 + 4 * i, f.error[i]);
  }
  put64(b + 168, f.session);
  auth::sign(key, kStatePrefix, b, kStateSize - auth::kMacBytes, b + kStateSize - auth::kMacBytes);
}

Error decode(const std::uint8_t* b, std::size_t len, const auth::Key& key, CommandFrame& f) noexcept {
  if (const Error e = check_header(b, len, kCommandSize, kCommandMagic, key, kCommandPrefix); e != Error::kNone)
    return e;
  CommandFrame g;
  g.seq = wire::get32(b + 8);
  g.flags = wire::get32(b + 12);
  if (!rf64(b + 16, g.current, kJoints) || !rf64(b + 64, g.q_target, kJoints) || !rf64(b + 112, g.kp, kJoints) ||
      !rf64(b + 160, g.ki, kJoints) || !rf64(b + 208, g.kd, kJoints) || !rf64(b + 264, g.dq, kJoints))
    return Error::kNotFinite;
  g.session = get64(b + 256);
  f = g;
  return Error::kNone;
}

Error decode(const std::uint8_t* b, std::size_t len, const auth::Key& key, StateFrame& f) noexcept {
  if (const Error e = check_header(b, len, kStateSize, kStateMagic, key, kStatePrefix); e != Error::kNone) return e;
  StateFrame g;
  g.seq = wire::get32(b + 8);
  g.ack = wire::get32(b + 12);
  g.flags = wire::get32(b + 16);
  g.watchdog_us = wire::get32(b + 20);
  if (!rf64(b + 24, g.q, kJoints) || !rf64(b + 72, g.current, kJoints)) return Error::kNotFinite;
  for (int i = 0; i < kJoints; ++i) {
    g.status[i] = wire::get32(b + 120 + 4 * i);
    g.error[i] = wire::get32(b + 144 + 4 * i);
  }
  g.session = get64(b + 168);
  f = g;
  return Error::kNone;
}

}  // namespace densort::stream
