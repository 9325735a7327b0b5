// The engine's receive path (cpp/src/io/gate.hpp): the order of its checks,
// each refusal with its reason, and a bounded fuzzer of mutated real client
// messages and random bytes on every channel. Built twice: in the plain test
// binary, and under AddressSanitizer + UBSan (densort_sanitized_tests), where
// any out-of-bounds read, overflow or use of an uninitialised value fails.
#include <gtest/gtest.h>

#include <time.h>

#include <chrono>
#include <cstdio>
#include <cstring>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "densort/command_t.hpp"
#include "densort/gains_t.hpp"
#include "densort/network_t.hpp"
#include "densort/setpoint_t.hpp"
#include "io/gate.hpp"

using namespace densort;

namespace {

std::int64_t now_ms() {
  timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return static_cast<std::int64_t>(t.tv_sec) * 1000 + t.tv_nsec / 1000000;
}

auth::Key key_of(std::uint8_t b) {
  auth::Key k;
  k.bytes.fill(b);
  return k;
}

struct Rig {
  std::unique_ptr<Engine> engine;
  std::unique_ptr<io::Gate> gate;
  auth::Key key = key_of(7);
  std::int64_t instance = 4242, client = 17, seq = 0;
  std::vector<std::string> loads;
  explicit Rig(bool authenticate = true) {
    engine = std::make_unique<Engine>(load_engine_config(std::string(DENSORT_DATA_DIR) + "/engine/thesis.yaml"));
    io::GateConfig gc;
    gc.authenticate = authenticate;
    gc.key = key;
    gc.instance = instance;
    gate = std::make_unique<io::Gate>(*engine, gc, [this](const Requester&, const std::string& p) {
      loads.push_back(p);
      return Reason::kNone;
    });
  }
  template <class Msg>
  std::vector<std::uint8_t> seal(Msg& m, const char* channel, std::int64_t client_id = 0, std::int64_t s = -1,
                                 std::int64_t inst = -1, std::int64_t echo = -1) {
    m.client_id = client_id ? client_id : client;
    m.seq = s >= 0 ? s : ++seq;
    m.instance = inst >= 0 ? inst : instance;
    m.engine_time_ms = echo >= 0 ? echo : now_ms();
    std::memset(m.mac, 0, sizeof m.mac);
    std::vector<std::uint8_t> b(static_cast<std::size_t>(m.getEncodedSize()));
    m.encode(b.data(), 0, static_cast<int>(b.size()));
    auth::sign(key, channel, b.data(), b.size() - 32, b.data() + b.size() - 32);
    return b;
  }
  io::Answer send(const char* channel, const std::vector<std::uint8_t>& b) {
    return gate->handle(channel, b.data(), b.size(), now_ms());
  }
  void step(int n = 1) {
    StatusSample s;
    ReplyEvent r;
    for (int i = 0; i < n; ++i) {
      engine->step(0, 0);
      while (engine->pop_status(s)) {
      }
      while (engine->pop_reply(r)) {
      }
    }
  }
};

densort::setpoint_t setpoint(double q2 = 1.6) {
  densort::setpoint_t m{};
  const double q[6] = {0, 0, q2, 0, 0, 0};
  std::memcpy(m.q, q, sizeof q);
  m.duration = 1.0;
  m.utime = 0;
  return m;
}
densort::command_t command(int c, int controller = 0) {
  densort::command_t m{};
  m.utime = 0;
  m.command = static_cast<std::int8_t>(c);
  m.controller = static_cast<std::int8_t>(controller);
  return m;
}

Reason result(const io::Answer& a) { return static_cast<Reason>(a.ev.result); }

}  // namespace

TEST(Gate, ChecksInOrderAndEachRefusalHasItsReason) {
  Rig r;
  auto sp = setpoint();
  // no lease yet: a valid setpoint is refused as not from the holder
  auto a = r.send(io::kSetpointChannel, r.seal(sp, io::kSetpointChannel));
  EXPECT_TRUE(a.send);
  EXPECT_EQ(result(a), Reason::kNotLeaseHolder);
  // acquire, then the same kind of setpoint goes through to the engine (the loop answers it)
  auto acq = command(6);
  a = r.send(io::kCommandChannel, r.seal(acq, io::kCommandChannel));
  EXPECT_TRUE(a.send);
  EXPECT_EQ(result(a), Reason::kNone);
  EXPECT_EQ(r.gate->lease_holder(), r.client);
  a = r.send(io::kSetpointChannel, r.seal(sp, io::kSetpointChannel));
  EXPECT_FALSE(a.send);  // accepted: answered by the loop
  r.step();
  // the same bytes again: replayed
  auto bytes = r.seal(sp, io::kSetpointChannel);
  EXPECT_FALSE(r.send(io::kSetpointChannel, bytes).send);
  EXPECT_EQ(result(r.send(io::kSetpointChannel, bytes)), Reason::kReplayed);
  // a flipped bit: unauthenticated (answered, marked unverified)
  bytes = r.seal(sp, io::kSetpointChannel);
  bytes[20] ^= 1;
  a = r.send(io::kSetpointChannel, bytes);
  EXPECT_EQ(result(a), Reason::kUnauthenticated);
  EXPECT_FALSE(a.authenticated);
  // another key
  auto other = r.seal(sp, io::kSetpointChannel);
  auth::sign(key_of(8), io::kSetpointChannel, other.data(), other.size() - 32, other.data() + other.size() - 32);
  EXPECT_EQ(result(r.send(io::kSetpointChannel, other)), Reason::kUnauthenticated);
  // valid bytes on another channel do not verify there
  EXPECT_EQ(r.send(io::kGainsChannel, r.seal(sp, io::kSetpointChannel)).send, false);
  // wrong instance, stale echo, echo from the future
  EXPECT_EQ(result(r.send(io::kSetpointChannel, r.seal(sp, io::kSetpointChannel, 0, -1, 99))), Reason::kWrongInstance);
  EXPECT_EQ(result(r.send(io::kSetpointChannel, r.seal(sp, io::kSetpointChannel, 0, -1, -1, now_ms() - 60000))),
            Reason::kReplayed);
  EXPECT_EQ(result(r.send(io::kSetpointChannel, r.seal(sp, io::kSetpointChannel, 0, -1, -1, now_ms() + 60000))),
            Reason::kReplayed);
  // size and fingerprint: no client can be named, so no answer; counted in status
  bytes = r.seal(sp, io::kSetpointChannel);
  const std::int64_t ref0 = r.engine->refusals();
  EXPECT_FALSE(r.gate->handle(io::kSetpointChannel, bytes.data(), bytes.size() - 1, now_ms()).send);
  EXPECT_EQ(r.engine->last_refusal(), Reason::kUndecodable);
  bytes.push_back(0);
  EXPECT_FALSE(r.send(io::kSetpointChannel, bytes).send);
  EXPECT_EQ(r.engine->last_refusal(), Reason::kWrongLength);
  std::vector<std::uint8_t> v1 = {0xaf, 0x93, 0x8a, 0x9f, 0x28, 0xd2, 0x9a, 0x15, 1, 2, 3};  // densort 0.1's setpoint_t
  EXPECT_FALSE(r.send(io::kSetpointChannel, v1).send);
  EXPECT_EQ(r.engine->last_refusal(), Reason::kOldVersion);
  EXPECT_EQ(r.engine->refusals(), ref0 + 3);
  // a second client: no lease for it, but it may stop the arm
  auto est = command(4);
  a = r.send(io::kStopChannel, r.seal(est, io::kStopChannel, 18, 1));
  EXPECT_FALSE(a.send);  // applied by the loop, answered by poll()
  r.step();
  std::vector<ReplyEvent> out;
  r.gate->poll(now_ms(), out);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].who.client_id, 18);
  EXPECT_EQ(out[0].result, 0);
  EXPECT_EQ(r.engine->state(), SupervisorState::kEstop);
  auto acq2 = command(6);
  EXPECT_EQ(result(r.send(io::kCommandChannel, r.seal(acq2, io::kCommandChannel, 18, 2))), Reason::kLeaseBusy);
  auto rst = command(5);
  EXPECT_EQ(result(r.send(io::kCommandChannel, r.seal(rst, io::kCommandChannel, 18, 3))), Reason::kNotLeaseHolder);
  // the stop channel carries stops only
  EXPECT_EQ(result(r.send(io::kStopChannel, r.seal(rst, io::kStopChannel))), Reason::kUnknownCommand);
  // network paths: absolute, NUL-terminated
  densort::network_t nw{};
  std::memset(nw.path, 'x', sizeof nw.path);
  EXPECT_EQ(result(r.send(io::kNetworkChannel, r.seal(nw, io::kNetworkChannel))), Reason::kBadNetwork);
  std::memset(nw.path, 0, sizeof nw.path);
  std::memcpy(nw.path, "relative.json", 13);
  EXPECT_EQ(result(r.send(io::kNetworkChannel, r.seal(nw, io::kNetworkChannel))), Reason::kBadNetwork);
  std::memcpy(nw.path, "/abs/net.json", 13);
  EXPECT_FALSE(r.send(io::kNetworkChannel, r.seal(nw, io::kNetworkChannel)).send);
  ASSERT_EQ(r.loads.size(), 1u);
  EXPECT_EQ(r.loads[0], "/abs/net.json");
  // release, then the lease is free for the other client
  auto rel = command(8);
  EXPECT_EQ(result(r.send(io::kCommandChannel, r.seal(rel, io::kCommandChannel))), Reason::kNone);
  EXPECT_EQ(result(r.send(io::kCommandChannel, r.seal(acq2, io::kCommandChannel, 18, 4))), Reason::kNone);
  EXPECT_EQ(r.gate->lease_holder(), 18);
}

TEST(Gate, TheClientTableIsBounded) {
  Rig r;
  io::GateConfig gc = r.gate->config();
  gc.max_clients = 8;
  io::Gate g(*r.engine, gc, nullptr);
  auto sp = setpoint();
  for (int c = 1; c <= 8; ++c) {
    auto b = r.seal(sp, io::kSetpointChannel, 1000 + c, 1);
    EXPECT_EQ(static_cast<Reason>(g.handle(io::kSetpointChannel, b.data(), b.size(), now_ms()).ev.result),
              Reason::kNotLeaseHolder);
  }
  auto b = r.seal(sp, io::kSetpointChannel, 2000, 1);
  EXPECT_EQ(static_cast<Reason>(g.handle(io::kSetpointChannel, b.data(), b.size(), now_ms()).ev.result),
            Reason::kTooManyClients);
}

TEST(Gate, FuzzedMessagesNeverCrashAndNeverPassWithoutTheKey) {
  // Seeds: every real client message (signed), and densort 0.1's network_t
  // with forged string lengths (the decoder that aborted the old engine).
  for (bool authenticate : {true, false}) {
    Rig r(authenticate);
    auto acq = command(6);
    ASSERT_EQ(result(r.send(io::kCommandChannel, r.seal(acq, io::kCommandChannel))), Reason::kNone);
    struct Seed {
      const char* channel;
      std::vector<std::uint8_t> bytes;
    };
    std::vector<Seed> seeds;
    auto sp = setpoint();
    seeds.push_back({io::kSetpointChannel, r.seal(sp, io::kSetpointChannel)});
    densort::gains_t g{};
    for (int i = 0; i < 6; ++i) {
      g.kp[i] = g.kv[i] = 80;
      g.ki[i] = 4;
      g.f_eps[i] = 1.73;
      g.f_e[i] = 2.05;
      g.f_ed[i] = 0.9;
      g.alpha[i] = 16;
      g.beta[i] = 2;
    }
    g.boundary_layer = 0.1;
    seeds.push_back({io::kGainsChannel, r.seal(g, io::kGainsChannel)});
    for (int c : {1, 2, 3, 4, 5, 6, 7, 8}) {
      auto cm = command(c, 3);
      seeds.push_back({io::kCommandChannel, r.seal(cm, io::kCommandChannel)});
    }
    auto st = command(2);
    seeds.push_back({io::kStopChannel, r.seal(st, io::kStopChannel)});
    densort::network_t nw{};
    std::memcpy(nw.path, "/tmp/none.json", 14);
    seeds.push_back({io::kNetworkChannel, r.seal(nw, io::kNetworkChannel)});
    for (std::int32_t len : {0, -1, static_cast<std::int32_t>(0x80000000u), 0x7fffffff, 1 << 20, 5}) {
      std::vector<std::uint8_t> v1 = {0x5c, 0x2d, 0xc8, 0x4a, 0x79, 0xc8, 0x9a, 0x65};  // densort 0.1's network_t
      v1.resize(8 + 16, 0);
      for (int k = 0; k < 4; ++k)
        v1.push_back(static_cast<std::uint8_t>(static_cast<std::uint32_t>(len) >> (24 - 8 * k)));
      v1.insert(v1.end(), {'/', 'x', 0});
      seeds.push_back({io::kNetworkChannel, v1});
    }
    const char* channels[] = {io::kSetpointChannel, io::kGainsChannel,   io::kCommandChannel,
                              io::kStopChannel,     io::kNetworkChannel, "DENSORT_OTHER"};
    std::mt19937_64 rng(20261215 + authenticate);
    const std::uint32_t interesting[] = {0, 1, 0xffffffffu, 0x80000000u, 0x7fffffffu, 0xffffu, 1024, 64};
    long runs = 0, accepted_mutants = 0;
    const auto t_end = std::chrono::steady_clock::now() + std::chrono::seconds(2);
    std::vector<std::uint8_t> b;
    while (std::chrono::steady_clock::now() < t_end) {
      for (int rep = 0; rep < 500; ++rep, ++runs) {
        const Seed& s = seeds[rng() % seeds.size()];
        const char* channel = rng() % 4 ? s.channel : channels[rng() % 6];
        if (rng() % 10 == 0) {
          b.resize(rng() % 2000);
          for (auto& x : b) x = static_cast<std::uint8_t>(rng());
          if (b.size() >= 8 && rng() % 2) std::memcpy(b.data(), s.bytes.data(), 8);  // a right fingerprint
        } else {
          b = s.bytes;
          const int edits = 1 + static_cast<int>(rng() % 4);
          for (int e = 0; e < edits; ++e) {
            switch (rng() % 5) {
              case 0:
                if (!b.empty()) b[rng() % b.size()] ^= static_cast<std::uint8_t>(1u << (rng() % 8));
                break;
              case 1: b.resize(rng() % (b.size() + 2)); break;
              case 2:
                b.insert(b.begin() + static_cast<long>(rng() % (b.size() + 1)), static_cast<std::uint8_t>(rng()));
                break;
              case 3:
                if (b.size() >= 4) {
                  const std::uint32_t v = interesting[rng() % 8];
                  const std::size_t at = rng() % (b.size() - 3);
                  for (int k = 0; k < 4; ++k) b[at + k] = static_cast<std::uint8_t>(v >> (24 - 8 * k));
                }
                break;
              case 4:
                if (!b.empty()) b[rng() % b.size()] = static_cast<std::uint8_t>(rng());
                break;
            }
          }
        }
        const bool mutant = b != s.bytes || channel != s.channel;
        const std::int64_t acc0 = r.gate->counters().accepted;
        (void)r.gate->handle(channel, b.empty() ? nullptr : b.data(), b.size(), now_ms());
        if (mutant && r.gate->counters().accepted > acc0) ++accepted_mutants;
        if (rep % 50 == 0) r.step();
      }
    }
    std::printf("gate fuzz (%s): %ld inputs in 2 s, %ld mutants accepted\n",
                authenticate ? "authenticated" : "insecure", runs, accepted_mutants);
    EXPECT_GT(runs, 5000);
    if (authenticate) EXPECT_EQ(accepted_mutants, 0);  // nothing but the key's own messages passes
  }
}
