#include "emulator.hpp"

namespace densort::emu {

Emulator::Emulator(const Options& o, const EngineConfig& cfg)
    : o_(o), arm_(cfg), current_(VectorJ::Zero(cfg.scenario.plant.n)) {
  if (o.stream != "off") stream_.emplace(o, arm_, estop_, tick_);
  if (o.bcap != "off") bcap_.emplace(o, arm_, estop_, tick_);
}

bool Emulator::serve_between_ticks(long timeout_ns) noexcept {
  if (!bcap_) return false;
  if (bcap_->wait(timeout_ns)) {
    bcap_->receive();
    bcap_->send();
  }
  return true;
}

void Emulator::step(bool estop_input, bool stalled) noexcept {
  if (stalled && bcap_) bcap_->host_stalled();
  if (estop_input != estop_.input) event(o_, estop_input ? "estop_pressed" : "estop_released");
  estop_.input = estop_input;
  if (estop_.input && !estop_.latched) {
    estop_.latched = true;
    ++estop_.presses;
    if (bcap_) bcap_->estop();
  }
  // 1. receive
  if (stream_) stream_->receive();
  if (bcap_) {
    bcap_->receive();
    bcap_->run_pending();  // calls that run long: S_EXECUTING, their end
  }
  // 2. watchdogs, 3. the slave-mode buffer
  if (stream_) stream_->watchdog();
  if (bcap_) {
    bcap_->watchdog();
    bcap_->servo_tick();
  }
  // 4. plant
  bool on = true;
  if (bcap_ && bcap_->drives_arm()) {
    bcap_->command(current_);
  } else if (stream_ && stream_->motor_on()) {
    stream_->command(current_);
  } else {
    if (stream_) stream_->idle();
    current_.setZero();
    on = false;
  }
  arm_.apply(current_, on);
  if (bcap_) bcap_->record_current();  // the readback's mean over the slave cycle
  // 5. send
  if (stream_) stream_->send();
  if (bcap_) bcap_->send();
  ++tick_;
}

nlohmann::ordered_json Emulator::stats(double wall_s, double max_tick_gap_ms) const {
  nlohmann::ordered_json q = nlohmann::ordered_json::array();
  for (int i = 0; i < arm_.joints(); ++i) q.push_back(arm_.plant().q()(i) / kDeg);
  nlohmann::ordered_json s = {{"ticks", tick_},
                              {"wall_s", wall_s},
                              {"max_tick_gap_ms", max_tick_gap_ms},
                              {"watchdog_ms", watchdog_ms()},
                              {"motor_on", (arm_.state().status & kStatusMotorOn) != 0},
                              {"q_deg", q}};
  s["stream"] = stream_ ? stream_->stats() : nlohmann::ordered_json{{"off", true}, {"estops", estop_.presses}};
  s["bcap"] = bcap_ ? bcap_->stats() : nlohmann::ordered_json{{"off", true}};
  return s;
}

}  // namespace densort::emu
