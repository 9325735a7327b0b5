#include "options.hpp"

#include <CLI/CLI.hpp>

#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <string>

#include "densort/version.hpp"

namespace densort::emu {

void event(const Options& o, const char* fmt, ...) {
  if (!o.events) return;
  char line[160];
  va_list ap;
  va_start(ap, fmt);
  std::vsnprintf(line, sizeof line, fmt, ap);
  va_end(ap);
  std::printf("event %s\n", line);
  std::fflush(stdout);
}

int parse_options(int argc, char** argv, Options& o) {
  CLI::App app{
      "densort-rc7m-emu: plays the RC7M side of densort's two RC7M drives, with the simulated VP6242 behind it: "
      "the current-command stream server and a b-CAP server for slave mode (docs/rc7m.md)."};
  app.footer(
      "signals: SIGUSR1 presses the e-stop input, SIGUSR2 releases it (an ACK then clears the latch).\n"
      "On start it prints one line: 'ready stream=PORT bcap=PORT'.\n"
      "exit codes: 0 clean stop, 2 bad arguments or config, 3 --die-after, 4 a port or the key unusable.");
  const auto transports = CLI::IsMember({"udp", "tcp", "off"});
  app.add_option("--config", o.config, "an engine config: its scenario is the plant, start_q_deg the start pose")
      ->required()
      ->type_name("FILE");
  app.add_option("--host", o.host, "bind address")->capture_default_str();
  app.add_option("--stream", o.stream, "stream server transport")->check(transports)->capture_default_str();
  app.add_option("--stream-port", o.stream_port, "stream port (0: any free port, printed)")
      ->check(CLI::Range(0, 65535))
      ->capture_default_str();
  app.add_option("--bcap", o.bcap, "b-CAP server transport")->check(transports)->capture_default_str();
  app.add_option("--bcap-port", o.bcap_port, "b-CAP port (0: any free port)")
      ->check(CLI::Range(0, 65535))
      ->capture_default_str();
  app.add_option("--watchdog-ms", o.watchdog_ms, "cut motor power when no valid command came for MS ms")
      ->check(CLI::Range(1.0, 10000.0))
      ->type_name("MS")
      ->capture_default_str();
  app.add_option("--key", o.key,
                 "the stream link's shared key (default: $DENSORT_KEY_FILE, else ~/.config/densort/key, created 0600 "
                 "if missing; the engine uses the same)")
      ->type_name("FILE");
  app.add_option("--duration", o.duration, "exit after S seconds (0: until SIGINT/SIGTERM)")
      ->check(CLI::Range(0.0, 1e7));
  app.add_flag("--realtime", o.realtime, "mlockall + SCHED_FIFO priority 80 where permitted");
  app.add_option("--stats", o.stats, "write the counters as JSON at exit (default: stdout)")->type_name("FILE");
  app.add_flag("--quiet", o.quiet, "no messages on stderr");
  app.add_flag("--events", o.events,
               "print one line per event on stdout ('event NAME ...': stream_peer, stream_watchdog, estop_pressed, "
               "estop_released, bcap_motor, bcap_slave_entered, bcap_slave_left, bcap_client_lost)");
  // misbehaviour
  const auto share = CLI::Range(0.0, 1.0);
  app.add_option("--drop", o.misbehave.drop, "drop this share of frames")
      ->check(share)
      ->type_name("P")
      ->group("Misbehaviour");
  app.add_option("--duplicate", o.misbehave.duplicate, "duplicate this share")
      ->check(share)
      ->type_name("P")
      ->group("Misbehaviour");
  app.add_option("--reorder", o.misbehave.reorder, "let the next frames overtake this share")
      ->check(share)
      ->type_name("P")
      ->group("Misbehaviour");
  app.add_option("--corrupt", o.misbehave.corrupt, "flip one bit in this share")
      ->check(share)
      ->type_name("P")
      ->group("Misbehaviour");
  double delay_ms = 0;
  app.add_option("--delay-ms", delay_ms, "delay every frame, each way")
      ->check(CLI::Range(0.0, 1000.0))
      ->type_name("D")
      ->group("Misbehaviour");
  app.add_option("--seed", o.seed, "the injector's random seed")->check(CLI::Range(0.0, 4e9))->group("Misbehaviour");
  app.add_option("--freeze-after", o.freeze_after, "stop everything (no I/O, no watchdog) after S seconds")
      ->check(CLI::Range(0.0, 1e7))
      ->type_name("S")
      ->group("Misbehaviour");
  app.add_option("--freeze-for", o.freeze_for, "... for S seconds (default: forever)")
      ->check(CLI::Range(0.0, 1e7))
      ->type_name("S")
      ->group("Misbehaviour");
  app.add_option("--die-after", o.die_after, "exit abruptly (code 3) after S seconds")
      ->check(CLI::Range(0.0, 1e7))
      ->type_name("S")
      ->group("Misbehaviour");
  app.add_option("--bcap-hiccup-every", o.hiccup_every,
                 "the slave-mode servo skips --bcap-hiccup-ticks ticks every S seconds")
      ->check(CLI::Range(0.0, 1e7))
      ->type_name("S")
      ->group("Misbehaviour");
  app.add_option("--bcap-hiccup-ticks", o.hiccup_ticks, "ticks skipped per hiccup")
      ->check(CLI::Range(0, 10000))
      ->type_name("N")
      ->group("Misbehaviour");
  app.add_option("--host-stall-every", o.host_stall_every,
                 "the host holds the emulator (its ticks are lost, as on a loaded machine) every S seconds")
      ->check(CLI::Range(0.0, 1e7))
      ->type_name("S")
      ->group("Misbehaviour");
  app.add_option("--host-stall-ms", o.host_stall_ms, "... for D milliseconds")
      ->check(CLI::Range(0.0, 10000.0))
      ->type_name("D")
      ->group("Misbehaviour");
  // the controller played
  std::string controller = "rc7m";
  int period_ms = 0;
  app.add_option("--controller", controller,
                 "the b-CAP controller played: its provider, call sequence and formats, and its slave cycle (1 ms "
                 "RC7M, 8 ms RC8)")
      ->check(CLI::IsMember({"rc7m", "rc8"}))
      ->capture_default_str();
  app.add_option("--bcap-period-ms", period_ms, "the slave cycle alone: 1 or 8 (8 implies --controller rc8)")
      ->check(CLI::IsMember({1, 8}));
  app.add_option("--bcap-watchdog-ms", o.bcap_watchdog_ms,
                 "release the client that holds slave mode when it sends nothing for MS ms: slave mode left "
                 "(0x83201487), arm given back, motor off")
      ->check(CLI::Range(1.0, 60000.0))
      ->type_name("MS")
      ->capture_default_str();
  app.add_option("--current-quantum", o.current_quantum,
                 "RC8: the motor currents slvMove reports (receive format 0x0040), each the mean of the servo's "
                 "current over the last slave cycle, are rounded to multiples of A amperes (a readback's fixed "
                 "resolution; 0: not rounded; 0.001 is about a signed 12-bit reading over +-2 A)")
      ->check(CLI::Range(0.0, 1.0))
      ->type_name("A")
      ->capture_default_str();
  app.set_version_flag("--version", std::string("densort-rc7m-emu ") + DENSORT_VERSION_STRING,
                       "print the version and exit");
  try {
    app.parse(argc, argv);
  } catch (const CLI::Success& e) {  // --help, --version
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::fprintf(stderr, "densort-rc7m-emu: %s\n(densort-rc7m-emu --help lists the options)\n", e.what());
    return 2;
  }
  if (o.stream == "off" && o.bcap == "off") {
    std::fprintf(stderr, "densort-rc7m-emu: both servers off: nothing to serve\n");
    return 2;
  }
  o.misbehave.delay_ticks = static_cast<int>(std::lround(delay_ms));
  o.rc8 = controller == "rc8" || period_ms == 8;
  o.bcap_period = o.rc8 ? 8 : 1;
  return -1;
}

}  // namespace densort::emu
