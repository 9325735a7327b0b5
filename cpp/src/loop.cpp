#include "densort/loop.hpp"

#include "densort/clock.hpp"
#include "densort/error.hpp"

namespace densort {

Loop::Loop(Engine& engine, LoopOptions opt)
    : engine_(engine), opt_(opt), pacer_(make_pacer(opt.clock, engine, opt.max_rate_hz, &stop_flag_)) {
  if (engine_.drive_clocked()) opt_.clock = ClockKind::kDrive;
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
  if (thread_.joinable()) throw StateError("Loop::start: already running");
  if (!engine_.drive_active())
    throw StateError("Loop::start: the engine's drive is not active (Engine::activate_drive)");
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
  pacer_->start();
  std::int64_t stop_at = -1;
  for (std::int64_t k = 0;; ++k) {
    if (opt_.max_cycles >= 0 && k >= opt_.max_cycles) break;
    if (stop_flag_.load(std::memory_order_relaxed) && stop_at < 0) {
      engine_.request_stop();
      stop_at = k + opt_.stop_cycles;
    }
    if (stop_at >= 0 && k >= stop_at) break;
    missed_.fetch_add(run_paced_cycle(engine_, *pacer_, k).missed, std::memory_order_relaxed);
  }
  done_.store(true);
}

}  // namespace densort
