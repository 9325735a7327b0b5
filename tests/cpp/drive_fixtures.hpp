// Shared fixtures of the drive tests: hex strings, the reference's worked
// b-CAP examples, and a test key in a private temporary file.
#pragma once

#include <stdlib.h>

#include <cctype>
#include <cstdio>
#include <stdexcept>
#include <string>
#include <vector>

#include "densort/auth.hpp"

namespace densort::test {

inline std::vector<std::uint8_t> hex(const std::string& s) {
  std::vector<std::uint8_t> out;
  std::string digits;
  for (char c : s)
    if (std::isxdigit(static_cast<unsigned char>(c))) digits += c;
  for (std::size_t i = 0; i + 1 < digits.size(); i += 2)
    out.push_back(static_cast<std::uint8_t>(std::stoi(digits.substr(i, 2), nullptr, 16)));
  return out;
}

inline std::string utf16_hex(const char* s) {
  std::string out;
  char b[8];
  for (const char* p = s; *p; ++p) {
    std::snprintf(b, sizeof b, "%02X00", static_cast<unsigned char>(*p));
    out += b;
  }
  return out;
}

/// A test key in a private temporary file (0600), created once per process.
inline const std::string& test_key_path() {
  static const std::string path = [] {
    char dir[] = "/tmp/densort-test-key-XXXXXX";
    if (!mkdtemp(dir)) throw std::runtime_error("mkdtemp");
    const std::string p = std::string(dir) + "/key";
    (void)auth::create_key(p);
    return p;
  }();
  return path;
}
inline const auth::Key& test_key() {
  static const auth::Key k = auth::load_key(test_key_path());
  return k;
}

// Worked b-CAP packets of Denso's b-CAP specification (docs/rc7m.md, "b-CAP slave mode").
inline const std::string kServiceStartHex = "01 10000000 0000 0000 01000000 0000 04";
inline std::string slv_change_mode_hex() {
  return "01 54000000 0800 0000 40000000 0300 0A000000 0300 01000000 03000000 "
         "24000000 0800 01000000 1A000000 " +
         utf16_hex("slvChangeMode") + " 0A000000 0300 01000000 01000000 04";
}

}  // namespace densort::test
