// densort/drives/bcap.hpp — Denso b-CAP packets: encode and decode, fixed
// buffers, no allocation (RT-safe), every malformed packet refused.
//
// Wire format (all integers little-endian; Denso "Specifications of b-CAP
// Communication for RC8" v1.0.1; docs/rc7m.md, "b-CAP slave mode"):
//   off  size  field
//   0    1     SOH 0x01
//   1    4     total length, SOH..EOT inclusive (minimum 16)
//   5    2     serial number (client increments; wraps 65535 -> 1)
//   7    2     reserved: 0 over TCP, the serial again over UDP
//   9    4     function ID (request) or HRESULT (reply)
//   13   2     argument count
//   15   ...   arguments: uint32 length (bytes after this field),
//                          uint16 VARTYPE, uint32 element count, data
//   end  1     EOT 0x04
// Data: I2/I4/R4/R8/BOOL/UI1 packed (count elements; a scalar has count 1);
// BSTR: per element uint32 byte length + UTF-16LE; VARIANT array: per element
// uint16 VARTYPE + uint32 count + data; EMPTY: no data.
// Worked example (the reference): Service_Start = 01 10000000 0000 0000 01000000 0000 04.
#pragma once

#include <cstddef>
#include <cstdint>

namespace densort::bcap {

// ---- VARTYPEs (COM's numbering). Handles go out as I4: Denso's client library (bcap_core's
// bcap_client.c) encodes every handle so, whatever VARIANT its ROS driver built; UI4 is read too.
inline constexpr std::uint16_t kVtEmpty = 0, kVtI2 = 2, kVtI4 = 3, kVtR4 = 4, kVtR8 = 5, kVtBstr = 8, kVtBool = 11,
                               kVtVariant = 12, kVtI1 = 16, kVtUi1 = 17, kVtUi2 = 18, kVtUi4 = 19, kVtI8 = 20,
                               kVtUi8 = 21, kVtArray = 0x2000;

// ---- function IDs (the subset densort uses and its emulator serves)
inline constexpr std::int32_t kServiceStart = 1, kServiceStop = 2, kControllerConnect = 3, kControllerDisconnect = 4,
                              kControllerGetRobot = 7, kControllerGetTask = 8, kControllerExecute = 17,
                              kControllerGetVariable = 9, kControllerGetRobotNames = 13, kControllerGetTaskNames = 14,
                              kControllerGetVariableNames = 15, kRobotGetVariable = 62, kRobotExecute = 64,
                              kRobotHalt = 70, kRobotRelease = 84, kTaskGetVariable = 85, kTaskStart = 88,
                              kTaskStop = 89, kTaskRelease = 99, kVariableGetValue = 101, kVariablePutValue = 102,
                              kVariablePutId = 109, kVariableRelease = 111;

// ---- HRESULTs
inline constexpr std::uint32_t kSOk = 0x00000000u;
inline constexpr std::uint32_t kSExecuting = 0x00000900u;   ///< still running; final reply follows
inline constexpr std::uint32_t kSBufFull = 0x0F200501u;     ///< slvMove accepted, buffer now full
inline constexpr std::uint32_t kEBufFull = 0x83201483u;     ///< slvMove refused: buffer full, resend
inline constexpr std::uint32_t kECmdDelay = 0x84201482u;    ///< "command value creation delay": missed cycle
inline constexpr std::uint32_t kEAccelLimit = 0x84204041u;  ///< abrupt stop / acceleration (0x8420404x)
inline constexpr std::uint32_t kESpeedLimit = 0x84204051u;  ///< speed limit (0x8420405x)
// Per-joint families (docs/rc7m.md, "Slave-mode errors"): base + joint (1..8)
inline constexpr std::uint32_t kESoftLimitBase = 0x83204070u;   ///< J1..J8 beyond the software motion limit
inline constexpr std::uint32_t kESpeedLimitBase = 0x84204050u;  ///< J1..J8 command speed over its limit
inline constexpr std::uint32_t kEAccelLimitBase = 0x84204040u;  ///< J1..J8 command acceleration over its limit
inline constexpr std::uint32_t kENotSlave = 0x83500121u;  ///< slvMove outside slave mode (after an error ended it)
inline constexpr std::uint32_t kENotImpl = 0x80004001u;
inline constexpr std::uint32_t kEFail = 0x80004005u;
inline constexpr std::uint32_t kEInvalidArg = 0x80070057u;
inline constexpr std::uint32_t kEHandle = 0x80070006u;  ///< E_HANDLE: no such object (a released or foreign handle)
inline constexpr std::uint32_t kEAccessDenied = 0x80070005u;  ///< E_ACCESSDENIED
inline constexpr std::uint32_t kEBusyProc = 0x800700AAu;      ///< E_BUSY_PROC: a call of this client still runs
// Codes the densort emulator uses where the public documents name none (docs/rc7m.md):
inline constexpr std::uint32_t kEMotorOff = 0x83201481u;     ///< slvChangeMode with motor off
inline constexpr std::uint32_t kENotTakeArm = 0x83201484u;   ///< RC8: slvChangeMode / slvMove without TakeArm
inline constexpr std::uint32_t kEArmTaken = 0x83201485u;     ///< the arm is held by another client
inline constexpr std::uint32_t kENoSlaveTask = 0x83201486u;  ///< RC7M: slvChangeMode without the RobSlave task running
inline constexpr std::uint32_t kEClientLost = 0x83201487u;   ///< the client holding slave mode went silent (watchdog)
/// True for a failure HRESULT (bit 31 set).
inline constexpr bool failed(std::uint32_t hr) noexcept { return (hr & 0x80000000u) != 0; }

inline constexpr std::size_t kHeaderSize = 15;   ///< SOH .. argument count
inline constexpr std::size_t kMinPacket = 16;    ///< header + EOT
inline constexpr std::size_t kMaxPacket = 4096;  ///< densort's cap (UDP allows 488)
inline constexpr std::size_t kMaxUdpPacket = 488;
inline constexpr int kMaxArgs = 16;
inline constexpr std::uint8_t kSoh = 0x01, kEot = 0x04;

/// One decoded argument: a view into the packet bytes.
struct Arg {
  std::uint16_t vt = kVtEmpty;
  std::uint32_t count = 0;
  const std::uint8_t* data = nullptr;  ///< first data byte
  std::uint32_t size = 0;              ///< data bytes
};

/// A decoded packet (views into the caller's buffer; valid while it lives).
struct Packet {
  std::uint16_t serial = 0, reserved = 0;
  std::uint32_t id = 0;  ///< function ID (request) or HRESULT (reply)
  int argc = 0;
  Arg args[kMaxArgs];
};

enum class Error : int {
  kNone = 0,
  kTooShort,       ///< fewer than 16 bytes
  kBadSoh,         ///< first byte not 0x01
  kBadLength,      ///< length field differs from the bytes given, or beyond kMaxPacket
  kNoEot,          ///< last byte not 0x04
  kTooManyArgs,    ///< argument count above kMaxArgs
  kTruncatedArg,   ///< an argument runs past the end
  kBadArg,         ///< an argument's length does not match its VARTYPE and count
  kBadVartype,     ///< unknown VARTYPE
  kTrailingBytes,  ///< bytes between the last argument and EOT
};
const char* to_string(Error e) noexcept;

/// Decode one whole packet of exactly `len` bytes. RT-safe; never reads past len.
Error decode(const std::uint8_t* buf, std::size_t len, Packet& out) noexcept;
/// For stream transports (TCP): how many bytes the packet starting at buf
/// claims (0 if fewer than 5 bytes are there yet; -1 if it cannot be b-CAP).
long peek_length(const std::uint8_t* buf, std::size_t len) noexcept;

// ---- reading arguments (false if the type does not fit)
bool get_int(const Arg& a, std::int32_t& v) noexcept;  ///< I1, I2, I4, UI1, UI2, UI4 (as its bits), BOOL scalar
/// Element k of a VARIANT array, as an Arg of its own. False if a is not a
/// VARIANT array or has fewer elements. Walks the elements (k+1 steps).
bool variant_element(const Arg& a, int k, Arg& out) noexcept;
/// I4 / I2 array (or scalar) into ints; n = element count. False if > max.
bool get_ints(const Arg& a, std::int32_t* out, int max, int& n) noexcept;
/// BSTR scalar as ASCII (non-ASCII -> '?'), NUL-terminated; false if it does not fit in cap.
bool get_string(const Arg& a, char* out, std::size_t cap) noexcept;
bool string_equals(const Arg& a, const char* ascii) noexcept;
/// R4 / R8 / I2 / I4 array (or scalar) into doubles; n = element count. False if > max.
bool get_reals(const Arg& a, double* out, int max, int& n) noexcept;

/// Builds one packet into a caller's buffer. Overflow makes finish() return 0.
class Writer {
 public:
  Writer(std::uint8_t* buf, std::size_t cap) noexcept : buf_(buf), cap_(cap) {}
  void begin(std::uint16_t serial, std::uint16_t reserved, std::uint32_t id) noexcept;
  void add_empty() noexcept;
  void add_i2(std::int16_t v) noexcept;
  void add_i4(std::int32_t v) noexcept;
  void add_r4(double v) noexcept;  ///< a scalar, stored as float32
  void add_r8(double v) noexcept;
  void add_bool(bool v) noexcept;
  void add_bstr(const char* ascii) noexcept;
  void add_r4_array(const double* v, int n) noexcept;  ///< stored as float32
  void add_r8_array(const double* v, int n) noexcept;
  void add_ui4(std::uint32_t v) noexcept;
  void add_bstr_array(const char* const* ascii, int n) noexcept;
  void add_i4_array(const std::int32_t* v, int n) noexcept;
  /// A VARIANT array of n elements: begin, then exactly n elem_* calls, then end.
  void begin_variant_array(int n) noexcept;
  void elem_i4(std::int32_t v) noexcept;
  void elem_r8_array(const double* v, int n) noexcept;
  void elem_ui1_array(const std::uint8_t* v, int n) noexcept;
  void elem_bstr(const char* ascii) noexcept;
  void end_variant_array() noexcept;
  /// Total length in bytes (length field, argc and EOT written), 0 on overflow.
  std::size_t finish() noexcept;

 private:
  bool room(std::size_t n) noexcept;
  void put16(std::uint16_t v) noexcept;
  void put32(std::uint32_t v) noexcept;
  void arg_header(std::uint32_t data_size, std::uint16_t vt, std::uint32_t count) noexcept;
  std::uint8_t* buf_;
  std::size_t cap_, pos_ = 0, variant_at_ = 0;
  int argc_ = 0, variant_left_ = -1;
  bool overflow_ = false;
};

/// Next client serial: 1, 2, ..., 65535, 1, ... (0 is never used).
inline std::uint16_t next_serial(std::uint16_t s) noexcept {
  return s == 65535 ? 1 : static_cast<std::uint16_t>(s + 1);
}

}  // namespace densort::bcap
