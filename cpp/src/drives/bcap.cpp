#include "densort/drives/bcap.hpp"

#include <cstring>

#include "wire.hpp"

namespace densort::bcap {

namespace {

using wire::get16;
using wire::get32;

/// Bytes per element of a fixed-size VARTYPE (0: not fixed-size).
std::uint32_t elem_size(std::uint16_t base) noexcept {
  switch (base) {
    case kVtI2:
    case kVtBool:
    case kVtUi2: return 2;
    case kVtI4:
    case kVtR4:
    case kVtUi4: return 4;
    case kVtR8:
    case kVtI8:
    case kVtUi8: return 8;
    case kVtUi1:
    case kVtI1: return 1;
    default: return 0;
  }
}

/// Check that `size` data bytes hold `count` elements of vt. depth limits VARIANT nesting.
bool check_data(std::uint16_t vt, std::uint32_t count, const std::uint8_t* p, std::uint32_t size, int depth) noexcept {
  const std::uint16_t base = vt & ~kVtArray;
  if (base == kVtEmpty) return size == 0 && count <= 1 && !(vt & kVtArray);
  if (!(vt & kVtArray) && count != 1) return false;
  if (const std::uint32_t es = elem_size(base)) return static_cast<std::uint64_t>(es) * count == size;
  if (base == kVtBstr) {
    std::uint32_t off = 0;
    for (std::uint32_t k = 0; k < count; ++k) {
      if (size - off < 4) return false;
      const std::uint32_t n = get32(p + off);
      off += 4;
      if (n > size - off || (n & 1u)) return false;
      off += n;
    }
    return off == size;
  }
  if (base == kVtVariant && (vt & kVtArray) && depth > 0) {
    std::uint32_t off = 0;
    for (std::uint32_t k = 0; k < count; ++k) {
      if (size - off < 6) return false;
      const std::uint16_t evt = get16(p + off);
      const std::uint32_t ec = get32(p + off + 2);
      off += 6;
      // element data length: fixed types from the count, BSTR by walking
      const std::uint16_t eb = evt & ~kVtArray;
      std::uint32_t esz = 0;
      if (eb == kVtEmpty) {
        esz = 0;
      } else if (const std::uint32_t es = elem_size(eb)) {
        if (static_cast<std::uint64_t>(es) * ec > size - off) return false;
        esz = es * ec;
      } else if (eb == kVtBstr) {
        std::uint32_t o = off;
        for (std::uint32_t j = 0; j < ec; ++j) {
          if (size - o < 4) return false;
          const std::uint32_t n = get32(p + o);
          o += 4;
          if (n > size - o) return false;
          o += n;
        }
        esz = o - off;
      } else {
        return false;  // nested variants are not used by the RC7M subset
      }
      if (!check_data(evt, ec, p + off, esz, depth - 1)) return false;
      off += esz;
    }
    return off == size;
  }
  return false;
}

}  // namespace

const char* to_string(Error e) noexcept {
  switch (e) {
    case Error::kNone: return "ok";
    case Error::kTooShort: return "shorter than 16 bytes";
    case Error::kBadSoh: return "first byte is not SOH (0x01)";
    case Error::kBadLength: return "length field does not match the packet";
    case Error::kNoEot: return "last byte is not EOT (0x04)";
    case Error::kTooManyArgs: return "too many arguments";
    case Error::kTruncatedArg: return "an argument runs past the end";
    case Error::kBadArg: return "an argument's length does not match its type and count";
    case Error::kBadVartype: return "unknown VARTYPE";
    case Error::kTrailingBytes: return "bytes after the last argument";
  }
  return "?";
}

long peek_length(const std::uint8_t* buf, std::size_t len) noexcept {
  if (len < 1) return 0;
  if (buf[0] != kSoh) return -1;
  if (len < 5) return 0;
  const std::uint32_t n = get32(buf + 1);
  if (n < kMinPacket || n > kMaxPacket) return -1;
  return static_cast<long>(n);
}

Error decode(const std::uint8_t* buf, std::size_t len, Packet& out) noexcept {
  if (len < kMinPacket) return Error::kTooShort;
  if (buf[0] != kSoh) return Error::kBadSoh;
  const std::uint32_t total = get32(buf + 1);
  if (total != len || len > kMaxPacket) return Error::kBadLength;
  if (buf[len - 1] != kEot) return Error::kNoEot;
  out.serial = get16(buf + 5);
  out.reserved = get16(buf + 7);
  out.id = get32(buf + 9);
  const std::uint16_t argc = get16(buf + 13);
  if (argc > kMaxArgs) return Error::kTooManyArgs;
  out.argc = argc;
  std::size_t off = kHeaderSize;
  const std::size_t end = len - 1;  // EOT
  for (int k = 0; k < argc; ++k) {
    if (end - off < 10) return Error::kTruncatedArg;
    const std::uint32_t alen = get32(buf + off);
    if (alen < 6) return Error::kBadArg;
    if (alen > end - off - 4) return Error::kTruncatedArg;
    Arg& a = out.args[k];
    a.vt = get16(buf + off + 4);
    a.count = get32(buf + off + 6);
    a.data = buf + off + 10;
    a.size = alen - 6;
    const std::uint16_t base = a.vt & ~kVtArray;
    if ((a.vt & ~(kVtArray | 0x00FFu)) != 0 ||
        !(base == kVtEmpty || elem_size(base) || base == kVtBstr || base == kVtVariant))
      return Error::kBadVartype;
    if (!check_data(a.vt, a.count, a.data, a.size, 1)) return Error::kBadArg;
    off += 4 + alen;
  }
  if (off != end) return Error::kTrailingBytes;
  return Error::kNone;
}

bool get_int(const Arg& a, std::int32_t& v) noexcept {
  if (a.count != 1) return false;
  switch (a.vt) {
    case kVtI2:
    case kVtBool: v = static_cast<std::int16_t>(get16(a.data)); return true;
    case kVtUi2: v = get16(a.data); return true;
    case kVtI4:
    case kVtUi4: v = static_cast<std::int32_t>(get32(a.data)); return true;
    case kVtUi1: v = a.data[0]; return true;
    case kVtI1: v = static_cast<std::int8_t>(a.data[0]); return true;
    default: return false;
  }
}

bool variant_element(const Arg& a, int k, Arg& out) noexcept {
  if (a.vt != (kVtVariant | kVtArray) || k < 0 || static_cast<std::uint32_t>(k) >= a.count) return false;
  std::uint32_t off = 0;
  for (int j = 0;; ++j) {  // the decoder checked the layout: every element fits
    const std::uint16_t evt = get16(a.data + off);
    const std::uint32_t ec = get32(a.data + off + 2);
    off += 6;
    const std::uint16_t eb = evt & ~kVtArray;
    std::uint32_t esz = 0;
    if (const std::uint32_t es = elem_size(eb)) {
      esz = es * ec;
    } else if (eb == kVtBstr) {
      std::uint32_t o = off;
      for (std::uint32_t i = 0; i < ec; ++i) o += 4 + get32(a.data + o);
      esz = o - off;
    }
    if (j == k) {
      out.vt = evt;
      out.count = ec;
      out.data = a.data + off;
      out.size = esz;
      return true;
    }
    off += esz;
  }
}

bool get_ints(const Arg& a, std::int32_t* out, int max, int& n) noexcept {
  const std::uint16_t base = a.vt & ~kVtArray;
  if (a.count > static_cast<std::uint32_t>(max) || !(base == kVtI4 || base == kVtI2)) return false;
  n = static_cast<int>(a.count);
  for (int i = 0; i < n; ++i)
    out[i] = base == kVtI4 ? static_cast<std::int32_t>(get32(a.data + 4 * i))
                           : static_cast<std::int16_t>(get16(a.data + 2 * i));
  return true;
}

bool get_string(const Arg& a, char* out, std::size_t cap) noexcept {
  if (a.vt != kVtBstr || a.count != 1 || cap == 0) return false;
  const std::uint32_t n = get32(a.data) / 2;
  if (n + 1 > cap) return false;
  for (std::uint32_t i = 0; i < n; ++i) {
    const std::uint16_t c = get16(a.data + 4 + 2 * i);
    out[i] = c < 128 ? static_cast<char>(c) : '?';
  }
  out[n] = '\0';
  return true;
}

bool string_equals(const Arg& a, const char* ascii) noexcept {
  if (a.vt != kVtBstr || a.count != 1) return false;
  const std::size_t n = std::strlen(ascii);
  if (get32(a.data) != 2 * n) return false;
  for (std::size_t i = 0; i < n; ++i)
    if (get16(a.data + 4 + 2 * i) != static_cast<unsigned char>(ascii[i])) return false;
  return true;
}

bool get_reals(const Arg& a, double* out, int max, int& n) noexcept {
  const std::uint16_t base = a.vt & ~kVtArray;
  if (a.count > static_cast<std::uint32_t>(max)) return false;
  n = static_cast<int>(a.count);
  for (int i = 0; i < n; ++i) {
    switch (base) {
      case kVtR4: {
        float f;
        std::memcpy(&f, a.data + 4 * i, 4);  // little-endian host (x86-64, aarch64)
        out[i] = f;
        break;
      }
      case kVtR8: std::memcpy(&out[i], a.data + 8 * i, 8); break;
      case kVtI2: out[i] = static_cast<std::int16_t>(get16(a.data + 2 * i)); break;
      case kVtI4: out[i] = static_cast<std::int32_t>(get32(a.data + 4 * i)); break;
      default: return false;
    }
  }
  return true;
}

// ---------------------------------------------------------------- Writer
bool Writer::room(std::size_t n) noexcept {
  if (overflow_ || pos_ + n + 1 > cap_ || pos_ + n + 1 > kMaxPacket) overflow_ = true;  // +1: EOT
  return !overflow_;
}
void Writer::put16(std::uint16_t v) noexcept {
  buf_[pos_++] = static_cast<std::uint8_t>(v);
  buf_[pos_++] = static_cast<std::uint8_t>(v >> 8);
}
void Writer::put32(std::uint32_t v) noexcept {
  for (int k = 0; k < 4; ++k) buf_[pos_++] = static_cast<std::uint8_t>(v >> (8 * k));
}
void Writer::begin(std::uint16_t serial, std::uint16_t reserved, std::uint32_t id) noexcept {
  pos_ = 0;
  argc_ = 0;
  variant_left_ = -1;
  overflow_ = cap_ < kMinPacket;
  if (overflow_) return;
  buf_[pos_++] = kSoh;
  put32(0);  // length, in finish()
  put16(serial);
  put16(reserved);
  put32(id);
  put16(0);  // argc, in finish()
}
void Writer::arg_header(std::uint32_t data_size, std::uint16_t vt, std::uint32_t count) noexcept {
  put32(6 + data_size);
  put16(vt);
  put32(count);
  ++argc_;
}
void Writer::add_empty() noexcept {
  if (!room(10)) return;
  arg_header(0, kVtEmpty, 1);
}
void Writer::add_i2(std::int16_t v) noexcept {
  if (!room(12)) return;
  arg_header(2, kVtI2, 1);
  put16(static_cast<std::uint16_t>(v));
}
void Writer::add_bool(bool v) noexcept {
  if (!room(12)) return;
  arg_header(2, kVtBool, 1);
  put16(v ? 0xFFFFu : 0u);  // VARIANT_TRUE = -1
}
void Writer::add_i4(std::int32_t v) noexcept {
  if (!room(14)) return;
  arg_header(4, kVtI4, 1);
  put32(static_cast<std::uint32_t>(v));
}
void Writer::add_r4(double v) noexcept {
  if (!room(14)) return;
  arg_header(4, kVtR4, 1);
  const float f = static_cast<float>(v);
  std::memcpy(buf_ + pos_, &f, 4);
  pos_ += 4;
}
void Writer::add_r8(double v) noexcept {
  if (!room(18)) return;
  arg_header(8, kVtR8, 1);
  std::memcpy(buf_ + pos_, &v, 8);
  pos_ += 8;
}
void Writer::add_bstr(const char* s) noexcept {
  const std::size_t n = std::strlen(s);
  if (!room(10 + 4 + 2 * n)) return;
  arg_header(static_cast<std::uint32_t>(4 + 2 * n), kVtBstr, 1);
  put32(static_cast<std::uint32_t>(2 * n));
  for (std::size_t i = 0; i < n; ++i) put16(static_cast<unsigned char>(s[i]));
}
void Writer::add_r4_array(const double* v, int n) noexcept {
  if (n < 0 || !room(10 + 4 * static_cast<std::size_t>(n))) return;
  arg_header(static_cast<std::uint32_t>(4 * n), kVtR4 | kVtArray, static_cast<std::uint32_t>(n));
  for (int i = 0; i < n; ++i) {
    const float f = static_cast<float>(v[i]);
    std::memcpy(buf_ + pos_, &f, 4);
    pos_ += 4;
  }
}
void Writer::add_r8_array(const double* v, int n) noexcept {
  if (n < 0 || !room(10 + 8 * static_cast<std::size_t>(n))) return;
  arg_header(static_cast<std::uint32_t>(8 * n), kVtR8 | kVtArray, static_cast<std::uint32_t>(n));
  std::memcpy(buf_ + pos_, v, 8 * static_cast<std::size_t>(n));
  pos_ += 8 * static_cast<std::size_t>(n);
}
void Writer::add_ui4(std::uint32_t v) noexcept {
  if (!room(14)) return;
  arg_header(4, kVtUi4, 1);
  put32(v);
}
void Writer::add_bstr_array(const char* const* s, int n) noexcept {
  if (n < 0) return;
  std::size_t data = 0;
  for (int k = 0; k < n; ++k) data += 4 + 2 * std::strlen(s[k]);
  if (!room(10 + data)) return;
  arg_header(static_cast<std::uint32_t>(data), kVtBstr | kVtArray, static_cast<std::uint32_t>(n));
  for (int k = 0; k < n; ++k) {
    const std::size_t m = std::strlen(s[k]);
    put32(static_cast<std::uint32_t>(2 * m));
    for (std::size_t i = 0; i < m; ++i) put16(static_cast<unsigned char>(s[k][i]));
  }
}
void Writer::elem_bstr(const char* s) noexcept {
  const std::size_t m = std::strlen(s);
  if (variant_left_ <= 0 || !room(10 + 2 * m)) return (void)(overflow_ = true);
  put16(kVtBstr);
  put32(1);
  put32(static_cast<std::uint32_t>(2 * m));
  for (std::size_t i = 0; i < m; ++i) put16(static_cast<unsigned char>(s[i]));
  --variant_left_;
}
void Writer::add_i4_array(const std::int32_t* v, int n) noexcept {
  if (n < 0 || !room(10 + 4 * static_cast<std::size_t>(n))) return;
  arg_header(static_cast<std::uint32_t>(4 * n), kVtI4 | kVtArray, static_cast<std::uint32_t>(n));
  for (int i = 0; i < n; ++i) put32(static_cast<std::uint32_t>(v[i]));
}
void Writer::begin_variant_array(int n) noexcept {
  if (n < 0 || !room(10)) return;
  variant_at_ = pos_;
  arg_header(0, kVtVariant | kVtArray, static_cast<std::uint32_t>(n));  // length patched at the end
  variant_left_ = n;
}
void Writer::elem_i4(std::int32_t v) noexcept {
  if (variant_left_ <= 0 || !room(10)) return (void)(overflow_ = true);
  put16(kVtI4);
  put32(1);
  put32(static_cast<std::uint32_t>(v));
  --variant_left_;
}
void Writer::elem_r8_array(const double* v, int n) noexcept {
  if (variant_left_ <= 0 || n < 0 || !room(6 + 8 * static_cast<std::size_t>(n))) return (void)(overflow_ = true);
  put16(kVtR8 | kVtArray);
  put32(static_cast<std::uint32_t>(n));
  std::memcpy(buf_ + pos_, v, 8 * static_cast<std::size_t>(n));
  pos_ += 8 * static_cast<std::size_t>(n);
  --variant_left_;
}
void Writer::elem_ui1_array(const std::uint8_t* v, int n) noexcept {
  if (variant_left_ <= 0 || n < 0 || !room(6 + static_cast<std::size_t>(n))) return (void)(overflow_ = true);
  put16(kVtUi1 | kVtArray);
  put32(static_cast<std::uint32_t>(n));
  std::memcpy(buf_ + pos_, v, static_cast<std::size_t>(n));
  pos_ += static_cast<std::size_t>(n);
  --variant_left_;
}
void Writer::end_variant_array() noexcept {
  if (overflow_) return;
  if (variant_left_ != 0) {  // fewer elements than announced
    overflow_ = true;
    return;
  }
  const std::uint32_t len = static_cast<std::uint32_t>(pos_ - variant_at_ - 4);
  for (int k = 0; k < 4; ++k) buf_[variant_at_ + k] = static_cast<std::uint8_t>(len >> (8 * k));
  variant_left_ = -1;
}
std::size_t Writer::finish() noexcept {
  if (overflow_ || variant_left_ >= 0 || argc_ > kMaxArgs || pos_ + 1 > cap_) return 0;
  buf_[pos_++] = kEot;
  const std::uint32_t n = static_cast<std::uint32_t>(pos_);
  for (int k = 0; k < 4; ++k) buf_[1 + k] = static_cast<std::uint8_t>(n >> (8 * k));
  buf_[13] = static_cast<std::uint8_t>(argc_);
  buf_[14] = static_cast<std::uint8_t>(argc_ >> 8);
  return pos_;
}

}  // namespace densort::bcap
