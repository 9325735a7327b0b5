// Benchmark (not a test): the cost of authentication on the engine's I/O
// thread (docs/engine.md). HMAC-SHA-256 (libsodium) verification of inbound
// messages of each type's size, signing one status_t per cycle, and the whole
// Gate::handle of a valid setpoint (size, MAC, instance, freshness, replay,
// lease, validation, hand-off). Median of 21 runs of 20000 calls, ns per call.
// Usage: densort_bench_auth DATA_DIR
#include <time.h>

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <memory>
#include <vector>

#include "densort/auth.hpp"
#include "densort/command_t.hpp"
#include "densort/setpoint_t.hpp"
#include "densort/status_t.hpp"
#include "io/gate.hpp"
#include "io/outbox.hpp"

using namespace densort;

namespace {
double now_ns() {
  timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return t.tv_sec * 1e9 + t.tv_nsec;
}
template <class F>
double median_ns(F&& f, int calls = 20000, int runs = 21) {
  std::vector<double> r;
  for (int k = 0; k < runs; ++k) {
    const double t0 = now_ns();
    for (int i = 0; i < calls; ++i) f(i);
    r.push_back((now_ns() - t0) / calls);
  }
  std::nth_element(r.begin(), r.begin() + runs / 2, r.end());
  return r[runs / 2];
}
std::int64_t mono_ms() {
  timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return static_cast<std::int64_t>(t.tv_sec) * 1000 + t.tv_nsec / 1000000;
}
}  // namespace

int main(int argc, char** argv) {
  const std::string data = argc > 1 ? argv[1] : "python/densort/data";
  auth::Key key;
  key.bytes.fill(3);
  volatile bool sink = false;
  std::printf("authentication cost on the I/O thread, median ns per call (21 runs x 20000)\n");
  for (std::size_t n : {96ul, 176ul, 328ul, 1128ul}) {
    std::vector<std::uint8_t> b(n, 7);
    std::uint8_t mac[32];
    auth::sign(key, "DENSORT_SETPOINT", b.data(), n - 32, mac);
    const double ns = median_ns([&](int) { sink = auth::verify(key, "DENSORT_SETPOINT", b.data(), n - 32, mac); });
    std::printf("  verify a %4zu-byte message: %7.0f ns\n", n, ns);
  }
  auto engine = std::make_unique<Engine>(load_engine_config(data + "/engine/thesis.yaml"));
  io::Outbox out(true, key, 42), plain(false, key, 42);
  StatusSample s{};
  const double sign_ns = median_ns([&](int) { sink = out.status(s, *engine, 0).size() > 0; });
  const double plain_ns = median_ns([&](int) { sink = plain.status(s, *engine, 0).size() > 0; });
  densort::status_t probe;
  std::printf(
      "  status_t (%d bytes): encode + sign %0.0f ns, encode only %0.0f ns: signing at 1 kHz costs %.2f %% of one "
      "core\n",
      probe.getEncodedSize(), sign_ns, plain_ns, (sign_ns - plain_ns) * 1000 / 1e9 * 100);
  // the whole receive path of a valid setpoint from the lease holder
  io::GateConfig gc;
  gc.key = key;
  gc.instance = 42;
  io::Gate gate(*engine, gc, nullptr);
  densort::setpoint_t sp{};
  const double q[6] = {0, 0, 1.6, 0, 0, 0};
  std::memcpy(sp.q, q, sizeof q);
  sp.duration = 1;
  sp.client_id = 9;
  sp.instance = 42;
  std::vector<std::uint8_t> buf(static_cast<std::size_t>(sp.getEncodedSize()));
  std::int64_t seq = 0;
  // acquire
  {
    densort::command_t c{};
    c.command = 6;
    c.client_id = 9;
    c.seq = ++seq;
    c.instance = 42;
    c.engine_time_ms = mono_ms();
    std::vector<std::uint8_t> cb(static_cast<std::size_t>(c.getEncodedSize()));
    c.encode(cb.data(), 0, static_cast<int>(cb.size()));
    auth::sign(key, io::kCommandChannel, cb.data(), cb.size() - 32, cb.data() + cb.size() - 32);
    gate.handle(io::kCommandChannel, cb.data(), cb.size(), mono_ms());
  }
  StatusSample drain;
  ReplyEvent rdrain;
  const double gate_ns = median_ns(
      [&](int i) {
        sp.seq = ++seq;
        sp.engine_time_ms = mono_ms();
        sp.encode(buf.data(), 0, static_cast<int>(buf.size()));
        auth::sign(key, io::kSetpointChannel, buf.data(), buf.size() - 32, buf.data() + buf.size() - 32);
        gate.handle(io::kSetpointChannel, buf.data(), buf.size(), mono_ms());
        if (i % 32 == 0) {
          engine->step(0, 0);
          while (engine->pop_status(drain)) {
          }
          while (engine->pop_reply(rdrain)) {
          }
        }
      },
      2000, 21);
  const double forge_ns = median_ns([&](int) {
    buf[20] ^= 1;
    gate.handle(io::kSetpointChannel, buf.data(), buf.size(), mono_ms());
  });
  std::printf(
      "  Gate::handle, a valid setpoint from the holder (incl. its signing here and a loop step per 32): %0.0f ns\n",
      gate_ns);
  std::printf("  Gate::handle, a forged setpoint (refused at the MAC): %0.0f ns -> %0.0f forgeries/s per core\n",
              forge_ns, 1e9 / forge_ns);
  return sink ? 0 : 0;
}
