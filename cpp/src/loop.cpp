#include "densort/loop.hpp"

#include "densort/clock.hpp"

#include <time.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace densort {

namespace {

double mono_us(const timespec& t) { return t.tv_sec * 1e6 + t.tv_nsec * 1e-3; }

void add_ns(timespec& t, long ns) noexcept {
  t.tv_nsec += ns;
  while (t.tv_nsec >= 1000000000L) {
    t.tv_nsec -= 1000000000L;
    ++t.tv_sec;
  }
}

std::int64_t realtime_us() noexcept {
  timespec ts;
  clock_gettime(CLOCK_REALTIME, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1000000 + ts.tv_nsec / 1000;
}

}  // namespace

Loop::Loop(Engine& engine, LoopOptions opt) : engine_(engine), opt_(opt) {
  if (engine_.drive_clocked()) {
    if (opt_.clock == ClockKind::kVirtual)
      throw std::invalid_argument("a virtual clock needs the in-process drive (sim); this drive is paced by the robot");
    opt_.clock = ClockKind::kDrive;
  }
  // Memory now, on the caller's thread: densort-engine builds the loop before it
  // activates the drive, so the milliseconds of populating every page fall
  // before the controller's watchdog runs, not between slave mode and the
  // first target. SCHED_FIFO is the RT thread's own, in run().
  if (opt_.realtime) locked_ = lock_memory();
}

Loop::~Loop() {
  if (thread_.joinable()) {
    stop();
    thread_.join();
  }
}

void Loop::start() {
  if (thread_.joinable()) throw std::logic_error("Loop::start: already running");
  if (!engine_.drive_active())
    throw std::logic_error("Loop::start: the engine's drive is not active (Engine::activate_drive)");
  thread_ = std::thread([this] { run(); });
}

void Loop::join() {
  if (thread_.joinable()) thread_.join();
}

void Loop::run() noexcept {
  if (opt_.realtime) {
    realtime_why_ = realtime_refusal_text(locked_, enter_fifo(80));
    realtime_ok_.store(realtime_why_.empty());
  }
  realtime_known_.store(true, std::memory_order_release);
  const double dt = engine_.dt();
  const long period_ns = std::lround(dt * 1e9);
  Deadlines wall(dt);  // the wall clock's deadlines (re-anchored after a stall: densort/clock.hpp)
  timespec next;
  clock_gettime(CLOCK_MONOTONIC, &next);
  std::int64_t stop_at = -1;
  for (std::int64_t k = 0;; ++k) {
    if (opt_.max_cycles >= 0 && k >= opt_.max_cycles) break;
    if (stop_flag_.load(std::memory_order_relaxed) && stop_at < 0) {
      engine_.request_stop();
      stop_at = k + opt_.stop_cycles;
    }
    if (stop_at >= 0 && k >= stop_at) break;
    double wake_us = 0;
    if (opt_.clock == ClockKind::kDrive && engine_.drive_clocked()) {
      // The RC7M side is the clock: step when its state frame arrives, or
      // 2 periods after the previous step (a miss: the drive reports it).
      timespec deadline = next;
      add_ns(deadline, 2 * period_ns);
      timespec now;
      for (;;) {
        clock_gettime(CLOCK_MONOTONIC, &now);
        const long left = static_cast<long>((mono_us(deadline) - mono_us(now)) * 1e3);
        if (left <= 0 || engine_.wait_drive(left)) break;
      }
      clock_gettime(CLOCK_MONOTONIC, &now);
      wake_us = std::max(0.0, mono_us(now) - mono_us(next) - dt * 1e6);  // lateness against one period
      next = now;
      wall.reset();  // should the drive stop being the clock, the wall clock goes on from here
    } else if (opt_.clock != ClockKind::kVirtual) {
      // the wall clock (and the drive clock once its peer is gone: keep the period)
      wall.advance();
      wall.sleep();
      std::int64_t missed = 0;
      wake_us = wall.settle(missed);
      missed_.fetch_add(missed, std::memory_order_relaxed);
    } else {
      // Virtual clock: never outrun the status consumer (no status may be
      // dropped), and at most max_rate cycles per wall second.
      while (engine_.status_backlog() > 4096 && !stop_flag_.load(std::memory_order_relaxed)) {
        const timespec pause{0, 50000};
        nanosleep(&pause, nullptr);
      }
      if (opt_.max_rate_hz > 0) {
        add_ns(next, std::lround(1e9 / opt_.max_rate_hz));
        clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &next, nullptr);
      }
    }
    timespec c0, c1;
    clock_gettime(CLOCK_MONOTONIC, &c0);
    const std::int64_t utime =
        opt_.clock == ClockKind::kVirtual ? static_cast<std::int64_t>(std::llround(k * dt * 1e6)) : realtime_us();
    engine_.step(k * dt, utime);
    clock_gettime(CLOCK_MONOTONIC, &c1);
    engine_.set_timing(wake_us, mono_us(c1) - mono_us(c0));
  }
  done_.store(true);
}

}  // namespace densort
