// densort/engine_config.hpp — the engine's config (YAML, data/engine/*.yaml)
// and its one declarative table of keys.
//
// Every key is one row of the table in engine_config.cpp: its name, type,
// default, range, unit and doc, and the reader that parses it. The table drives
// the parsing (its order is the order keys are read in), the known-key checks,
// the refusal messages ("FILE:LINE: field 'KEY': must be in [0, 10] s"),
// `densort-engine --help-config` and docs/reference/engine-config.md
// (`densort-engine --help-config=markdown`; tests/python/test_engine_config.py
// checks that the committed page is current).
//
// A new key: a field in EngineConfig below and one row in the table (a number
// with a range needs only its row: the reader `number` checks and refuses it).
#pragma once

#include <string>
#include <vector>

#include "densort/controller.hpp"
#include "densort/drive.hpp"
#include "densort/drives/bcap_drive.hpp"
#include "densort/drives/stream_drive.hpp"
#include "densort/scenario.hpp"
#include "densort/trajectory.hpp"

namespace densort {

/// A target handed to the trajectory generator at time t [s].
struct Setpoint {
  double t = 0.0;
  VectorJ q;              ///< target [rad]
  double duration = 2.0;  ///< move duration [s]
};

/// Which drive the engine runs against (config `drive:`, or --drive URL).
struct DriveConfig {
  DriveKind kind = DriveKind::kSim;
  StreamDriveConfig stream;
  BcapDriveConfig bcap;
};
/// "sim" | "stream+udp://HOST:PORT" | "stream+tcp://..." | "bcap+udp://..." | "bcap+tcp://...";
/// sets kind, transport, host and port (other fields kept). Throws ConfigError.
void parse_drive_url(const std::string& url, DriveConfig& d);

/// Everything the engine needs, from its YAML config (see data/engine/*.yaml).
struct EngineConfig {
  std::string source;
  Scenario scenario;
  PidGains pid;
  VsGains vs;
  bool force_gains = false;
  bool allow_force = false;  ///< accept gains with force (Routh (3.21) not checked); off by default
  GainLimits gain_limits;    ///< upper bounds on accepted gains (beta: the joints' torque limits)
  ControllerKind controller = ControllerKind::kCtPid;
  ModelPoint point = ModelPoint::kActual;
  bool half_step_prediction = true;  ///< laws 1-4 evaluate the model half a period ahead (false: the textbook law)
  VectorJ start_q;                   ///< initial plant pose [rad] (SimDrive)
  double blend_time = 0.2;           ///< bumpless switch fade [s]
  double hold_time = 0.5;            ///< HOLD: stop over this time [s]
  double position_margin = 0.035;    ///< supervisor limit margin [rad]
  double velocity_factor = 1.2;      ///< supervisor: fault above this multiple of qd_max (not a config key)
  VectorJ following_error;           ///< following-error limit per joint [rad] (config following_error_deg, default 10)
  TimeScaling setpoint_policy = TimeScaling::kScale;  ///< a move too fast for the limits: lengthen it, or refuse it
  double motion_limit_factor = 0.9;  ///< moves are planned to this fraction of the velocity / acceleration limits
  double network_budget_us = 100.0;  ///< a network must evaluate within this (median of its trial runs) [us]
  double lease_timeout = 0.5;        ///< command lease: expires after this long without renewal [s]
  std::vector<Setpoint> schedule;    ///< setpoints at fixed times (deterministic runs)
  std::string network;               ///< weight file for law 4 (empty: NN + VS unavailable)
  DriveConfig drive;                 ///< sim (default), RC7M stream, or b-CAP slave mode
  std::string excitation;            ///< identification: excitation file played once (empty: none)
  double excitation_start = 0.0;     ///< engine time [s] it starts at (docs/identification.md)
  bool switchable = true;            ///< build every law of the drive's interface, to switch between (false: only
                                     ///< `controller`, as a Simulation runs; not a config key)
};

/// Check the controller against the drive (position only on b-CAP, torque
/// laws elsewhere); throws ConfigError naming `where`.
void check_controller_for_drive(const EngineConfig& c, const std::string& where);
/// Read and check a config file; throws ConfigError naming the file, line and field.
EngineConfig load_engine_config(const std::string& path);

/// The range a number must be in (both ends inclusive unless open; lo > hi: none).
struct ConfigRange {
  double lo = 1.0, hi = 0.0;
  bool lo_open = false, hi_open = false;
  bool dots = false;   ///< written lo..hi (a count)
  bool whole = false;  ///< a whole number
  const char* note = "";
  bool any() const noexcept { return lo <= hi; }
  bool contains(double v) const noexcept;
  /// "in [0, 10] s", "> 0", "1..65535", with the note.
  std::string text(const char* unit) const;
};

/// One key of the table, as the docs show it.
struct ConfigKey {
  const char* key;       ///< dotted path: blend_time, drive.port, schedule[].t
  const char* type;      ///< number, integer, boolean, string, file, list, mapping
  const char* fallback;  ///< the default as written ("" when the key is required)
  ConfigRange range;     ///< numbers: checked, and the refusal names it
  const char* unit;
  const char* choices;  ///< strings: the values accepted
  const char* doc;
};
/// Every key, in the order they are read.
const std::vector<ConfigKey>& engine_config_keys();
/// The table as text (`--help-config`) or as the Markdown page (`--help-config=markdown`).
std::string engine_config_help(bool markdown);

}  // namespace densort
