#include "densort/auth.hpp"
#include "densort/error.hpp"

#include <fcntl.h>
#include <sodium.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <stdexcept>

namespace densort::auth {

namespace {

void init() {
  static const int rc = sodium_init();  // thread-safe, idempotent
  if (rc < 0) throw AuthError("libsodium failed to initialise");
}

int hexval(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

[[noreturn]] void fail(const std::string& path, const std::string& why) {
  throw AuthError("key file " + path + ": " + why);
}

void make_dirs(const std::string& dir) {
  if (dir.empty()) return;
  struct stat st {};
  if (::stat(dir.c_str(), &st) == 0) return;
  const auto slash = dir.find_last_of('/');
  if (slash != std::string::npos && slash > 0) make_dirs(dir.substr(0, slash));
  if (::mkdir(dir.c_str(), 0700) != 0 && errno != EEXIST)
    throw AuthError("cannot create folder " + dir + ": " + std::strerror(errno));
}

}  // namespace

std::string default_key_path() {
  if (const char* p = std::getenv("DENSORT_KEY_FILE"); p && *p) return p;
  if (const char* x = std::getenv("XDG_CONFIG_HOME"); x && *x) return std::string(x) + "/densort/key";
  const char* home = std::getenv("HOME");
  return std::string(home && *home ? home : "/root") + "/.config/densort/key";
}

Key load_key(const std::string& path) {
  init();
  const int fd = ::open(path.c_str(), O_RDONLY | O_NOFOLLOW | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) fail(path, std::string("cannot open: ") + std::strerror(errno));
  struct stat st {};
  if (::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
    ::close(fd);
    fail(path, "not a regular file");
  }
  if (st.st_mode & 077) {
    ::close(fd);
    char mode[8];
    std::snprintf(mode, sizeof mode, "%03o", static_cast<unsigned>(st.st_mode & 0777));
    fail(path, std::string("readable or writable by group or others (mode ") + mode + "): chmod 600 " + path);
  }
  if (st.st_uid != ::geteuid() && ::geteuid() != 0) {
    ::close(fd);
    fail(path, "belongs to another user");
  }
  char buf[80];
  const ssize_t n = ::read(fd, buf, sizeof buf);
  ::close(fd);
  std::size_t len = n > 0 ? static_cast<std::size_t>(n) : 0;
  while (len > 0 && (buf[len - 1] == '\n' || buf[len - 1] == '\r')) --len;
  if (len != 2 * kKeyBytes) fail(path, "expected 64 hex digits (densort key new)");
  Key k;
  for (std::size_t i = 0; i < kKeyBytes; ++i) {
    const int hi = hexval(buf[2 * i]), lo = hexval(buf[2 * i + 1]);
    if (hi < 0 || lo < 0) fail(path, "expected 64 hex digits (densort key new)");
    k.bytes[i] = static_cast<std::uint8_t>(hi * 16 + lo);
  }
  return k;
}

Key create_key(const std::string& path) {
  init();
  const auto slash = path.find_last_of('/');
  if (slash != std::string::npos && slash > 0) make_dirs(path.substr(0, slash));
  Key k;
  randombytes_buf(k.bytes.data(), k.bytes.size());
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC, 0600);
  if (fd < 0) fail(path, std::string("cannot create: ") + std::strerror(errno));
  const std::string hex = to_hex(k) + "\n";
  const bool ok = ::fchmod(fd, 0600) == 0 && ::write(fd, hex.data(), hex.size()) == static_cast<ssize_t>(hex.size()) &&
                  ::fsync(fd) == 0;
  ::close(fd);
  if (!ok) {
    ::unlink(path.c_str());
    fail(path, "cannot write");
  }
  return k;
}

Key load_or_create_key(const std::string& path, bool* created) {
  struct stat st {};
  if (::lstat(path.c_str(), &st) != 0 && errno == ENOENT) {
    if (created) *created = true;
    return create_key(path);
  }
  if (created) *created = false;
  return load_key(path);
}

std::string to_hex(const Key& k) {
  static const char* d = "0123456789abcdef";
  std::string s(2 * kKeyBytes, '0');
  for (std::size_t i = 0; i < kKeyBytes; ++i) {
    s[2 * i] = d[k.bytes[i] >> 4];
    s[2 * i + 1] = d[k.bytes[i] & 15];
  }
  return s;
}

void sign(const Key& key, std::string_view prefix, const std::uint8_t* data, std::size_t n,
          std::uint8_t out[kMacBytes]) noexcept {
  crypto_auth_hmacsha256_state st;
  crypto_auth_hmacsha256_init(&st, key.bytes.data(), key.bytes.size());
  const std::uint8_t zero = 0;
  crypto_auth_hmacsha256_update(&st, reinterpret_cast<const unsigned char*>(prefix.data()), prefix.size());
  crypto_auth_hmacsha256_update(&st, &zero, 1);
  crypto_auth_hmacsha256_update(&st, data, n);
  crypto_auth_hmacsha256_final(&st, out);
}

bool verify(const Key& key, std::string_view prefix, const std::uint8_t* data, std::size_t n,
            const std::uint8_t mac[kMacBytes]) noexcept {
  std::uint8_t want[kMacBytes];
  sign(key, prefix, data, n, want);
  return sodium_memcmp(want, mac, kMacBytes) == 0;
}

Key random_key() {
  init();
  Key k;
  randombytes_buf(k.bytes.data(), k.bytes.size());
  return k;
}

std::int64_t random_id() {
  init();
  std::uint64_t v = 0;
  while (v == 0) {
    randombytes_buf(&v, sizeof v);
    v &= 0x7FFFFFFFFFFFFFFFULL;
  }
  return static_cast<std::int64_t>(v);
}

}  // namespace densort::auth
