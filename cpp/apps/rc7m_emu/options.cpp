#include "options.hpp"

#include <CLI/CLI.hpp>

#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <cstdlib>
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

namespace {

/// What the options give before Options takes it (a unit to convert, a name to resolve).
struct Raw {
  double delay_ms = 0;
  std::string controller = "rc7m", after_error = "latched";
  int period_ms = 0;
  std::vector<std::string> slow, fail, hang;
};

const CLI::IsMember kTransports({"udp", "tcp", "off"});

void add_server_options(CLI::App& app, Options& o) {
  app.add_option("--config", o.config, "an engine config: its scenario is the plant, start_q_deg the start pose")
      ->required()
      ->type_name("FILE");
  app.add_option("--host", o.host, "bind address")->capture_default_str();
  app.add_option("--stream", o.stream, "stream server transport")->check(kTransports)->capture_default_str();
  app.add_option("--stream-port", o.stream_port, "stream port (0: any free port, printed)")
      ->check(CLI::Range(0, 65535))
      ->capture_default_str();
  app.add_option("--bcap", o.bcap, "b-CAP server transport; both: UDP and TCP on one port, as a controller serves it")
      ->check(CLI::IsMember({"udp", "tcp", "both", "off"}))
      ->capture_default_str();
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
               "estop_released, bcap_motor, bcap_slave_entered, bcap_slave_left, bcap_client_lost, "
               "bcap_client_closed, bcap_call_started, bcap_call_done, bcap_error)");
}

void add_misbehaviour_options(CLI::App& app, Options& o, Raw& raw) {
  const auto share = CLI::Range(0.0, 1.0);
  auto opt = [&](const char* name, auto& v, const char* what, const char* unit, const CLI::Validator& check) {
    app.add_option(name, v, what)->check(check)->type_name(unit)->group("Misbehaviour");
  };
  opt("--drop", o.misbehave.drop, "drop this share of frames", "P", share);
  opt("--duplicate", o.misbehave.duplicate, "duplicate this share", "P", share);
  opt("--reorder", o.misbehave.reorder, "let the next frames overtake this share", "P", share);
  opt("--corrupt", o.misbehave.corrupt, "flip one bit in this share", "P", share);
  opt("--delay-ms", raw.delay_ms, "delay every frame, each way", "D", CLI::Range(0.0, 1000.0));
  opt("--seed", o.seed, "the injector's random seed", "N", CLI::Range(0.0, 4e9));
  const auto seconds = CLI::Range(0.0, 1e7);
  opt("--freeze-after", o.freeze_after, "stop everything (no I/O, no watchdog) after S seconds", "S", seconds);
  opt("--freeze-for", o.freeze_for, "... for S seconds (default: forever)", "S", seconds);
  opt("--die-after", o.die_after, "exit abruptly (code 3) after S seconds", "S", seconds);
  opt("--bcap-hiccup-every", o.hiccup_every, "the slave-mode servo skips --bcap-hiccup-ticks ticks every S seconds",
      "S", seconds);
  opt("--bcap-hiccup-ticks", o.hiccup_ticks, "ticks skipped per hiccup", "N", CLI::Range(0, 10000));
  opt("--host-stall-every", o.host_stall_every,
      "the host holds the emulator (its ticks are lost, as on a loaded machine) every S seconds", "S", seconds);
  opt("--host-stall-ms", o.host_stall_ms, "... for D milliseconds", "D", CLI::Range(0.0, 10000.0));
  auto call = [&](const char* name, std::vector<std::string>& v, const char* what, const char* unit) {
    app.add_option(name, v, what)->type_name(unit)->group("Misbehaviour");
  };
  call("--slow-call", raw.slow,
       "the b-CAP call NAME (an Execute command such as Motor, TakeArm, slvChangeMode, or a function such as "
       "Service_Start) runs MS ms, with S_EXECUTING every WDT ms meanwhile; NAME#N: its N-th run only; repeatable",
       "NAME[#N]=MS");
  call("--fail-call", raw.fail, "the call NAME is answered with HRESULT (e.g. 0x80004005) and not run; repeatable",
       "NAME[#N]=HRESULT");
  call("--hang-call", raw.hang,
       "the call NAME is never answered, nor is anything its client sends after it (a controller that hung); "
       "repeatable",
       "NAME[#N]");
}

void add_controller_options(CLI::App& app, Options& o, Raw& raw) {
  app.add_option("--controller", raw.controller,
                 "the b-CAP controller played: its provider, call sequence and formats, and its slave cycle (1 ms "
                 "RC7M, 8 ms RC8)")
      ->check(CLI::IsMember({"rc7m", "rc8"}))
      ->capture_default_str();
  app.add_option("--bcap-period-ms", raw.period_ms, "the slave cycle alone: 1 or 8 (8 implies --controller rc8)")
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
  app.add_option("--after-error", raw.after_error,
                 "what slvMove answers once an error has ended slave mode: latched (the error itself) or not-slave "
                 "(0x83500121, as a controller does; the cause is in @ERROR_CODE)")
      ->check(CLI::IsMember({"latched", "not-slave"}))
      ->capture_default_str();
  app.add_option("--type-name", o.type_name, "the robot's @TYPE_NAME (Denso's driver compares it with its robot_name)")
      ->capture_default_str();
}

/// "NAME[#N]=VALUE" (has_value) or "NAME[#N]" into f; false if it does not parse.
bool parse_fault(const std::string& spec, bool has_value, CallFault& f) {
  const std::size_t eq = spec.find('=');
  if (has_value != (eq != std::string::npos)) return false;
  std::string head = spec.substr(0, eq);
  if (const std::size_t hash = head.find('#'); hash != std::string::npos) {
    char* end = nullptr;
    const long n = std::strtol(head.c_str() + hash + 1, &end, 10);
    if (!end || *end || n < 1 || n > 1000000) return false;
    f.nth = static_cast<int>(n);
    head.resize(hash);
  }
  if (head.empty()) return false;
  f.name = head;
  if (!has_value) return true;
  const char* v = spec.c_str() + eq + 1;
  char* end = nullptr;
  if (f.kind == CallFault::Kind::kSlow) {
    f.ms = std::strtod(v, &end);
    return end && end != v && !*end && f.ms >= 0 && f.ms <= 600000;
  }
  const unsigned long hr = std::strtoul(v, &end, 0);
  f.hr = static_cast<std::uint32_t>(hr);
  return end && end != v && !*end && hr <= 0xFFFFFFFFul;
}

/// Raw -> Options; -1 to go on, 2 with a message for what does not fit.
int finish(const Raw& raw, Options& o) {
  if (o.stream == "off" && o.bcap == "off") {
    std::fprintf(stderr, "densort-rc7m-emu: both servers off: nothing to serve\n");
    return 2;
  }
  o.misbehave.delay_ticks = static_cast<int>(std::lround(raw.delay_ms));
  o.rc8 = raw.controller == "rc8" || raw.period_ms == 8;
  o.bcap_period = o.rc8 ? 8 : 1;
  o.not_slave_after_error = raw.after_error == "not-slave";
  const struct {
    const std::vector<std::string>& specs;
    CallFault::Kind kind;
    bool value;
    const char* option;
  } kinds[] = {{raw.slow, CallFault::Kind::kSlow, true, "--slow-call NAME[#N]=MS"},
               {raw.fail, CallFault::Kind::kFail, true, "--fail-call NAME[#N]=HRESULT"},
               {raw.hang, CallFault::Kind::kHang, false, "--hang-call NAME[#N]"}};
  for (const auto& k : kinds)
    for (const std::string& spec : k.specs) {
      CallFault f;
      f.kind = k.kind;
      if (!parse_fault(spec, k.value, f)) {
        std::fprintf(stderr, "densort-rc7m-emu: '%s' is not %s\n", spec.c_str(), k.option);
        return 2;
      }
      o.faults.push_back(f);
    }
  return -1;
}

}  // namespace

int parse_options(int argc, char** argv, Options& o) {
  CLI::App app{
      "densort-rc7m-emu: plays the RC7M side of densort's two RC7M drives, with the simulated VP6242 behind it: "
      "the current-command stream server and a b-CAP server for slave mode (docs/rc7m.md)."};
  app.footer(
      "signals: SIGUSR1 presses the e-stop input, SIGUSR2 releases it (an ACK then clears the latch).\n"
      "On start it prints one line: 'ready stream=PORT bcap=PORT'.\n"
      "exit codes: 0 clean stop, 2 bad arguments or config, 3 --die-after, 4 a port or the key unusable.");
  Raw raw;
  add_server_options(app, o);
  add_misbehaviour_options(app, o, raw);
  add_controller_options(app, o, raw);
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
  return finish(raw, o);
}

}  // namespace densort::emu
