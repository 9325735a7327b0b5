#include "densort/clock.hpp"

#include <pthread.h>
#include <sched.h>
#include <sys/mman.h>

#include <cmath>

namespace densort {

namespace {

double us_of(const timespec& t) noexcept { return t.tv_sec * 1e6 + t.tv_nsec * 1e-3; }

}  // namespace

double monotonic_us() noexcept {
  timespec now;
  clock_gettime(CLOCK_MONOTONIC, &now);
  return us_of(now);
}

Deadlines::Deadlines(double period_s) noexcept : period_ns_(std::lround(period_s * 1e9)) { reset(); }

void Deadlines::reset() noexcept { clock_gettime(CLOCK_MONOTONIC, &next_); }

void Deadlines::advance() noexcept {
  next_.tv_nsec += period_ns_;
  while (next_.tv_nsec >= 1000000000L) {
    next_.tv_nsec -= 1000000000L;
    ++next_.tv_sec;
  }
}

void Deadlines::sleep() const noexcept { clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &next_, nullptr); }

long Deadlines::left_ns() const noexcept {
  timespec now;
  clock_gettime(CLOCK_MONOTONIC, &now);
  return (next_.tv_sec - now.tv_sec) * 1000000000L + (next_.tv_nsec - now.tv_nsec);
}

double Deadlines::settle(std::int64_t& missed) noexcept {
  timespec now;
  clock_gettime(CLOCK_MONOTONIC, &now);
  const double late_us = us_of(now) - us_of(next_);
  const double period_us = period_ns_ * 1e-3;
  missed = 0;
  if (late_us > period_us) {
    missed = static_cast<std::int64_t>(late_us / period_us);
    next_ = now;
  }
  return late_us;
}

bool lock_memory() noexcept { return mlockall(MCL_CURRENT | MCL_FUTURE) == 0; }

bool enter_fifo(int priority) noexcept {
  sched_param sp{};
  sp.sched_priority = priority;
  return pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp) == 0;
}

std::string realtime_refusal_text(bool locked, bool fifo) {
  if (fifo && locked) return "";
  return std::string(fifo ? "" : "SCHED_FIFO refused") + (!fifo && !locked ? ", " : "") +
         (locked ? "" : "mlockall refused");
}

std::string enter_realtime(int priority) {
  const bool locked = lock_memory();
  const bool fifo = enter_fifo(priority);
  return realtime_refusal_text(locked, fifo);
}

}  // namespace densort
