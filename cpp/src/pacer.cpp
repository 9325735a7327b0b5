#include "densort/pacer.hpp"

#include <algorithm>
#include <cmath>

#include "densort/engine.hpp"
#include "densort/error.hpp"

namespace densort {

namespace {

double mono_us(const timespec& t) noexcept { return t.tv_sec * 1e6 + t.tv_nsec * 1e-3; }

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

Wake WallPacer::wait(std::int64_t) noexcept {
  deadlines_.advance();
  deadlines_.sleep();
  Wake w;
  w.late_us = deadlines_.settle(w.missed);
  return w;
}

std::int64_t WallPacer::utime(std::int64_t) const noexcept { return realtime_us(); }

DrivePacer::DrivePacer(Engine& engine) noexcept : engine_(engine), dt_(engine.dt()), wall_(engine.dt()) {}

void DrivePacer::start() noexcept {
  clock_gettime(CLOCK_MONOTONIC, &last_);
  wall_.start();
}

Wake DrivePacer::wait(std::int64_t k) noexcept {
  if (!engine_.drive_clocked()) return wall_.wait(k);  // the peer is gone: keep the period
  // The RC7M side is the clock: step when its state frame arrives, or 2
  // periods after the previous step (a miss: the drive reports it).
  timespec deadline = last_;
  add_ns(deadline, 2 * std::lround(dt_ * 1e9));
  timespec now;
  for (;;) {
    clock_gettime(CLOCK_MONOTONIC, &now);
    const long left = static_cast<long>((mono_us(deadline) - mono_us(now)) * 1e3);
    if (left <= 0 || engine_.wait_drive(left)) break;
  }
  clock_gettime(CLOCK_MONOTONIC, &now);
  Wake w;
  w.late_us = std::max(0.0, mono_us(now) - mono_us(last_) - dt_ * 1e6);  // lateness against one period
  last_ = now;
  wall_.start();  // should the drive stop being the clock, the wall clock goes on from here
  return w;
}

std::int64_t DrivePacer::utime(std::int64_t) const noexcept { return realtime_us(); }

void VirtualPacer::start() noexcept { clock_gettime(CLOCK_MONOTONIC, &next_); }

Wake VirtualPacer::wait(std::int64_t) noexcept {
  // never outrun the status consumer (no status may be dropped)
  while (engine_ && engine_->status_backlog() > 4096 && !(stop_ && stop_->load(std::memory_order_relaxed))) {
    const timespec pause{0, 50000};
    nanosleep(&pause, nullptr);
  }
  if (max_rate_hz_ > 0) {  // at most max_rate cycles per wall second
    add_ns(next_, std::lround(1e9 / max_rate_hz_));
    clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &next_, nullptr);
  }
  return {};
}

std::int64_t VirtualPacer::utime(std::int64_t k) const noexcept {
  return static_cast<std::int64_t>(std::llround(k * dt_ * 1e6));
}

std::unique_ptr<Pacer> make_pacer(ClockKind clock, Engine& engine, double max_rate_hz, const std::atomic<bool>* stop) {
  if (engine.drive_clocked()) {
    if (clock == ClockKind::kVirtual)
      throw ConfigError("a virtual clock needs the in-process drive (sim); this drive is paced by the robot");
    return std::make_unique<DrivePacer>(engine);
  }
  if (clock == ClockKind::kVirtual) return std::make_unique<VirtualPacer>(engine.dt(), max_rate_hz, &engine, stop);
  return std::make_unique<WallPacer>(engine.dt());
}

Wake run_paced_cycle(Engine& engine, Pacer& pacer, std::int64_t k) noexcept {
  const Wake w = pacer.wait(k);
  timespec c0, c1;
  clock_gettime(CLOCK_MONOTONIC, &c0);
  engine.step(k * engine.dt(), pacer.utime(k));
  clock_gettime(CLOCK_MONOTONIC, &c1);
  engine.set_timing(w.late_us, mono_us(c1) - mono_us(c0));
  return w;
}

}  // namespace densort
