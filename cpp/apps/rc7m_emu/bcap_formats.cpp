// The RC8's slave-mode formats and slvMove's argument and reply in their shapes
// (bcap_server.hpp; docs/rc7m.md, "Formats (RC8)"), strict on counts and types,
// as Denso's driver builds and parses them (denso_robot_core's denso_robot.cpp,
// CreateSendParameter / ParseRecvParameter).
#include <algorithm>
#include <cmath>
#include <cstring>

#include "bcap_server.hpp"

namespace densort::emu {

void BcapServer::set_format(const bcap::Packet& p, bool recv) noexcept {
  if (!o_.rc8) return reply(p, bcap::kENotImpl);  // the RC7M's slave mode has no formats (its driver sets none)
  if (slave_mode_ != kNoSlave) return reply(p, bcap::kEAccessDenied);  // not while streaming
  std::int32_t vals[2] = {0, 0};
  int m = 0;
  if (p.argc < 3 || !(bcap::get_int(p.args[2], vals[0]) || (bcap::get_ints(p.args[2], vals, 2, m) && m == 2)))
    return reply(p, bcap::kEInvalidArg);
  if (!recv) {
    if (vals[0] & ~0x0320) return (void)++c_.bad_format, reply(p, bcap::kEInvalidArg);
    send_fmt_ = vals[0];
  } else {
    const int pose = vals[0] & 0xF;
    if ((vals[0] & ~0x037F) || pose < 1 || pose > 5 || (m == 2 && (vals[1] < 0 || vals[1] > 1)))
      return (void)++c_.bad_format, reply(p, bcap::kEInvalidArg);
    recv_fmt_ = vals[0];
    recv_time_fmt_ = m == 2 ? vals[1] : 0;
  }
  return reply(p, bcap::kSOk);
}

/// The RC8's J pose: R8 x 8 (Denso's driver before v3.1.0), or R8 x 9 whose 9th value is
/// the mode word, 0 or 0x400000 | joint bits, the bits of every joint of the arm set
/// (v3.1.0 on; what a cleared bit would mean is not public, so it is refused). Into v[0..7].
bool BcapServer::move_pose(const bcap::Arg& e, double* v, int& nv) noexcept {
  double vals[9];
  int m = 0;
  if (e.vt != (bcap::kVtR8 | bcap::kVtArray) || !bcap::get_reals(e, vals, 9, m) || (m != 8 && m != 9)) return false;
  if (m == 9) {
    const double w = vals[8];
    if (!(w >= 0 && w <= 0xFFFFFF && w == std::floor(w))) return false;
    const auto word = static_cast<std::uint32_t>(w);
    const std::uint32_t joints = (1u << n_) - 1u;
    if (word != 0 && ((word & ~0xFFu) != 0x400000u || (word & joints) != joints)) return false;
  }
  std::memcpy(v, vals, 8 * sizeof(double));
  nv = 8;
  return true;
}

/// Denso's user I/O elements from element k on: [I4 offset, I4 size in bits (= bytes x 8)]
/// and, for the send side, the UI1[bytes] (the driver: offset 128, one byte: [128, 8, UI1[1]]).
/// The offset at least 128 and on the 8-bit grid (the driver's own checks). k moves past
/// them; bytes is the size in bytes; false if they do not fit.
bool BcapServer::user_io(const bcap::Arg& arg, int& k, bool with_bytes, int& bytes) noexcept {
  bcap::Arg e;
  std::int32_t off = 0, bits = 0;
  auto int_elem = [&](std::int32_t& out) {
    return bcap::variant_element(arg, k++, e) && e.vt == bcap::kVtI4 && bcap::get_int(e, out);
  };
  if (!int_elem(off) || !int_elem(bits)) return false;
  if (off < 128 || off % 8 != 0 || bits <= 0 || bits % 8 != 0 || bits / 8 > 256) return false;
  bytes = bits / 8;
  if (!with_bytes) return true;
  return bcap::variant_element(arg, k++, e) && e.vt == (bcap::kVtUi1 | bcap::kVtArray) &&
         e.count == static_cast<std::uint32_t>(bytes);
}

/// The slvMove argument by the send format: a bare array of the pose (send
/// format 0), or Denso's VARIANT array [pose R8, mini I/O I4, send user I/O
/// (I4 offset, I4 size, UI1 array), receive user I/O (I4 offset, I4 size),
/// hand I/O I4] in the order of its bits. False if it does not fit.
bool BcapServer::move_target(const bcap::Arg& arg, double* v, bool& r4, int& nv) noexcept {
  r4 = false;
  if (send_fmt_ == 0 || !o_.rc8) {
    const std::uint16_t base = arg.vt & ~bcap::kVtArray;
    if (!(arg.vt & bcap::kVtArray) || !(base == bcap::kVtR4 || base == bcap::kVtR8)) return false;
    if (o_.rc8) return move_pose(arg, v, nv);  // RC8: the J pose, R8 x 8 or 9
    int m = 0;
    r4 = base == bcap::kVtR4;
    if (!bcap::get_reals(arg, v, 8, m)) return false;
    nv = m;
    return m == 7 || m == 8;  // RC7M: J1..J6 + 0 (+ 0), R4 or R8
  }
  const bool mini = send_fmt_ & 0x100, suser = send_fmt_ & 0x200, ruser = recv_fmt_ & 0x200, hand = send_fmt_ & 0x20;
  const int count = 1 + mini + 3 * suser + 2 * ruser + hand;
  if (arg.vt != (bcap::kVtVariant | bcap::kVtArray) || arg.count != static_cast<std::uint32_t>(count)) return false;
  bcap::Arg e;
  int k = 0;
  if (!bcap::variant_element(arg, k++, e) || !move_pose(e, v, nv)) return false;
  std::int32_t iv = 0;
  auto int_elem = [&](std::int32_t& out) {
    return bcap::variant_element(arg, k++, e) && e.vt == bcap::kVtI4 && bcap::get_int(e, out);
  };
  int out_bytes = 0, in_bytes = recv_uio_bytes_;
  if (mini && !int_elem(iv)) return false;
  if (suser && !user_io(arg, k, true, out_bytes)) return false;
  if (ruser && !user_io(arg, k, false, in_bytes)) return false;
  if (hand && !int_elem(iv)) return false;
  recv_uio_bytes_ = in_bytes;
  return true;
}

/// The slvMove answer: RC7M, or an RC8 asked for the pose alone, a bare array;
/// otherwise Denso's VARIANT array, in its order: time stamp (I4), pose(s)
/// (one R8 array), mini I/O (I4), user I/O (UI1 array), hand I/O (I4), motor
/// current (R8 x 8).
void BcapServer::move_answer(bcap::Writer& w, bool r4, int nv) noexcept {
  double j[8];
  arm_.angles_deg(j);
  if (!o_.rc8 || recv_fmt_ == 0) {
    if (r4) w.add_r4_array(j, std::min(nv, 8));
    else w.add_r8_array(j, std::min(nv, 8));
    return;
  }
  double pose[18] = {};
  int np = 0;
  switch (recv_fmt_ & 0xF) {
    case 1: arm_.pose_p(pose), np = 7; break;
    case 2: std::memcpy(pose, j, sizeof j), np = 8; break;
    case 3: arm_.pose_t(pose), np = 10; break;
    case 4: arm_.pose_p(pose), std::memcpy(pose + 7, j, sizeof j), np = 15; break;
    case 5: arm_.pose_t(pose), std::memcpy(pose + 10, j, sizeof j), np = 18; break;
  }
  const bool ts = recv_fmt_ & 0x10, hand = recv_fmt_ & 0x20, cur = recv_fmt_ & 0x40, mini = recv_fmt_ & 0x100,
             user = recv_fmt_ & 0x200;
  const int count = 1 + ts + hand + cur + mini + user;
  if (count == 1) return w.add_r8_array(pose, np);
  w.begin_variant_array(count);
  if (ts) w.elem_i4(static_cast<std::int32_t>(recv_time_fmt_ == 1 ? tick_ * 1000 : tick_));  // ms or us
  w.elem_r8_array(pose, np);
  if (mini) w.elem_i4(0);
  if (user) {
    std::uint8_t zeros[256] = {};
    w.elem_ui1_array(zeros, std::clamp(recv_uio_bytes_, 0, 256));
  }
  if (hand) w.elem_i4(0);
  if (cur) {
    double c[8];
    readback_current(c);  // the servo's motor current [A] over the last slave cycle, quantised (record_current)
    w.elem_r8_array(c, 8);
  }
  w.end_variant_array();
}

}  // namespace densort::emu
