// The lock-free hand-offs between the I/O and RT threads under real
// concurrency, built with ThreadSanitizer (target densort_tsan_tests, ctest
// Tsan.*): TSan reports any data race, and halt_on_error makes it a failure.
//
// - SpscQueue: one producer, one consumer, every value arrives once and in
//   order, none is invented, a full queue refuses.
// - TripleBuffer: the reader never sees a torn value (all fields of one
//   write) and never goes back in time.
// - Engine: the I/O thread's submit_* / request_* / pop_* against the RT
//   thread's step(), as densort-engine runs them (docs/engine.md, "Threads").
#include <gtest/gtest.h>

#include <atomic>
#include <cstdint>
#include <string>
#include <thread>

#include "densort/engine.hpp"
#include "densort/mailbox.hpp"

using namespace densort;

namespace {

struct Wide {  // bigger than a word: a torn read would mix two writes
  std::int64_t v[16];
};

}  // namespace

TEST(Tsan, SpscQueueDeliversEveryValueOnceInOrder) {
  constexpr std::int64_t kN = 20000;
  SpscQueue<Wide, 64> q;
  std::atomic<std::int64_t> refused{0};
  std::thread producer([&] {
    for (std::int64_t k = 0; k < kN;) {
      Wide w;
      for (auto& x : w.v) x = k;
      if (q.push(w)) {
        ++k;
      } else {
        refused.fetch_add(1, std::memory_order_relaxed);  // full: the caller's to report
        std::this_thread::yield();                        // 2 cores, shared: let the consumer run
      }
    }
  });
  std::int64_t next = 0, torn = 0;
  Wide w;
  while (next < kN) {
    if (!q.pop(w)) {
      std::this_thread::yield();
      continue;
    }
    for (auto x : w.v) torn += x != w.v[0];
    ASSERT_EQ(w.v[0], next);  // in order, none lost, none invented
    ++next;
  }
  producer.join();
  EXPECT_EQ(torn, 0);
  EXPECT_FALSE(q.pop(w));
  EXPECT_GT(refused.load(), 0);  // the queue did fill: the full path ran too
}

TEST(Tsan, TripleBufferNeverTearsAndNeverGoesBack) {
  constexpr std::int64_t kN = 50000;
  TripleBuffer<Wide> b;
  std::atomic<bool> done{false};
  std::thread writer([&] {
    for (std::int64_t k = 1; k <= kN; ++k) {
      Wide w;
      for (auto& x : w.v) x = k;
      b.write(w);
    }
    done.store(true);
  });
  std::int64_t last = 0, reads = 0, torn = 0, back = 0;
  Wide w;
  for (;;) {
    const bool finished = done.load();
    if (b.read(w)) {
      ++reads;
      for (auto x : w.v) torn += x != w.v[0];
      back += w.v[0] <= last;
      last = w.v[0];
    } else if (finished) {
      break;
    } else {
      std::this_thread::yield();
    }
  }
  writer.join();
  EXPECT_EQ(torn, 0);
  EXPECT_EQ(back, 0);
  EXPECT_EQ(last, kN);  // the newest value is never lost
  EXPECT_GT(reads, 0);
}

TEST(Tsan, EngineIoThreadAgainstRtThread) {
  EngineConfig cfg = load_engine_config(std::string(DENSORT_DATA_DIR) + "/engine/thesis.yaml");
  Engine eng(cfg);
  const int n = eng.dof();
  constexpr int kCycles = 3000;
  std::atomic<bool> rt_done{false};
  std::thread rt([&] {  // the RT thread: one cycle after another, as Loop runs them
    for (int k = 0; k < kCycles; ++k) eng.step(k * 1e-3, k * 1000);
    rt_done.store(true);
  });
  // The I/O thread: requests of every kind, statuses and replies drained.
  std::int64_t statuses = 0, last_cycle = -1, out_of_order = 0, replies = 0;
  StatusSample s;
  ReplyEvent r;
  std::uint64_t estop_gen = 0;
  for (int i = 0; !rt_done.load(); ++i) {
    const Requester who(42, i);  // a client: its requests are answered (ReplyEvent)
    const double a = 0.2 + 0.1 * (i % 5);
    double q[6] = {a, 0.2, 1.8, 0.2, 0.2, 0.2};
    switch (i % 6) {
      case 0: (void)eng.submit_setpoint(who, q, n, 0.5); break;
      case 1: (void)eng.submit_gains(who, cfg.pid, cfg.vs, false); break;
      case 2: (void)eng.submit_command(who, 1, 1 + i % 3); break;  // switch law
      case 3: (void)eng.submit_command(who, 2, 0); break;          // HOLD
      case 4: (void)eng.submit_command(who, 3, 0); break;          // RESUME
      case 5: eng.set_lease(7, 0); break;
    }
    if (i == 500) estop_gen = eng.request_estop();
    if (i == 600) (void)eng.request_hold();
    while (eng.pop_status(s)) {
      ++statuses;
      out_of_order += s.cycle <= last_cycle;
      last_cycle = s.cycle;
    }
    while (eng.pop_reply(r)) ++replies;
    (void)eng.state();
    (void)eng.cycles();
    std::this_thread::yield();
  }
  rt.join();
  while (eng.pop_status(s)) {
    ++statuses;
    out_of_order += s.cycle <= last_cycle;
    last_cycle = s.cycle;
  }
  EXPECT_EQ(out_of_order, 0);
  EXPECT_EQ(statuses + eng.status_dropped(), kCycles);  // every cycle's status: popped or counted as dropped
  EXPECT_GT(replies, 0);
  if (estop_gen) EXPECT_GE(eng.estops_applied(), estop_gen);
}
