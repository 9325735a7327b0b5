// The emulator's misbehaviour injector: drops, duplicates, reorders, corrupts
// and delays frames on purpose, on one direction of one link. A fixed pool of
// frames: nothing is allocated per frame.
#pragma once

#include <netinet/in.h>

#include <cstddef>
#include <cstdint>
#include <random>

#include <nlohmann/json.hpp>

#include "densort/drives/bcap.hpp"
#include "options.hpp"

namespace densort::emu {

class Injector {
 public:
  struct Counts {
    std::uint64_t passed = 0, dropped = 0, duplicated = 0, reordered = 0, corrupted = 0, delayed = 0;
  };
  Injector(const Misbehaviour& m, unsigned long seed) : m_(m), rng_(seed) {}
  /// Take one frame received (or to be sent) at tick t; `addr`: its sender or
  /// destination (b-CAP over UDP); `tag`: the caller's (b-CAP: the transport). A
  /// full pool drops the frame.
  void push(std::int64_t t, const std::uint8_t* p, std::size_t n, const sockaddr_in* addr = nullptr,
            int tag = 0) noexcept;
  /// The next frame due at tick t (oldest first) into `out`; its length, or 0.
  std::size_t pop(std::int64_t t, std::uint8_t* out, sockaddr_in* addr = nullptr, int* tag = nullptr) noexcept;
  const Counts& counts() const noexcept { return c_; }
  /// {dropped, duplicated, reordered, corrupted, delayed}
  nlohmann::ordered_json stats() const;

 private:
  static constexpr std::size_t kFrame = bcap::kMaxPacket;
  struct Slot {
    std::uint8_t data[kFrame];
    std::size_t n = 0;
    sockaddr_in addr{};
    int tag = 0;
    std::int64_t release = 0;
    std::uint64_t order = 0;
  };
  Slot* free_slot() noexcept;
  double u() noexcept { return std::uniform_real_distribution<double>(0.0, 1.0)(rng_); }
  Misbehaviour m_;
  std::mt19937_64 rng_;
  Slot pool_[64];
  std::uint64_t order_ = 0;
  Counts c_;
};

}  // namespace densort::emu
