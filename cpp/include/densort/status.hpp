// densort/status.hpp — the engine's status record: its one field list, the
// StatusSample it generates, and what each field is filled from.
//
// DENSORT_STATUS_FIELDS is the list, in the order of lcm_types/densort/status_t.lcm.
// From it come: StatusSample (the RT -> I/O record, below), its fill on the RT
// thread (fill_status, status.cpp), the outbox's status_t (io/outbox.cpp), and
// the numpy log of the in-process engine and of Simulation (cpp/bindings/).
// tests/python/test_status_fields.py holds it against status_t.lcm: every
// field, its type and its array size.
//
// Each entry is ORIGIN(name, lcm type, shape, source, doc):
//   CYCLE  in StatusSample and status_t: filled every cycle from `s`, the cycle's
//          StatusSources (below); `i` is the joint for a per-joint field.
//   LOCAL  in StatusSample only (the loop's timing; timing_t summarises it).
//   WIRE   in status_t only: set by the I/O thread as it publishes, from `w`,
//          the publisher's WireSources (below).
//   SEAL   the MAC over every byte before it (io/outbox.cpp).
// shape: S one value, J one per joint (kMaxJoints wide: status_t's [6];
// zero beyond the robot's joints), or the array size.
//
// A new field: one line here and the same field in status_t.lcm. Its source is
// an expression of `s` (add to StatusSources what it needs, or to CycleTally for
// a value the engine keeps itself). The line's place is its place in status_t.
#pragma once

#include <cstdint>
#include <vector>

#include "densort/types.hpp"

namespace densort {

struct CycleRecord;
struct DriveState;
struct DriveStats;

/// What the engine keeps itself and records every cycle.
struct CycleTally {
  std::int64_t utime = 0, cycle = 0;
  std::int64_t last_setpoint_seq = -1, last_command_seq = -1, last_gains_seq = -1, last_network_seq = -1;
  bool moving = false;
  std::int64_t lease_holder = 0;
  double lease_left_ms = 0.0;
  double compute_us = 0.0, wake_us = 0.0;  ///< the previous cycle's timing (Engine::set_timing)
};

/// A cycle's sources, `s` in the list: references into the engine, valid while it records.
struct StatusSources {
  const CycleTally& e;
  const CycleRecord& r;        ///< the control cycle's record (control_cycle.hpp)
  const DriveState& st;        ///< what the drive read this cycle (drive.hpp)
  const DriveStats& ds;        ///< the drive's link counters
  const VectorJ& target;       ///< the move's target [rad]
  const VectorJ& tau_per_amp;  ///< G Kt per joint [N m / A] (Table 6.1)
  bool motor_on;               ///< the supervisor lets the motors run
  std::int8_t controller, state, drive;
  std::int32_t fault_code;
  double move_duration;
  int n;  ///< joints in use: per-joint fields are zero beyond
};

/// The publisher's sources, `w` in the list (its values at publication).
struct WireSources {
  std::int8_t njoints;
  std::int32_t last_refusal;
  std::int64_t refusals, accepted, instance, engine_time_ms;
  bool authenticated;
};

// clang-format off
#define DENSORT_STATUS_FIELDS(CYCLE, LOCAL, WIRE, SEAL)                                                               \
  CYCLE(utime, int64_t, S, s.e.utime, "engine time [us]: CLOCK_REALTIME (wall) or cycle * dt (virtual)")              \
  CYCLE(cycle, int64_t, S, s.e.cycle, "RT cycle counter, +1 per cycle, from 0")                                       \
  WIRE(njoints, int8_t, S, w.njoints, "joints in use (6)")                                                           \
  CYCLE(q, double, J, s.r.q(i), "measured joint angles (quantised encoders) [rad]")                                  \
  CYCLE(qd, double, J, s.r.qd(i), "estimated joint velocity [rad/s]")                                                \
  CYCLE(q_ref, double, J, s.r.q_d(i), "reference position [rad]")                                                     \
  CYCLE(qd_ref, double, J, s.r.qd_d(i), "reference velocity [rad/s]")                                                 \
  CYCLE(qdd_ref, double, J, s.r.qdd_d(i), "reference acceleration [rad/s^2]")                                         \
  CYCLE(target, double, J, s.target(i), "current move target [rad]")                                                  \
  CYCLE(tau_cmd, double, J, s.motor_on ? s.r.tau_cmd(i) : 0.0, "commanded joint torque after limits [N m]")           \
  CYCLE(current_cmd, double, J, s.motor_on ? s.r.current_cmd(i) : 0.0, "commanded motor current [A] (tau = G Kt i)")  \
  CYCLE(e, double, J, s.r.ctrl.e(i), "tracking error q - q_ref [rad]")                                                \
  CYCLE(Y, double, J, s.r.ctrl.Y(i), "sliding variable Y = F [eps; e; ed] (0 without VS)")                            \
  CYCLE(controller, int8_t, S, s.controller, "the active law (registry id: 1 CT .. 6 PD + gravity)")                  \
  CYCLE(state, int8_t, S, s.state, "supervisor: 1 HOLDING, 2 TRACKING, 3 PAUSED, 4 FAULT, 5 ESTOP")                   \
  CYCLE(fault_code, int32_t, S, s.fault_code, "why FAULT / ESTOP (0 none), densort/supervisor.hpp")                   \
  WIRE(last_refusal, int32_t, S, w.last_refusal, "reason code of the latest refused message (0 none)")              \
  WIRE(refusals, int64_t, S, w.refusals, "refused messages so far")                                                  \
  WIRE(accepted, int64_t, S, w.accepted, "accepted messages so far")                                                 \
  CYCLE(last_setpoint_seq, int64_t, S, s.e.last_setpoint_seq, "seq of the last setpoint applied in the loop (-1)")    \
  CYCLE(last_command_seq, int64_t, S, s.e.last_command_seq, "seq of the last command applied in the loop (-1)")       \
  CYCLE(last_gains_seq, int64_t, S, s.e.last_gains_seq, "seq of the last gains applied in the loop (-1)")             \
  CYCLE(last_network_seq, int64_t, S, s.e.last_network_seq, "seq of the last network swapped in (-1 none)")           \
  CYCLE(moving, boolean, S, s.e.moving, "a move (or an excitation) is in progress")                                   \
  CYCLE(saturated, boolean, S, s.r.saturated, "some joint is at its torque limit this cycle")                         \
  CYCLE(blending, boolean, S, s.r.blending, "a controller / gains switch is being faded in")                          \
  CYCLE(drive, int8_t, S, s.drive, "1 sim (in-process plant), 2 RC7M current stream, 3 b-CAP slave mode")             \
  CYCLE(drive_fresh, boolean, S, s.st.fresh, "a fresh state came from the drive this cycle")                          \
  CYCLE(drive_rtt_us, double, S, s.ds.rtt_us, "last round trip: command -> the state answering it [us] (-1 none)")    \
  CYCLE(drive_misses, int32_t, S, s.ds.consecutive_misses, "consecutive cycles without a fresh state")                \
  CYCLE(drive_missed, int64_t, S, s.ds.missed, "cycles without a fresh state in time (2 periods), total")             \
  CYCLE(drive_lost, int64_t, S, s.ds.lost, "state frames never received (gaps in the sequence numbers)")              \
  CYCLE(drive_received, int64_t, S, s.ds.received, "valid state frames / replies received")                           \
  CYCLE(drive_rejected, int64_t, S, s.ds.rejected, "frames refused: corrupt, stale, duplicate, out of order")         \
  CYCLE(drive_resends, int64_t, S, s.ds.resends, "b-CAP: slvMove resent after E_BUF_FULL")                            \
  CYCLE(drive_error, int64_t, S, s.st.error, "the drive's error code (b-CAP HRESULT, RC7M error word; 0 none)")       \
  CYCLE(current_measured, boolean, S, s.st.current_measured, "current_meas is measured by the drive")                 \
  CYCLE(current_meas, double, J, s.st.current_measured ? s.st.current(i) : 0.0, "measured motor current [A]")         \
  CYCLE(tau_meas, double, J, s.st.current_measured ? s.tau_per_amp(i) * s.st.current(i) : 0.0,                        \
        "measured joint torque G Kt i [N m] from current_meas (Table 6.1)")                                           \
  CYCLE(joint_status, int32_t, J, s.st.joint_status[i], "per-joint status word: bit0 motor on, bit1 saturated, bit2 fault") \
  CYCLE(joint_error, int32_t, J, s.st.joint_error[i], "per-joint error code (0 none)")                                \
  CYCLE(drive_slave_misses, int64_t, S, s.ds.slave_misses, "b-CAP: controller slave cycles without a reply")          \
  CYCLE(drive_foreign, int64_t, S, s.ds.foreign, "frames / replies that answer no request of this engine")            \
  CYCLE(drive_stamp_us, int64_t, S, s.st.stamp_us, "the drive's own clock at its newest sample [us]; -1 none")        \
  WIRE(instance, int64_t, S, w.instance, "this engine instance: a random 63-bit id drawn at start")                  \
  WIRE(engine_time_ms, int64_t, S, w.engine_time_ms, "the engine's monotonic clock [ms] (clients echo it)")          \
  CYCLE(lease_holder, int64_t, S, s.e.lease_holder, "client_id holding the command lease (0 none)")                   \
  CYCLE(lease_left_ms, double, S, s.e.lease_left_ms, "until the lease expires without renewal [ms] (0 none)")         \
  WIRE(authenticated, boolean, S, w.authenticated, "false: the engine runs --insecure (no MAC is checked)")          \
  CYCLE(move_duration, double, S, s.move_duration, "planned duration of the current move [s]")                        \
  SEAL(mac, byte, 32, 0, "HMAC-SHA-256 under the key over \"DENSORT_STATUS\\0\" + every byte before mac")             \
  LOCAL(compute_us, double, S, s.e.compute_us, "the previous cycle's compute time [us] (timing_t)")                   \
  LOCAL(wake_us, double, S, s.e.wake_us, "the previous cycle's wake-up lateness [us] (timing_t)")
// clang-format on

// The C++ type of a status_t type, and the array of a shape.
#define DENSORT_STATUS_CTYPE_int64_t std::int64_t
#define DENSORT_STATUS_CTYPE_int32_t std::int32_t
#define DENSORT_STATUS_CTYPE_int8_t std::int8_t
#define DENSORT_STATUS_CTYPE_double double
#define DENSORT_STATUS_CTYPE_boolean bool
#define DENSORT_STATUS_CTYPE_byte std::uint8_t
#define DENSORT_STATUS_CTYPE(type) DENSORT_STATUS_CTYPE_##type
#define DENSORT_STATUS_DIM_S
#define DENSORT_STATUS_DIM_J [kMaxJoints]
#define DENSORT_STATUS_DIM_32 [32]
#define DENSORT_STATUS_DIM(shape) DENSORT_STATUS_DIM_##shape
#define DENSORT_STATUS_COUNT_S 1
#define DENSORT_STATUS_COUNT_J kMaxJoints
#define DENSORT_STATUS_COUNT_32 32
#define DENSORT_STATUS_COUNT(shape) DENSORT_STATUS_COUNT_##shape
#define DENSORT_STATUS_NONE(name, type, shape, source, doc)
#define DENSORT_STATUS_MEMBER(name, type, shape, source, doc) DENSORT_STATUS_CTYPE(type) name DENSORT_STATUS_DIM(shape);

/// One cycle's status: the CYCLE and LOCAL fields of the list (trivially
/// copyable; the RT -> I/O ring carries it).
struct StatusSample {
  DENSORT_STATUS_FIELDS(DENSORT_STATUS_MEMBER, DENSORT_STATUS_MEMBER, DENSORT_STATUS_NONE, DENSORT_STATUS_NONE)
};

/// The WIRE fields: what the publisher adds to a sample (io/outbox.cpp; the
/// in-process engine's log adds the same).
struct StatusWire {
  DENSORT_STATUS_FIELDS(DENSORT_STATUS_NONE, DENSORT_STATUS_NONE, DENSORT_STATUS_MEMBER, DENSORT_STATUS_NONE)
};

/// What a field is, for tables, the bindings and the check against status_t.lcm.
struct StatusFieldInfo {
  const char* name;
  const char* lcm_type;  ///< int64_t, int32_t, int8_t, double, boolean, byte
  int count;             ///< 1, kMaxJoints (per joint) or the array size
  bool per_joint;
  const char* origin;  ///< "cycle", "local", "wire" or "seal"
  const char* doc;
};
/// Every field of the list, in its order.
const std::vector<StatusFieldInfo>& status_fields();

/// The CYCLE and LOCAL fields from a cycle's sources. RT-safe.
void fill_status(const StatusSources& s, StatusSample& out) noexcept;
/// The WIRE fields from the publisher's sources. RT-safe.
void fill_wire(const WireSources& w, StatusWire& out) noexcept;

}  // namespace densort
