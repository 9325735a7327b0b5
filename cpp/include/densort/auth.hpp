// densort/auth.hpp — the shared key and the message authentication code that
// every densort link uses (docs/engine.md, "Authentication and authority").
//
// Key: 32 random bytes, stored as 64 hex digits in a file that only its owner
// may read (mode 0600, like an ssh private key or Jupyter's token). Without a
// key file the engine creates one at default_key_path(); local clients find it
// there. Whoever can read the file can command the arm; nobody else can.
//
// MAC: HMAC-SHA-256 (RFC 2104, FIPS 180-4) from libsodium
// (crypto_auth_hmacsha256), over a domain prefix (the LCM channel name, or the
// link's name), one zero byte, and the message bytes:
//   mac = HMAC-SHA-256(key, prefix || 0x00 || bytes)
// The prefix binds a message to its channel, so a valid message cannot be
// replayed on another channel. Python computes the same value with the
// standard library (hmac.new(key, prefix + b"\0" + bytes, "sha256")).
// Verification compares in constant time.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

namespace densort::auth {

inline constexpr std::size_t kKeyBytes = 32;
inline constexpr std::size_t kMacBytes = 32;

struct Key {
  std::array<std::uint8_t, kKeyBytes> bytes{};
};

/// $DENSORT_KEY_FILE if set, else $XDG_CONFIG_HOME/densort/key, else
/// $HOME/.config/densort/key.
std::string default_key_path();

/// Read a key file: 64 hex digits, optionally followed by a newline. Refused
/// (std::runtime_error naming the path and the fix) if it is not a regular
/// file, is readable or writable by group or others, belongs to another user
/// (root may use any), or is malformed.
Key load_key(const std::string& path);

/// Create a new random key file (libsodium randombytes), mode 0600, its
/// folder 0700 if it has to be made. Refuses to overwrite an existing file.
Key create_key(const std::string& path);

/// load_key(path), or create_key(path) if the file does not exist; `created`
/// tells which.
Key load_or_create_key(const std::string& path, bool* created = nullptr);

/// Hex form of a key (for `densort key show`).
std::string to_hex(const Key& k);

/// mac = HMAC-SHA-256(key, prefix || 0x00 || data). RT-safe (no allocation).
void sign(const Key& key, std::string_view prefix, const std::uint8_t* data, std::size_t n,
          std::uint8_t out[kMacBytes]) noexcept;

/// True iff `mac` is the MAC of (prefix, data) under key; constant time. RT-safe.
bool verify(const Key& key, std::string_view prefix, const std::uint8_t* data, std::size_t n,
            const std::uint8_t mac[kMacBytes]) noexcept;

/// A random 63-bit id > 0 (instance and client ids). Not RT.
std::int64_t random_id();
/// A fresh random key (libsodium randombytes). Not RT.
Key random_key();

}  // namespace densort::auth
