// densort-rc7m-emu's main: the options, the emulator and its clock
// (densort/clock.hpp, the engine's own), signals, the stats at exit.
// See emulator.hpp for the parts and one tick, docs/rc7m.md for its use.
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <fstream>
#include <memory>

#include "densort/clock.hpp"
#include "emulator.hpp"

using namespace densort;
using namespace densort::emu;

namespace {

std::atomic<bool> g_stop{false}, g_estop{false};
void on_stop(int) { g_stop.store(true); }
void on_estop(int s) { g_estop.store(s == SIGUSR1); }

void write_stats(const Options& o, const nlohmann::ordered_json& s) {
  const std::string text = s.dump(1) + "\n";
  if (o.stats.empty()) {
    std::fputs(text.c_str(), stdout);
    std::fflush(stdout);
    return;
  }
  std::ofstream f(o.stats);
  if (!(f << text)) std::fprintf(stderr, "densort-rc7m-emu: cannot write %s\n", o.stats.c_str());
}

/// The 1 kHz ticks until a signal, --duration, --die-after, or a freeze for ever.
/// Returns the longest wall time between two ticks [ms].
double run(Emulator& emu, const Options& o) {
  Deadlines clock(emu.dt());
  const std::int64_t max_ticks = o.duration > 0 ? std::llround(o.duration / emu.dt()) : -1;
  const std::int64_t stall_every = o.host_stall_every > 0 && o.host_stall_ms > 0
                                       ? std::max<std::int64_t>(1, std::llround(o.host_stall_every / emu.dt()))
                                       : 0;
  double last_tick = monotonic_us(), max_gap_ms = 0.0;
  bool frozen_done = false;
  while (!g_stop.load() && (max_ticks < 0 || emu.tick() < max_ticks)) {
    const double t = emu.tick() * emu.dt();
    if (o.die_after >= 0 && t >= o.die_after) {
      std::fflush(stdout);
      _exit(3);  // abrupt: no goodbye on any link
    }
    if (o.freeze_after >= 0 && t >= o.freeze_after && !frozen_done) {
      frozen_done = true;
      if (o.freeze_for < 0) {
        while (!g_stop.load()) pause();
        break;
      }
      const timespec ts{static_cast<time_t>(o.freeze_for),
                        static_cast<long>((o.freeze_for - std::floor(o.freeze_for)) * 1e9)};
      nanosleep(&ts, nullptr);
      clock.reset();
    }
    clock.advance();
    // Until the next tick, answer b-CAP requests as they come (the controller's
    // network side replies at once; the servo tick consumes targets on its own clock).
    for (long left; (left = clock.left_ns()) > 0;)
      if (!emu.serve_between_ticks(left)) {
        clock.sleep();
        break;
      }
    std::int64_t missed = 0;
    clock.settle(missed);  // re-anchored after a stall
    const double now = monotonic_us();
    max_gap_ms = std::max(max_gap_ms, (now - last_tick) * 1e-3);
    last_tick = now;
    emu.step(g_estop.load(), missed > 0);
    if (stall_every > 0 && emu.tick() % stall_every == 0) {  // --host-stall-every: a held host, not a freeze
      const long ns = std::lround(o.host_stall_ms * 1e6);
      const timespec ts{static_cast<time_t>(ns / 1000000000L), ns % 1000000000L};
      nanosleep(&ts, nullptr);
    }
  }
  return max_gap_ms;
}

}  // namespace

int main(int argc, char** argv) {
  Options o;
  if (const int rc = parse_options(argc, argv, o); rc >= 0) return rc;
  EngineConfig cfg;
  try {
    cfg = load_engine_config(o.config);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "densort-rc7m-emu: config refused: %s\n", e.what());
    return 2;
  }
  std::unique_ptr<Emulator> emu;
  try {
    emu = std::make_unique<Emulator>(o, cfg);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "densort-rc7m-emu: %s\n", e.what());
    return 4;
  }
  std::signal(SIGINT, on_stop);
  std::signal(SIGTERM, on_stop);
  std::signal(SIGUSR1, on_estop);
  std::signal(SIGUSR2, on_estop);
  std::signal(SIGPIPE, SIG_IGN);
  if (o.realtime) {
    const std::string refused = enter_realtime(80);
    if (!refused.empty() && !o.quiet)
      std::fprintf(stderr, "densort-rc7m-emu: warning: --realtime not permitted here (%s)\n", refused.c_str());
  }
  std::printf("ready stream=%d bcap=%d\n", emu->stream_port(), emu->bcap_port());
  std::fflush(stdout);
  if (!o.quiet)
    std::fprintf(stderr, "densort-rc7m-emu: serving (stream %s, b-CAP %s, watchdog %.1f ms, scenario %s)\n",
                 o.stream.c_str(), o.bcap.c_str(), emu->watchdog_ms(), cfg.scenario.name.c_str());
  const double start = monotonic_us();
  const double max_gap_ms = run(*emu, o);
  write_stats(o, emu->stats((monotonic_us() - start) * 1e-6, max_gap_ms));
  return 0;
}
