// Bounded fuzzing of the drives' decoders (b-CAP packets, stream frames):
// mutated real packets and random bytes. Built twice: in the plain test
// binary, and under AddressSanitizer + UBSan (densort_sanitized_tests).
#include <gtest/gtest.h>

#include <chrono>
#include <cstdio>
#include <cstring>
#include <random>
#include <vector>

#include "densort/drives/bcap.hpp"
#include "densort/drives/stream_drive.hpp"
#include "densort/drives/stream_frame.hpp"
#include "drive_fixtures.hpp"

using namespace densort;
using namespace densort::test;

TEST(Fuzz, DecodersSurviveMutatedAndRandomInput) {
  std::mt19937_64 rng(20181213);
  std::vector<std::vector<std::uint8_t>> seeds = {hex(kServiceStartHex), hex(slv_change_mode_hex())};
  {
    std::uint8_t buf[512];
    bcap::Writer w(buf, sizeof buf);
    const double v[7] = {1, 2, 3, 4, 5, 6, 0};
    w.begin(9, 9, bcap::kRobotExecute);
    w.add_i4(3);
    w.add_bstr("slvMove");
    w.add_r4_array(v, 7);
    seeds.emplace_back(buf, buf + w.finish());
    // a VARIANT array of an I4 and a BSTR
    std::vector<std::uint8_t> va = {1, 0, 0, 0, 0, 9, 0, 0, 0, 0x11, 0, 0, 0, 1, 0};
    const std::vector<std::uint8_t> arg = {0x1C, 0, 0, 0, 0x0C, 0x20, 2, 0, 0, 0, 3, 0, 1, 0, 0,   0,
                                           7,    0, 0, 0, 8,    0,    1, 0, 0, 0, 2, 0, 0, 0, 'A', 0};
    va.insert(va.end(), arg.begin(), arg.end());
    va.push_back(4);
    const std::uint32_t L = static_cast<std::uint32_t>(va.size());
    std::memcpy(&va[1], &L, 4);
    seeds.push_back(va);
  }
  stream::StateFrame sf;
  std::uint8_t sb[stream::kStateSize];
  stream::encode(sf, test_key(), sb);
  seeds.emplace_back(sb, sb + sizeof sb);
  stream::CommandFrame cf;
  std::uint8_t cb[stream::kCommandSize];
  stream::encode(cf, test_key(), cb);
  seeds.emplace_back(cb, cb + sizeof cb);
  bcap::Packet p;
  long decoded = 0, runs = 0;
  const auto t_end = std::chrono::steady_clock::now() + std::chrono::seconds(2);
  std::vector<std::uint8_t> b;
  while (std::chrono::steady_clock::now() < t_end) {
    for (int rep = 0; rep < 1000; ++rep, ++runs) {
      if (rng() % 8 == 0) {
        b.resize(rng() % 600);
        for (auto& x : b) x = static_cast<std::uint8_t>(rng());
        if (!b.empty() && rng() % 2) b[0] = 1;
      } else {
        b = seeds[rng() % seeds.size()];
        const int edits = 1 + static_cast<int>(rng() % 4);
        for (int e = 0; e < edits && !b.empty(); ++e) {
          switch (rng() % 4) {
            case 0: b[rng() % b.size()] = static_cast<std::uint8_t>(rng()); break;
            case 1: b.resize(rng() % (b.size() + 1)); break;
            case 2:
              b.insert(b.begin() + static_cast<long>(rng() % (b.size() + 1)), static_cast<std::uint8_t>(rng()));
              break;
            case 3: {  // keep the length field consistent, so the decoder gets past the header
              const std::uint32_t L = static_cast<std::uint32_t>(b.size());
              if (b.size() >= 5) std::memcpy(&b[1], &L, 4);
              break;
            }
          }
        }
      }
      const std::uint8_t* d = b.empty() ? nullptr : b.data();
      static const std::uint8_t kEmpty = 0;
      if (!d) d = &kEmpty;
      if (bcap::decode(d, b.size(), p) == bcap::Error::kNone) {
        ++decoded;
        for (int k = 0; k < p.argc; ++k) {
          double v[8];
          int m;
          char s[64];
          std::int32_t i;
          (void)bcap::get_reals(p.args[k], v, 8, m);
          (void)bcap::get_string(p.args[k], s, sizeof s);
          (void)bcap::get_int(p.args[k], i);
          (void)bcap::string_equals(p.args[k], "slvMove");
        }
      }
      (void)bcap::peek_length(d, b.size());
      (void)stream::decode(d, b.size(), test_key(), sf);
      (void)stream::decode(d, b.size(), test_key(), cf);
      (void)StreamDrive::frame_length(d, b.size());
    }
  }
  EXPECT_GT(runs, 10000);
  EXPECT_GT(decoded, 0);  // the fuzzer reaches the argument decoding, not only the header checks
  std::printf("fuzz: %ld inputs in 2 s, %ld decoded as valid b-CAP\n", runs, decoded);
}
