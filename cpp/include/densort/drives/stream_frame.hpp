// densort/drives/stream_frame.hpp — the densort stream protocol, version 2:
// one fixed-layout binary frame each way per 1 ms cycle between densort-engine
// and the RC7M side (the dissertation's split, §6: the hardware process with
// Denso Read/Write behind a stream server, the controller in another), each
// frame authenticated with a shared key (densort/auth.hpp).
//
// Byte layout (little-endian; IEEE-754 doubles); docs/rc7m.md has the tables.
//
// Command frame, engine -> RC7M side, 344 bytes:
//   0   u32  magic 0x43534E44 ("DNSC")       4   u16 version (2)
//   6   u16  joints (6)                      8   u32 seq (1, 2, ...; wraps to 1)
//   12  u32  flags: bit0 MOTOR_ON, bit1 ACK (clear a latched e-stop/watchdog),
//                   bit2 POSITION_VALID (servo q_target with the gains below),
//                   bit3 VELOCITY_VALID (Denso's velocity mode: servo a target
//                   that advances by dq each cycle; q_target is then ignored)
//   16  f64  current[6]  feed-forward motor current [A]  (tau = G Kt i, Table 6.1)
//   64  f64  q_target[6] position target [rad]
//   112 f64  kp[6] [A/rad], ki[6] [A/(rad s)], kd[6] [A s/rad]: the RC7M's own
//            servo PID, 0 by default as the manufacturer advises
//   256 u64  session: the RC7M side's session id this command answers (0: hello)
//   264 f64  dq[6]       position increment per cycle [rad] (velocity mode)
//   312 u8   mac[32] = HMAC-SHA-256(key, "densort.stream.command" || 0 || bytes 0..311)
// State frame, RC7M side -> engine, 208 bytes:
//   0   u32  magic 0x53534E44 ("DNSS")       4   u16 version (2)
//   6   u16  joints (6)                      8   u32 seq (the RC7M's cycle count, +1 per 1 ms)
//   12  u32  ack: seq of the last command applied (0 none)
//   16  u32  flags: bit0 MOTOR_ON, bit1 ESTOP (input active), bit2 WATCHDOG
//                   (motor power cut: no valid command in time), bit3 FAULT
//   20  u32  watchdog time [us]
//   24  f64  q[6]        joint angles [rad] (quantised encoders, Table 6.1)
//   72  f64  current[6]  measured motor currents [A]
//   120 u32  status[6]   per joint: bit0 motor on, bit1 current saturated, bit2 fault
//   144 u32  error[6]    per joint error code (0 none)
//   168 u64  session: random, new for each peer the RC7M side locks on (never 0)
//   176 u8   mac[32] = HMAC-SHA-256(key, "densort.stream.state" || 0 || bytes 0..175)
// Sequence numbers compare by serial arithmetic (RFC 1982): a is newer than b
// iff 0 < (a - b) mod 2^32 < 2^31; a receiver applies a frame only if it is
// newer than the last one applied and at most kMaxSeqJump ahead of it.
#pragma once

#include <cstddef>
#include <cstdint>

#include "densort/auth.hpp"

namespace densort::stream {

inline constexpr std::uint32_t kCommandMagic = 0x43534E44u;  // "DNSC"
inline constexpr std::uint32_t kStateMagic = 0x53534E44u;    // "DNSS"
inline constexpr std::uint16_t kVersion = 2;
inline constexpr int kJoints = 6;
inline constexpr std::size_t kCommandSize = 344;
inline constexpr std::size_t kStateSize = 208;
inline constexpr const char* kCommandPrefix = "densort.stream.command";
inline constexpr const char* kStatePrefix = "densort.stream.state";
/// The largest sequence step a receiver accepts (1 s of 1 ms frames): a longer
/// gap is a lost link anyway (the engine faults after max_misses), and a
/// bounded step keeps one frame from moving the window half-way round.
inline constexpr std::uint32_t kMaxSeqJump = 1000;

inline constexpr std::uint32_t kCmdMotorOn = 1u << 0, kCmdAck = 1u << 1, kCmdPositionValid = 1u << 2,
                               kCmdVelocityValid = 1u << 3;
inline constexpr std::uint32_t kStMotorOn = 1u << 0, kStEstop = 1u << 1, kStWatchdog = 1u << 2, kStFault = 1u << 3;

struct CommandFrame {
  std::uint32_t seq = 0, flags = 0;
  double current[kJoints] = {}, q_target[kJoints] = {}, kp[kJoints] = {}, ki[kJoints] = {}, kd[kJoints] = {};
  std::uint64_t session = 0;
  double dq[kJoints] = {};
};
struct StateFrame {
  std::uint32_t seq = 0, ack = 0, flags = 0, watchdog_us = 0;
  double q[kJoints] = {}, current[kJoints] = {};
  std::uint32_t status[kJoints] = {}, error[kJoints] = {};
  std::uint64_t session = 0;
};

enum class Error : int { kNone = 0, kWrongSize, kBadMagic, kBadVersion, kBadJoints, kBadMac, kNotFinite };
const char* to_string(Error e) noexcept;

/// Encode and sign into exactly kCommandSize / kStateSize bytes. RT-safe.
void encode(const CommandFrame& f, const auth::Key& key, std::uint8_t* out) noexcept;
void encode(const StateFrame& f, const auth::Key& key, std::uint8_t* out) noexcept;
/// Decode and validate (size, magic, version, joints, MAC, finite values). RT-safe.
Error decode(const std::uint8_t* buf, std::size_t len, const auth::Key& key, CommandFrame& f) noexcept;
Error decode(const std::uint8_t* buf, std::size_t len, const auth::Key& key, StateFrame& f) noexcept;

/// RFC 1982 serial comparison: a newer than b.
inline bool newer(std::uint32_t a, std::uint32_t b) noexcept {
  const std::uint32_t d = a - b;
  return d != 0 && d < 0x80000000u;
}
/// a newer than b and at most kMaxSeqJump ahead (b == 0: nothing used yet, any a).
inline bool acceptable(std::uint32_t a, std::uint32_t b) noexcept {
  return b == 0 ? a != 0 : (newer(a, b) && a - b <= kMaxSeqJump);
}
inline std::uint32_t next_seq(std::uint32_t s) noexcept { return s == 0xFFFFFFFFu ? 1u : s + 1u; }

}  // namespace densort::stream
