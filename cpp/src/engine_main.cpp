// densort-engine: the 1 kHz real-time process. See `densort-engine --help`.
//
// Threads: the RT thread runs Engine::step() at absolute 1 ms deadlines
// (clock_nanosleep(TIMER_ABSTIME), optionally SCHED_FIFO + mlockall) or, with
// --clock virtual, back to back on a stepped clock; the I/O thread (main)
// does all LCM work: decode and validate incoming messages, hand them over
// through lock-free mailboxes, publish every status sample and, at 2 Hz, the
// timing statistics.
#include <lcm/lcm-cpp.hpp>
#include <pthread.h>
#include <sched.h>
#include <sys/mman.h>
#include <time.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <string>
#include <thread>
#include <vector>

#include "densort/command_t.hpp"
#include "densort/engine.hpp"
#include "densort/gains_t.hpp"
#include "densort/network_t.hpp"
#include "densort/setpoint_t.hpp"
#include "densort/status_t.hpp"
#include "densort/timing_t.hpp"

using namespace densort;

namespace {

std::atomic<bool> g_signal{false};
void on_signal(int) { g_signal.store(true); }

const char* kUsage =
    "usage: densort-engine --config FILE [options]\n"
    "\n"
    "The densort real-time engine: runs the controllers of the dissertation at 1 kHz\n"
    "against a drive (here the simulated VP6242 plant, in-process) and is driven over LCM.\n"
    "\n"
    "options:\n"
    "  --config FILE     engine config (YAML): scenario, gains, controller, start pose, schedule, drive\n"
    "  --drive URL       override the config's drive: sim | stream+udp://HOST:PORT | stream+tcp://HOST:PORT\n"
    "                    | bcap+udp://HOST:PORT | bcap+tcp://HOST:PORT (RC7M, or densort-rc7m-emu)\n"
    "  --lcm-url URL     LCM provider (default udpm://239.255.76.67:7667?ttl=0)\n"
    "  --clock wall|virtual\n"
    "                    wall: sleep to absolute 1 ms deadlines (default);\n"
    "                    virtual: step the same loop as fast as possible on a simulated clock\n"
    "  --duration S      stop after S seconds of engine time (default: run until SIGINT/SIGTERM)\n"
    "  --max-rate HZ     virtual clock only: at most HZ cycles per wall second (default 0 = unlimited;\n"
    "                    UDP subscribers such as lcm-logger keep up with about 10000)\n"
    "  --realtime        SCHED_FIFO priority 80 + mlockall where permitted (warns and goes on if not)\n"
    "  --quiet           no start/stop messages on stderr\n"
    "  --help            this text\n"
    "\n"
    "channels: DENSORT_STATUS (every cycle), DENSORT_TIMING (2 Hz) out;\n"
    "          DENSORT_SETPOINT, DENSORT_GAINS, DENSORT_COMMAND, DENSORT_NETWORK in (types in lcm_types/densort).\n"
    "The stream drive's state frames pace the loop (the RC7M side is the clock); a cycle\n"
    "without one within 2 periods is a miss.\n"
    "exit codes: 0 clean stop, 2 bad arguments or config, 3 LCM unavailable, 4 drive unavailable.\n";

struct Args {
  std::string config, url = "udpm://239.255.76.67:7667?ttl=0", clock = "wall", drive;
  double duration = 0.0, max_rate = 0.0;
  bool realtime = false, quiet = false;
};

bool parse_args(int argc, char** argv, Args& a, std::string& err) {
  for (int i = 1; i < argc; ++i) {
    const std::string s = argv[i];
    auto value = [&](std::string& out) {
      if (i + 1 >= argc) {
        err = s + " needs a value";
        return false;
      }
      out = argv[++i];
      return true;
    };
    std::string v;
    if (s == "--help" || s == "-h") {
      std::fputs(kUsage, stdout);
      std::exit(0);
    } else if (s == "--config") {
      if (!value(a.config)) return false;
    } else if (s == "--drive") {
      if (!value(a.drive)) return false;
    } else if (s == "--lcm-url") {
      if (!value(a.url)) return false;
    } else if (s == "--clock") {
      if (!value(a.clock)) return false;
      if (a.clock != "wall" && a.clock != "virtual") {
        err = "--clock must be wall or virtual";
        return false;
      }
    } else if (s == "--duration") {
      if (!value(v)) return false;
      char* end = nullptr;
      a.duration = std::strtod(v.c_str(), &end);
      if (!end || *end || !(a.duration >= 0)) {
        err = "--duration must be a number of seconds >= 0";
        return false;
      }
    } else if (s == "--max-rate") {
      if (!value(v)) return false;
      char* end = nullptr;
      a.max_rate = std::strtod(v.c_str(), &end);
      if (!end || *end || !(a.max_rate >= 0)) {
        err = "--max-rate must be a number >= 0";
        return false;
      }
    } else if (s == "--realtime") {
      a.realtime = true;
    } else if (s == "--quiet") {
      a.quiet = true;
    } else {
      err = "unknown argument '" + s + "'";
      return false;
    }
  }
  if (a.config.empty()) {
    err = "--config FILE is required";
    return false;
  }
  return true;
}

/// Decode an LCM message strictly: the fingerprint must match and the whole
/// buffer must be consumed (truncated and oversized messages are refused).
template <class Msg>
Reason decode_strict(const lcm::ReceiveBuffer* rb, Msg& m) {
  const int used = m.decode(rb->data, 0, static_cast<int>(rb->data_size));
  if (used < 0) return Reason::kUndecodable;
  if (used != static_cast<int>(rb->data_size)) return Reason::kWrongLength;
  return Reason::kNone;
}

struct Io {
  Engine* engine;
  int n;
};

void on_setpoint(const lcm::ReceiveBuffer* rb, const std::string&, Io* io) {
  densort::setpoint_t m;
  const Reason r = decode_strict(rb, m);
  if (r != Reason::kNone) return io->engine->refuse(r);
  io->engine->submit_setpoint(m.seq, m.q, io->n, m.duration);
}

void on_gains(const lcm::ReceiveBuffer* rb, const std::string&, Io* io) {
  densort::gains_t m;
  const Reason r = decode_strict(rb, m);
  if (r != Reason::kNone) return io->engine->refuse(r);
  PidGains pid;
  VsGains vs;
  unpack_gains(m, io->n, pid, vs);
  const bool finite = pid.kp.allFinite() && pid.kv.allFinite() && pid.ki.allFinite() && vs.f_eps.allFinite() &&
                      vs.f_e.allFinite() && vs.f_ed.allFinite() && vs.alpha.allFinite() && vs.beta.allFinite() &&
                      std::isfinite(vs.boundary_layer);
  if (!finite) return io->engine->refuse(Reason::kNotFinite);
  io->engine->submit_gains(m.seq, pid, vs, m.force);
}

void on_network(const lcm::ReceiveBuffer* rb, const std::string&, Io* io) {
  densort::network_t m;
  const Reason r = decode_strict(rb, m);
  if (r != Reason::kNone) return io->engine->refuse(r);
  io->engine->submit_network(m.seq, m.path);
}

void on_command(const lcm::ReceiveBuffer* rb, const std::string&, Io* io) {
  densort::command_t m;
  const Reason r = decode_strict(rb, m);
  if (r != Reason::kNone) return io->engine->refuse(r);
  io->engine->submit_command(m.seq, m.command, m.controller);
}

/// Percentiles from a 1-us histogram (0 .. 200 ms, last bin = overflow).
struct Histogram {
  static constexpr int kBins = 200001;  // 1-us bins to 200 ms: this VM stalls for tens of ms
  std::vector<std::uint64_t> bins = std::vector<std::uint64_t>(kBins, 0);
  std::uint64_t count = 0;
  double max = 0;
  void add(double us) {
    const int b = std::clamp(static_cast<int>(us), 0, kBins - 1);
    ++bins[b];
    ++count;
    max = std::max(max, us);
  }
  double percentile(double p) const {
    if (!count) return 0;
    const std::uint64_t want = static_cast<std::uint64_t>(p * static_cast<double>(count));
    std::uint64_t acc = 0;
    for (int b = 0; b < kBins; ++b) {
      acc += bins[b];
      if (acc > want) return b + 0.5;
    }
    return kBins;
  }
};

std::int64_t realtime_us() {
  timespec ts;
  clock_gettime(CLOCK_REALTIME, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1000000 + ts.tv_nsec / 1000;
}

double mono_us(const timespec& t) { return t.tv_sec * 1e6 + t.tv_nsec * 1e-3; }

}  // namespace

int main(int argc, char** argv) {
  Args args;
  std::string err;
  if (!parse_args(argc, argv, args, err)) {
    std::fprintf(stderr, "densort-engine: %s\n\n%s", err.c_str(), kUsage);
    return 2;
  }
  EngineConfig cfg;
  try {
    cfg = load_engine_config(args.config);
    if (!args.drive.empty()) {
      parse_drive_url(args.drive, cfg.drive);
      check_controller_for_drive(cfg, "--drive " + args.drive);
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "densort-engine: config refused: %s\n", e.what());
    return 2;
  }
  lcm::LCM lcm(args.url);
  if (!lcm.good()) {
    std::fprintf(stderr, "densort-engine: LCM unavailable at '%s' (no multicast route? see DESIGN.md)\n", args.url.c_str());
    return 3;
  }
  std::unique_ptr<Engine> engine;
  try {
    engine = std::make_unique<Engine>(cfg);
  } catch (const std::runtime_error& e) {
    std::fprintf(stderr, "densort-engine: drive unavailable: %s\n", e.what());
    return 4;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "densort-engine: config refused: %s\n", e.what());
    return 2;
  }
  Io io{engine.get(), engine->dof()};
  lcm.subscribeFunction("DENSORT_SETPOINT", on_setpoint, &io);
  lcm.subscribeFunction("DENSORT_GAINS", on_gains, &io);
  lcm.subscribeFunction("DENSORT_COMMAND", on_command, &io);
  lcm.subscribeFunction("DENSORT_NETWORK", on_network, &io);
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);

  const bool virtual_clock = args.clock == "virtual";
  const bool drive_clocked = engine->drive_clocked();
  if (drive_clocked && virtual_clock) {
    std::fprintf(stderr, "densort-engine: --clock virtual needs the in-process drive (sim); the %s drive is paced by the robot\n",
                 "stream");
    return 2;
  }
  const double dt = engine->dt();
  const std::int64_t max_cycles = args.duration > 0 ? static_cast<std::int64_t>(std::llround(args.duration / dt)) : -1;
  std::atomic<bool> rt_done{false};
  std::atomic<bool> rt_is_realtime{false};
  std::atomic<std::int64_t> missed{0};  // deadlines skipped after stalls
  const std::int64_t t0_us = realtime_us();

  std::thread rt([&] {
    if (args.realtime) {
      sched_param sp{};
      sp.sched_priority = 80;
      // lock memory first, under normal scheduling: populating every page takes
      // milliseconds in the kernel, and at SCHED_FIFO it would shut out the RC7M
      // side (or anything else) sharing this CPU, which then misses its frames
      const bool locked = mlockall(MCL_CURRENT | MCL_FUTURE) == 0;
      const bool fifo = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp) == 0;
      rt_is_realtime.store(fifo && locked);
      if (!(fifo && locked) && !args.quiet)
        std::fprintf(stderr, "densort-engine: warning: --realtime not permitted here (%s%s); running with normal scheduling\n",
                     fifo ? "" : "SCHED_FIFO refused", locked ? "" : (fifo ? "mlockall refused" : ", mlockall refused"));
    }
    const long period_ns = std::lround(dt * 1e9);
    timespec next;
    clock_gettime(CLOCK_MONOTONIC, &next);
    std::int64_t k = 0, stop_at = -1;
    for (;; ++k) {
      if (max_cycles >= 0 && k >= max_cycles) break;
      if (g_signal.load() && stop_at < 0) {
        engine->request_stop();
        stop_at = k + 20;  // a few cycles to latch the safe state and publish it
      }
      if (stop_at >= 0 && k >= stop_at) break;
      double wake_us = 0;
      if (drive_clocked && engine->drive_clocked()) {
        // The RC7M side is the clock: step when its state frame arrives, or
        // 2 periods after the previous step (a miss: the drive reports it).
        // Once its peer is gone the drive is no clock (clocked() false) and the
        // loop keeps its own period below, never spinning (issue 11).
        timespec deadline = next;
        deadline.tv_nsec += 2 * period_ns;
        while (deadline.tv_nsec >= 1000000000L) {
          deadline.tv_nsec -= 1000000000L;
          ++deadline.tv_sec;
        }
        timespec now;
        for (;;) {
          clock_gettime(CLOCK_MONOTONIC, &now);
          const long left = static_cast<long>((mono_us(deadline) - mono_us(now)) * 1e3);
          if (left <= 0 || engine->wait_drive(left)) break;
        }
        clock_gettime(CLOCK_MONOTONIC, &now);
        wake_us = std::max(0.0, mono_us(now) - mono_us(next) - dt * 1e6);  // lateness against one period
        next = now;
      } else if (!virtual_clock) {
        next.tv_nsec += period_ns;
        while (next.tv_nsec >= 1000000000L) {
          next.tv_nsec -= 1000000000L;
          ++next.tv_sec;
        }
        clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &next, nullptr);
        timespec now;
        clock_gettime(CLOCK_MONOTONIC, &now);
        wake_us = mono_us(now) - mono_us(next);
        if (wake_us > dt * 1e6) {
          // Missed whole periods (a stall of the non-RT kernel or VM): do not
          // burst through them to catch up; re-anchor the deadlines at now.
          missed.fetch_add(static_cast<std::int64_t>(wake_us / (dt * 1e6)), std::memory_order_relaxed);
          next = now;
        }
      } else {
        // Virtual clock: never outrun the publisher (no status may be dropped),
        // and at most --max-rate cycles per wall second.
        while (engine->status_backlog() > 4096) std::this_thread::sleep_for(std::chrono::microseconds(50));
        if (args.max_rate > 0) {
          const long pace_ns = std::lround(1e9 / args.max_rate);
          next.tv_nsec += pace_ns;
          while (next.tv_nsec >= 1000000000L) {
            next.tv_nsec -= 1000000000L;
            ++next.tv_sec;
          }
          clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &next, nullptr);
        }
      }
      timespec c0, c1;
      clock_gettime(CLOCK_MONOTONIC, &c0);
      const std::int64_t utime = virtual_clock ? static_cast<std::int64_t>(std::llround(k * dt * 1e6)) : realtime_us();
      engine->step(k * dt, utime);
      clock_gettime(CLOCK_MONOTONIC, &c1);
      engine->set_timing(wake_us, mono_us(c1) - mono_us(c0));
    }
    rt_done.store(true);
  });

  if (!args.quiet)
    std::fprintf(stderr, "densort-engine: running (%s clock, controller %s, scenario %s, lcm %s)\n",
                 args.clock.c_str(), to_string(cfg.controller), cfg.scenario.name.c_str(), args.url.c_str());
  Histogram wake, compute;
  std::int64_t overruns = 0, last_timing_us = 0, published = 0;
  densort::status_t msg;
  StatusSample s;
  const int n = engine->dof();
  auto publish_timing = [&](std::int64_t utime) {
    densort::timing_t t;
    t.utime = utime;
    t.cycles = engine->cycles();
    t.overruns = overruns + missed.load();
    t.status_dropped = engine->status_dropped();
    t.wake_p50_us = wake.percentile(0.5);
    t.wake_p99_us = wake.percentile(0.99);
    t.wake_p999_us = wake.percentile(0.999);
    t.wake_max_us = wake.max;
    t.compute_p50_us = compute.percentile(0.5);
    t.compute_p99_us = compute.percentile(0.99);
    t.compute_max_us = compute.max;
    t.realtime = rt_is_realtime.load();
    t.virtual_clock = virtual_clock;
    lcm.publish("DENSORT_TIMING", &t);
  };
  for (;;) {
    lcm.handleTimeout(1);
    bool any = false;
    while (engine->pop_status(s)) {
      any = true;
      msg.utime = s.utime;
      msg.cycle = s.cycle;
      msg.njoints = static_cast<int8_t>(n);
      std::memcpy(msg.q, s.q, sizeof msg.q);
      std::memcpy(msg.qd, s.qd, sizeof msg.qd);
      std::memcpy(msg.q_ref, s.q_ref, sizeof msg.q_ref);
      std::memcpy(msg.qd_ref, s.qd_ref, sizeof msg.qd_ref);
      std::memcpy(msg.qdd_ref, s.qdd_ref, sizeof msg.qdd_ref);
      std::memcpy(msg.target, s.target, sizeof msg.target);
      std::memcpy(msg.tau_cmd, s.tau_cmd, sizeof msg.tau_cmd);
      std::memcpy(msg.current_cmd, s.current_cmd, sizeof msg.current_cmd);
      std::memcpy(msg.e, s.e, sizeof msg.e);
      std::memcpy(msg.Y, s.Y, sizeof msg.Y);
      msg.controller = s.controller;
      msg.state = s.state;
      msg.fault_code = s.fault_code;
      msg.last_refusal = static_cast<int32_t>(engine->last_refusal());
      msg.refusals = engine->refusals();
      msg.accepted = engine->accepted();
      msg.last_setpoint_seq = s.last_setpoint_seq;
      msg.last_command_seq = s.last_command_seq;
      msg.last_gains_seq = s.last_gains_seq;
      msg.last_network_seq = s.last_network_seq;
      msg.moving = s.moving;
      msg.saturated = s.saturated;
      msg.blending = s.blending;
      msg.drive = s.drive;
      msg.drive_fresh = s.drive_fresh;
      msg.drive_misses = s.drive_misses;
      msg.drive_rtt_us = s.drive_rtt_us;
      msg.drive_missed = s.drive_missed;
      msg.drive_lost = s.drive_lost;
      msg.drive_received = s.drive_received;
      msg.drive_rejected = s.drive_rejected;
      msg.drive_resends = s.drive_resends;
      msg.drive_error = s.drive_error;
      msg.current_measured = s.current_measured;  // the drive's read side (drive branch)
      std::memcpy(msg.current_meas, s.current_meas, sizeof msg.current_meas);
      std::memcpy(msg.tau_meas, s.tau_meas, sizeof msg.tau_meas);
      std::memcpy(msg.joint_status, s.joint_status, sizeof msg.joint_status);
      std::memcpy(msg.joint_error, s.joint_error, sizeof msg.joint_error);
      msg.drive_slave_misses = s.drive_slave_misses;
      msg.drive_foreign = s.drive_foreign;
      lcm.publish("DENSORT_STATUS", &msg);
      ++published;
      if (!virtual_clock) {
        wake.add(s.wake_us);
        if (s.wake_us + s.compute_us > dt * 1e6) ++overruns;
      }
      compute.add(s.compute_us);
      const std::int64_t now = virtual_clock ? s.utime : realtime_us();
      if (now - last_timing_us >= 500000) {
        publish_timing(s.utime);
        last_timing_us = now;
      }
    }
    if (rt_done.load() && !any && engine->status_backlog() == 0) break;
  }
  rt.join();
  engine->shutdown_drive();
  publish_timing(virtual_clock ? static_cast<std::int64_t>(engine->cycles() * dt * 1e6) : realtime_us());
  if (!args.quiet)
    std::fprintf(stderr,
                 "densort-engine: stopped after %lld cycles (%lld status published, %lld dropped, %lld refusals, "
                 "state %s, %.1f s wall)\n",
                 static_cast<long long>(engine->cycles()), static_cast<long long>(published),
                 static_cast<long long>(engine->status_dropped()), static_cast<long long>(engine->refusals()),
                 to_string(engine->state()), (realtime_us() - t0_us) * 1e-6);
  return 0;
}
