// densort-rc7m-emu's command line (CLI11): what it serves, where, and how it
// misbehaves on purpose. `densort-rc7m-emu --help` lists it; docs/rc7m.md
// explains it.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace densort::emu {

/// Misbehaviour on purpose, per frame, both directions, both protocols.
struct Misbehaviour {
  double drop = 0.0, duplicate = 0.0, reorder = 0.0, corrupt = 0.0;  ///< shares in [0, 1]
  int delay_ticks = 0;                                               ///< each way [ticks = ms]
};

/// A b-CAP call the controller answers late, wrongly or never, on purpose
/// (--slow-call, --fail-call, --hang-call; docs/rc7m.md, "The emulator").
struct CallFault {
  enum class Kind { kSlow, kFail, kHang };
  Kind kind = Kind::kSlow;
  std::string name;      ///< an Execute command (Motor, TakeArm, slvChangeMode ...) or a function (Service_Start ...)
  int nth = 0;           ///< only the call's n-th execution (1-based); 0: every one
  double ms = 0;         ///< kSlow: how long the call runs [ms]; S_EXECUTING every WDT meanwhile
  std::uint32_t hr = 0;  ///< kFail: the HRESULT answered instead of running the call
};

struct Options {
  std::string config;              ///< an engine config: its scenario is the plant, start_q_deg the start pose
  std::string host = "127.0.0.1";  ///< bind address
  std::string stream = "udp";      ///< udp | tcp | off
  std::string bcap = "both";       ///< udp | tcp | both (one port, as a controller serves it) | off
  int stream_port = 5010, bcap_port = 5007;  ///< 0: any free port (printed)
  std::string key;                           ///< the stream link's key file ("" = the default path)
  std::string stats;                         ///< counters as JSON at exit ("" = stdout)
  double watchdog_ms = 3.0;                  ///< stream side: cut motor power after this long without a valid command
  double duration = 0.0;                     ///< exit after this many seconds (0: until a signal)
  bool realtime = false, quiet = false;
  Misbehaviour misbehave;
  unsigned long seed = 1;
  double freeze_after = -1, freeze_for = -1, die_after = -1;  ///< [s]; -1: never (freeze_for -1: forever)
  double hiccup_every = 0;  ///< b-CAP servo skips hiccup_ticks ticks every hiccup_every s
  double host_stall_every = 0,
         host_stall_ms = 0;  ///< the host holds the emulator host_stall_ms every host_stall_every s
  int hiccup_ticks = 0;
  bool rc8 = false;                    ///< the controller played: RC7M (1 ms slave cycle) or RC8 (8 ms)
  int bcap_period = 1;                 ///< slave cycle [ticks]
  double bcap_watchdog_ms = 100;       ///< release the slave-mode client silent this long
  double current_quantum = 0.0;        ///< RC8 b-CAP current readback resolution [A] (0: not rounded)
  bool events = false;                 ///< print one line per event on stdout (event())
  std::vector<CallFault> faults;       ///< b-CAP calls made slow, failing or hanging on purpose
  bool not_slave_after_error = false;  ///< slvMove after an error left slave mode: 0x83500121 (else the error)
  std::string type_name = "VP-6242";   ///< the robot's @TYPE_NAME
};

/// With --events: one line on stdout per event ("event NAME key=value ..."),
/// flushed at once: what a test, or a person, waits on instead of sleeping.
/// The events: stream_peer, stream_watchdog, estop_pressed, estop_released,
/// bcap_motor, bcap_slave_entered, bcap_slave_left, bcap_client_lost,
/// bcap_client_closed (a TCP client's connection ended), bcap_call_started /
/// bcap_call_done (a --slow-call call), bcap_error (an error latched).
void event(const Options& o, const char* fmt, ...) __attribute__((format(printf, 2, 3)));

/// Parse argv into `o`. Returns -1 to go on, else the exit code to return
/// (0 after --help, 2 for a bad argument, with the message on stderr).
int parse_options(int argc, char** argv, Options& o);

}  // namespace densort::emu
