#include "injector.hpp"

#include <cstring>

namespace densort::emu {

void Injector::push(std::int64_t t, const std::uint8_t* p, std::size_t n, const sockaddr_in* addr, int tag) noexcept {
  if (n > kFrame || n == 0) return;
  if (u() < m_.drop) {
    ++c_.dropped;
    return;
  }
  int copies = 1;
  if (u() < m_.duplicate) {
    copies = 2;
    ++c_.duplicated;
  }
  std::int64_t release = t + m_.delay_ticks;
  if (m_.delay_ticks > 0) ++c_.delayed;
  if (u() < m_.reorder) {
    release += 2;  // the next frames overtake this one
    ++c_.reordered;
  }
  const bool flip = u() < m_.corrupt;
  if (flip) ++c_.corrupted;
  for (int k = 0; k < copies; ++k) {
    Slot* s = free_slot();
    if (!s) return;  // pool full: a drop
    std::memcpy(s->data, p, n);
    s->n = n;
    s->addr = addr ? *addr : sockaddr_in{};
    s->tag = tag;
    s->release = release;
    s->order = order_++;
    if (flip && k == 0)
      s->data[std::uniform_int_distribution<std::size_t>(0, n - 1)(rng_)] ^=
          static_cast<std::uint8_t>(1u << (rng_() % 8));
  }
}

std::size_t Injector::pop(std::int64_t t, std::uint8_t* out, sockaddr_in* addr, int* tag) noexcept {
  Slot* best = nullptr;
  for (Slot& s : pool_)
    if (s.n && s.release <= t &&
        (!best || s.release < best->release || (s.release == best->release && s.order < best->order)))
      best = &s;
  if (!best) return 0;
  const std::size_t n = best->n;
  std::memcpy(out, best->data, n);
  if (addr) *addr = best->addr;
  if (tag) *tag = best->tag;
  best->n = 0;
  ++c_.passed;
  return n;
}

Injector::Slot* Injector::free_slot() noexcept {
  for (Slot& s : pool_)
    if (!s.n) return &s;
  return nullptr;
}

nlohmann::ordered_json Injector::stats() const {
  return {{"dropped", c_.dropped},
          {"duplicated", c_.duplicated},
          {"reordered", c_.reordered},
          {"corrupted", c_.corrupted},
          {"delayed", c_.delayed}};
}

}  // namespace densort::emu
