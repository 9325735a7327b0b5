// The b-CAP server's counters, for --stats (docs/rc7m.md, "The emulator").
#include "bcap_server.hpp"

namespace densort::emu {

nlohmann::ordered_json BcapServer::stats() const {
  nlohmann::ordered_json calls = nlohmann::ordered_json::array();
  for (int k = 0; k < n_calls_; ++k) calls.push_back(calls_[k]);
  nlohmann::ordered_json trip = nlohmann::ordered_json::array();
  for (int i = 0; i < n_; ++i) trip.push_back(q_trip_deg_[i]);
  return {{"controller", o_.rc8 ? "rc8" : "rc7m"},
          {"transport", o_.bcap},
          {"requests", c_.requests},
          {"malformed", c_.malformed},
          {"moves", c_.moves},
          {"e_buf_full", c_.buf_full},
          {"s_buf_full", c_.s_buf_full},
          {"held_replies", c_.held_replies},
          {"delay_errors", c_.delay_errors},
          {"speed_errors", c_.speed_errors},
          {"limit_errors", c_.limit_errors},
          {"stall_steps", c_.stall_steps},
          {"predicted_steps", c_.predicted_steps},
          {"clear_errors", c_.clear_errors},
          {"mode_changes", c_.mode_changes},
          {"motor_cmds", c_.motor_cmds},
          {"var_writes", c_.var_writes},
          {"unknown", c_.unknown},
          {"slave_mode", slave_mode_},
          {"error", error_},
          {"motor", motor_},
          {"retries", c_.retries},
          {"slow_calls", c_.slow_calls},
          {"executing_sent", c_.executing_sent},
          {"invoke_timeouts", c_.invoke_timeouts},
          {"busy_replies", c_.busy_replies},
          {"failed_calls", c_.failed_calls},
          {"hung_calls", c_.hung_calls},
          {"backlog_dropped", c_.backlog_dropped},
          {"tcp_closed", c_.tcp_closed},
          {"watchdog_ms", o_.bcap_watchdog_ms},
          {"watchdog_trips", c_.watchdog_trips},
          {"watchdog_trip_tick", c_.watchdog_trip_tick},
          {"last_request_tick", c_.last_request_tick},
          {"last_move_tick", c_.last_move_tick},
          {"first_move_wait_ms", c_.first_move_wait_ticks < 0 ? -1.0 : c_.first_move_wait_ticks * dt_ * 1e3},
          {"arm_refusals", c_.arm_refusals},
          {"bad_format", c_.bad_format},
          {"clients_refused", c_.clients_refused},
          {"send_format", send_fmt_},
          {"recv_format", recv_fmt_},
          {"current_quantum", o_.current_quantum},
          {"inject_in", in_.stats()},
          {"inject_out", out_.stats()},
          {"calls", calls},
          {"q_deg_at_trip", trip}};
}

}  // namespace densort::emu
