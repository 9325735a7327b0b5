// densort-engine: the 1 kHz real-time process. See `densort-engine --help`
// and docs/engine.md.
//
// Threads: the RT thread runs Engine::step() at absolute 1 ms deadlines
// (clock_nanosleep(TIMER_ABSTIME), optionally SCHED_FIFO + mlockall) or, with
// --clock virtual, back to back on a stepped clock; the I/O thread (main) does
// all LCM work: every inbound message goes through the Gate (size, MAC,
// replay, authority, validation; io/gate.hpp), every request gets its reply,
// every status sample is signed and published; a loader thread reads and
// times network files, so no file ever blocks the I/O or the RT thread.
#include <pthread.h>
#include <sched.h>
#include <sys/mman.h>
#include <time.h>
#include <CLI/CLI.hpp>
#include <lcm/lcm-cpp.hpp>

#include <algorithm>
#include <atomic>
#include <condition_variable>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "densort/auth.hpp"
#include "densort/engine.hpp"
#include "densort/loop.hpp"
#include "densort/status_t.hpp"
#include "densort/timing_t.hpp"
#include "densort/version.hpp"
#include "io/gate.hpp"
#include "io/outbox.hpp"

using namespace densort;

namespace {

std::atomic<bool> g_signal{false};
void on_signal(int) { g_signal.store(true); }

constexpr const char* kDefaultUrl = "udpm://239.255.76.67:7667?ttl=0";

struct Args {
  std::string config, url = kDefaultUrl, clock = "wall", drive, key;
  double duration = 0.0, max_rate = 0.0, probe_s = 0.3;
  bool realtime = false, quiet = false, insecure = false;
};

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
std::int64_t mono_ms() {
  timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1000 + ts.tv_nsec / 1000000;
}

/// Another engine on this URL? Listen for DENSORT_STATUS for `seconds`
/// before starting: two engines on one URL would interleave their status and
/// fight over the clients (docs/engine.md).
bool another_engine_publishes(lcm::LCM& lcm, double seconds, std::int64_t& seen_instance) {
  struct Probe {
    bool seen = false;
    std::int64_t instance = 0;
  } probe;
  lcm::Subscription* sub = lcm.subscribeFunction(
      io::kStatusChannel,
      +[](const lcm::ReceiveBuffer* rb, const std::string&, Probe* p) {
        densort::status_t m;
        if (m.decode(rb->data, 0, static_cast<int>(rb->data_size)) > 0) p->instance = m.instance;
        p->seen = true;  // any status at all: an engine (of any version) is there
      },
      &probe);
  const std::int64_t end = mono_ms() + static_cast<std::int64_t>(seconds * 1e3);
  for (std::int64_t now = mono_ms(); now < end && !probe.seen; now = mono_ms())
    lcm.handleTimeout(static_cast<int>(std::max<std::int64_t>(1, end - now)));
  lcm.unsubscribe(sub);
  seen_instance = probe.instance;
  return probe.seen;
}

/// The loader thread: network files are read, validated and timed here,
/// never on the I/O or the RT thread (a FIFO or a huge file stalls only this
/// thread). One job waits at most; a newer request supersedes it.
class Loader {
 public:
  Loader(Engine& e, io::Gate*& gate) : engine_(e), gate_(gate), thread_([this] { run(); }) {}
  ~Loader() {
    {
      std::lock_guard<std::mutex> lk(mu_);
      stop_ = true;
    }
    cv_.notify_all();
    thread_.join();
  }
  Reason submit(const Requester& who, const std::string& path) {
    std::optional<Job> superseded;
    {
      std::lock_guard<std::mutex> lk(mu_);
      if (job_) superseded = job_;
      job_ = Job{who, path};
    }
    cv_.notify_all();
    if (superseded) gate_->post_network_result(superseded->who, Reason::kSuperseded);
    return Reason::kNone;
  }

 private:
  struct Job {
    Requester who;
    std::string path;
  };
  void run() {
    for (;;) {
      Job j;
      {
        std::unique_lock<std::mutex> lk(mu_);
        cv_.wait(lk, [this] { return stop_ || job_.has_value(); });
        if (stop_) return;
        j = *job_;
        job_.reset();
      }
      const Reason r = engine_.submit_network(j.who, j.path);
      if (r != Reason::kNone) gate_->post_network_result(j.who, r);  // a good one is answered by the loop
    }
  }
  Engine& engine_;
  io::Gate*& gate_;
  std::mutex mu_;
  std::condition_variable cv_;
  std::optional<Job> job_;
  bool stop_ = false;
  std::thread thread_;
};

struct IoContext {
  io::Gate* gate;
  io::Outbox* out;
  lcm::LCM* lcm;
  Engine* engine;
};

void on_request(const lcm::ReceiveBuffer* rb, const std::string& channel, IoContext* io) {
  // how long the message waited in LCM's queue: the lease counts from its arrival
  const std::int64_t waited_ms = std::max<std::int64_t>(0, (realtime_us() - rb->recv_utime) / 1000);
  const io::Answer a =
      io->gate->handle(channel, static_cast<const std::uint8_t*>(rb->data), rb->data_size, mono_ms(), waited_ms);
  if (!a.send) return;
  const auto& bytes = io->out->reply(a.ev, io->gate->lease_holder(), realtime_us());
  io->lcm->publish(io::kReplyChannel, bytes.data(), static_cast<unsigned>(bytes.size()));
}

/// `--help-config[=markdown]`: the config's keys (the table of engine_config.cpp) as text, or as
/// docs/reference/engine-config.md. Returns -1 if not asked, else the exit code.
int help_config(int argc, char** argv) {
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a != "--help-config" && a.rfind("--help-config=", 0) != 0) continue;
    const std::string format = a.size() > 14 ? a.substr(14) : "text";
    if (format != "text" && format != "markdown") {
      std::fprintf(stderr, "densort-engine: --help-config=%s: expected text or markdown\n", format.c_str());
      return 2;
    }
    std::fputs(engine_config_help(format == "markdown").c_str(), stdout);
    return 0;
  }
  return -1;
}

/// The command line. Returns -1 to go on, else the exit code (help: 0, a bad argument: 2).
int parse_args(int argc, char** argv, Args& args) {
  CLI::App app{
      "densort-engine: the densort real-time engine. Runs the dissertation's controllers at 1 kHz against a drive "
      "(the simulated VP6242 plant in-process, or an RC7M / RC8 over its stream or b-CAP) and is driven over LCM by "
      "authenticated clients (docs/engine.md).\n\n"
      "channels: DENSORT_STATUS (every cycle), DENSORT_REPLY (one per request), DENSORT_TIMING (2 Hz) out, all "
      "signed;\n"
      "          DENSORT_SETPOINT, DENSORT_GAINS, DENSORT_COMMAND, DENSORT_STOP, DENSORT_NETWORK in "
      "(lcm_types/densort).\n"
      "exit codes: 0 clean stop, 2 bad arguments or config, 3 LCM unavailable, 4 drive unavailable,\n"
      "            5 another engine publishes on this LCM URL, 6 key file unusable."};
  app.add_option("--config", args.config,
                 "engine config (YAML): scenario, gains, controller, start pose, limits, drive")
      ->required();
  app.add_option("--drive", args.drive,
                 "override the config's drive: sim | stream+udp://HOST:PORT | stream+tcp://HOST:PORT | "
                 "bcap+udp://HOST:PORT | bcap+tcp://HOST:PORT (RC7M, or densort-rc7m-emu)");
  // $LCM_DEFAULT_URL, as LCM's own tools and densort.Client read it, else densort's default
  if (const char* env = std::getenv("LCM_DEFAULT_URL"); env != nullptr && *env != '\0') args.url = env;
  app.add_option("--lcm-url", args.url, "LCM provider (default: $LCM_DEFAULT_URL, else udpm ttl=0)")
      ->capture_default_str();
  app.add_option("--clock", args.clock,
                 "wall: sleep to absolute 1 ms deadlines; virtual: step the same loop as fast as possible on a "
                 "simulated clock")
      ->check(CLI::IsMember({"wall", "virtual"}))
      ->capture_default_str();
  app.add_option("--duration", args.duration, "stop after S seconds of engine time (0: run until SIGINT/SIGTERM)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--max-rate", args.max_rate, "virtual clock only: at most HZ cycles per wall second (0: unlimited)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--key", args.key,
                 "key file (64 hex digits, mode 0600); default $DENSORT_KEY_FILE, else ~/.config/densort/key, "
                 "created if missing");
  app.add_flag("--insecure", args.insecure,
               "turn authentication off: ANY process that reaches the LCM group can then move the arm");
  app.add_option("--probe", args.probe_s, "listen this long for another engine on the URL before starting [s]")
      ->check(CLI::Range(0.0, 10.0))
      ->capture_default_str();
  app.add_flag("--realtime", args.realtime,
               "SCHED_FIFO priority 80 + mlockall where permitted (warns and goes on if not)");
  app.add_flag("--quiet", args.quiet, "no start/stop messages on stderr");
  app.set_version_flag("--version", std::string("densort-engine ") + DENSORT_VERSION_STRING,
                       "print the version and exit");
  std::string help_format;
  app.add_option("--help-config", help_format,
                 "print the config file's keys, types, defaults and ranges and exit (=markdown: the page "
                 "docs/reference/engine-config.md)")
      ->expected(0, 1);
  try {
    app.parse(argc, argv);
  } catch (const CLI::Success& e) {  // --help, --version
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::fprintf(stderr, "densort-engine: %s\n(densort-engine --help lists the options)\n", e.what());
    return 2;
  }
  return -1;
}

/// The config file, with --drive applied. -1 to go on, else 2.
int load_config(const Args& args, EngineConfig& cfg) {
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
  return -1;
}

/// The key, before anything moves (docs/engine.md, "Authentication and
/// authority"). -1 to go on, else 6.
int load_key(const Args& args, auth::Key& key) {
  if (args.insecure) {
    std::fprintf(stderr,
                 "densort-engine: WARNING: --insecure: authentication is OFF. Any process that can reach the LCM "
                 "group can move the arm, change its gains and controller, and spoof status. Status says "
                 "authenticated = false.\n");
    return -1;
  }
  const std::string path = args.key.empty() ? auth::default_key_path() : args.key;
  try {
    bool created = false;
    key = args.key.empty() ? auth::load_or_create_key(path, &created) : auth::load_key(path);
    if (created && !args.quiet)
      std::fprintf(stderr, "densort-engine: created a new key at %s (mode 0600); clients on this host find it there\n",
                   path.c_str());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "densort-engine: %s\n", e.what());
    return 6;
  }
  return -1;
}

/// LCM and the engine, its drive configured but not yet active (main activates
/// it right before the loop's first cycle). -1 to go on, else 3, 5 or 2.
int open_lcm_and_engine(const Args& args, const EngineConfig& cfg, lcm::LCM& lcm, std::unique_ptr<Engine>& engine) {
  if (!lcm.good()) {
    std::fprintf(stderr,
                 "densort-engine: LCM unavailable at '%s' (no multicast route? `densort doctor` says what to "
                 "fix; or run inside tools/netns-run)\n",
                 args.url.c_str());
    return 3;
  }
  std::int64_t other = 0;
  if (args.probe_s > 0 && another_engine_publishes(lcm, args.probe_s, other)) {
    std::fprintf(stderr,
                 "densort-engine: another engine (instance %lld) already publishes DENSORT_STATUS on %s; refusing to "
                 "start (two engines on one URL would interleave their status)\n",
                 static_cast<long long>(other), args.url.c_str());
    return 5;
  }
  try {
    engine = std::make_unique<Engine>(cfg, Engine::DriveStart::kDeferred);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "densort-engine: config refused: %s\n", e.what());
    return 2;
  }
  return -1;
}

/// The I/O thread's work while the loop runs: LCM in (through the Gate),
/// replies, signed status every cycle, timing at 2 Hz (docs/engine.md).
class IoThread {
 public:
  IoThread(const Args& args, lcm::LCM& lcm, Engine& engine, io::Gate& gate, io::Outbox& out, Loop& loop)
      : args_(args),
        lcm_(lcm),
        engine_(engine),
        gate_(gate),
        out_(out),
        loop_(loop),
        virtual_clock_(args.clock == "virtual") {}

  /// Until the loop is done and every status is published.
  void run() {
    bool warned = false;
    for (;;) {
      if (g_signal.load()) loop_.stop();
      if (args_.realtime && !warned && !args_.quiet && loop_.realtime_known()) {
        warned = true;
        if (!loop_.realtime_in_effect())
          std::fprintf(stderr,
                       "densort-engine: warning: --realtime not permitted here (%s); running with normal scheduling\n",
                       loop_.realtime_refusal().c_str());
      }
      // Up to 256 messages per iteration, so a burst drains in a few ms and a
      // renewal queued behind it is seen before the lease's deadline is judged.
      if (lcm_.handleTimeout(1) > 0)
        for (int k = 0; k < 255 && lcm_.handleTimeout(0) > 0; ++k) {
        }
      publish_replies();
      const bool any = publish_statuses();
      if (loop_.done() && !any && engine_.status_backlog() == 0) break;
    }
  }
  /// After the loop joined: the last replies; after the drive stopped: the last timing.
  void last_replies() { publish_replies(); }
  void last_timing() {
    publish_timing(virtual_clock_ ? static_cast<std::int64_t>(engine_.cycles() * engine_.dt() * 1e6) : realtime_us());
  }
  std::int64_t published() const { return published_; }

 private:
  bool publish_statuses() {
    bool any = false;
    const double dt = engine_.dt();
    while (engine_.pop_status(s_)) {
      any = true;
      const auto& bytes = out_.status(s_, engine_, mono_ms());
      lcm_.publish(io::kStatusChannel, bytes.data(), static_cast<unsigned>(bytes.size()));
      ++published_;
      if (!virtual_clock_) {
        wake_.add(s_.wake_us);
        if (s_.wake_us + s_.compute_us > dt * 1e6) ++overruns_;
      }
      compute_.add(s_.compute_us);
      const std::int64_t now = virtual_clock_ ? s_.utime : realtime_us();
      if (now - last_timing_us_ >= 500000) {
        publish_timing(s_.utime);
        last_timing_us_ = now;
      }
    }
    return any;
  }
  void publish_timing(std::int64_t utime) {
    densort::timing_t t;
    t.utime = utime;
    t.cycles = engine_.cycles();
    t.overruns = overruns_ + loop_.missed();
    t.status_dropped = engine_.status_dropped();
    t.wake_p50_us = wake_.percentile(0.5);
    t.wake_p99_us = wake_.percentile(0.99);
    t.wake_p999_us = wake_.percentile(0.999);
    t.wake_max_us = wake_.max;
    t.compute_p50_us = compute_.percentile(0.5);
    t.compute_p99_us = compute_.percentile(0.99);
    t.compute_max_us = compute_.max;
    t.realtime = loop_.realtime_in_effect();
    t.virtual_clock = virtual_clock_;
    const auto& bytes = out_.timing(t);
    lcm_.publish(io::kTimingChannel, bytes.data(), static_cast<unsigned>(bytes.size()));
  }
  void publish_replies() {
    replies_.clear();
    gate_.poll(mono_ms(), replies_);
    ReplyEvent r;
    while (engine_.pop_reply(r)) replies_.push_back(r);
    for (const ReplyEvent& e : replies_) {
      const auto& bytes = out_.reply(e, gate_.lease_holder(), realtime_us());
      lcm_.publish(io::kReplyChannel, bytes.data(), static_cast<unsigned>(bytes.size()));
    }
  }

  const Args& args_;
  lcm::LCM& lcm_;
  Engine& engine_;
  io::Gate& gate_;
  io::Outbox& out_;
  Loop& loop_;
  const bool virtual_clock_;
  Histogram wake_, compute_;
  std::int64_t overruns_ = 0, last_timing_us_ = 0, published_ = 0;
  StatusSample s_{};
  std::vector<ReplyEvent> replies_;
};

void print_summary(const Engine& engine, const io::Gate& gate, std::int64_t published, double wall_s) {
  const auto& n = gate.counters();
  std::fprintf(stderr,
               "densort-engine: stopped after %lld cycles (%lld status published, %lld dropped, %lld refusals; "
               "messages %lld: %lld malformed, %lld old version, %lld unauthenticated, %lld replayed, %lld not from "
               "the lease holder; state %s, %.1f s wall)\n",
               static_cast<long long>(engine.cycles()), static_cast<long long>(published),
               static_cast<long long>(engine.status_dropped()), static_cast<long long>(engine.refusals()),
               static_cast<long long>(n.messages), static_cast<long long>(n.malformed),
               static_cast<long long>(n.old_version), static_cast<long long>(n.unauthenticated),
               static_cast<long long>(n.replayed), static_cast<long long>(n.not_holder), to_string(engine.state()),
               wall_s);
}

}  // namespace

// Flags, then the LCM wiring around the library's Engine and Loop.
int main(int argc, char** argv) {
  Args args;
  EngineConfig cfg;
  auth::Key key;
  int rc;
  if ((rc = help_config(argc, argv)) >= 0 || (rc = parse_args(argc, argv, args)) >= 0 ||
      (rc = load_config(args, cfg)) >= 0 || (rc = load_key(args, key)) >= 0)
    return rc;
  lcm::LCM lcm(args.url);
  std::unique_ptr<Engine> engine;
  if ((rc = open_lcm_and_engine(args, cfg, lcm, engine)) >= 0) return rc;
  const std::int64_t instance = auth::random_id();
  io::GateConfig gc;
  gc.authenticate = !args.insecure;
  gc.key = key;
  gc.instance = instance;
  gc.lease_timeout_s = cfg.lease_timeout;
  // (destroyed in reverse: the loader thread is joined before the gate it posts to)
  Loader* loader_ptr = nullptr;
  io::Gate* gate_ptr = nullptr;
  io::Gate gate(*engine, gc,
                [&loader_ptr](const Requester& who, const std::string& path) { return loader_ptr->submit(who, path); });
  gate_ptr = &gate;
  Loader loader(*engine, gate_ptr);
  loader_ptr = &loader;
  io::Outbox out(!args.insecure, key, instance);
  IoContext ctx{&gate, &out, &lcm, engine.get()};
  for (const char* ch :
       {io::kSetpointChannel, io::kGainsChannel, io::kCommandChannel, io::kStopChannel, io::kNetworkChannel}) {
    lcm::Subscription* sub = lcm.subscribeFunction(ch, on_request, &ctx);
    // LCM keeps 30 messages per subscription by default and drops the rest
    // while the handler is busy: a burst of commands could then push a stop
    // out. Stops have a channel of their own, and every queue is deep.
    sub->setQueueCapacity(65536);
  }
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);

  LoopOptions lo;
  lo.clock = args.clock == "virtual" ? ClockKind::kVirtual : ClockKind::kWall;
  lo.max_rate_hz = args.max_rate;
  lo.max_cycles = args.duration > 0 ? static_cast<std::int64_t>(std::llround(args.duration / engine->dt())) : -1;
  lo.realtime = args.realtime;
  std::unique_ptr<Loop> loop;
  try {
    loop = std::make_unique<Loop>(*engine, lo);
  } catch (const std::invalid_argument& e) {
    std::fprintf(stderr, "densort-engine: --clock virtual: %s\n", e.what());
    return 2;
  }
  // The drive last, so that nothing of the process's own set-up runs between
  // the controller's entry into slave mode (its watchdog armed) and the first
  // cycle's target (ros2_control's order: configure, then activate, then run).
  try {
    engine->activate_drive();
  } catch (const std::runtime_error& e) {
    std::fprintf(stderr, "densort-engine: drive unavailable: %s\n", e.what());
    return 4;
  }
  const std::int64_t t0_us = realtime_us();
  loop->start();
  if (!args.quiet)
    std::fprintf(stderr, "densort-engine: running (%s clock, controller %s, scenario %s, lcm %s, instance %lld, %s)\n",
                 args.clock.c_str(), to_string(cfg.controller), cfg.scenario.name.c_str(), args.url.c_str(),
                 static_cast<long long>(instance), args.insecure ? "INSECURE" : "authenticated");
  IoThread io(args, lcm, *engine, gate, out, *loop);
  io.run();
  loop->join();
  io.last_replies();
  engine->shutdown_drive();
  io.last_timing();
  if (!args.quiet) print_summary(*engine, gate, io.published(), (realtime_us() - t0_us) * 1e-6);
  return 0;
}
