// The supervisor's state table (docs/engine.md, "Supervisor") walked
// transition by transition, and the engine-level safety rules: the first cause
// is kept, a signal's stop is final, a fault ends the move, the following
// error faults, gains are bounded and cannot overflow the Routh check, and a
// switch away from the VS law during a move does not fault.
#include <gtest/gtest.h>

#include <cmath>
#include <memory>

#include "densort/engine.hpp"
#include "densort/supervisor.hpp"

using namespace densort;

namespace {

constexpr double kDeg = M_PI / 180.0;

EngineConfig thesis() { return load_engine_config(std::string(DENSORT_DATA_DIR) + "/engine/thesis.yaml"); }

Supervisor sup6() {
  SupervisorLimits l{VectorJ::Constant(6, -1.0), VectorJ::Constant(6, 1.0), VectorJ::Constant(6, 2.0), 0.035, 1.2,
                     VectorJ::Constant(6, 0.1)};
  return Supervisor(l);
}

const VectorJ Z = VectorJ::Zero(6);

void run(Engine& e, int cycles, StatusSample* last = nullptr, int* k0 = nullptr) {
  static int k = 0;
  StatusSample s;
  for (int i = 0; i < cycles; ++i, ++k) {
    e.step(k * 1e-3, k);
    while (e.pop_status(s))
      if (last) *last = s;
  }
  if (k0) *k0 = k;
}

}  // namespace

TEST(Supervisor, EveryTransitionOfTheStateTable) {
  using S = SupervisorState;
  // HOLDING -> TRACKING -> HOLDING
  Supervisor s = sup6();
  EXPECT_EQ(s.state(), S::kHolding);
  EXPECT_TRUE(s.accepts_setpoints());
  s.set_tracking(true);
  EXPECT_EQ(s.state(), S::kTracking);
  s.set_tracking(false);
  EXPECT_EQ(s.state(), S::kHolding);
  // HOLDING/TRACKING -> PAUSED -> (RESUME) TRACKING or HOLDING; setpoints refused while PAUSED
  for (bool moving : {false, true}) {
    s.set_tracking(moving);
    s.pause();
    EXPECT_EQ(s.state(), S::kPaused);
    EXPECT_FALSE(s.accepts_setpoints());
    s.set_tracking(true);  // a move running out while paused does not leave PAUSED
    EXPECT_EQ(s.state(), S::kPaused);
    s.resume(moving);
    EXPECT_EQ(s.state(), moving ? S::kTracking : S::kHolding);
  }
  // any check failure from HOLDING, TRACKING, PAUSED -> FAULT with its reason
  struct Case {
    VectorJ q, qd, q_ref, tau;
    bool drive;
    Reason want;
  };
  VectorJ far = Z, fast = Z, nan = Z, lag = Z;
  far(0) = 1.1;
  fast(1) = 2.5;
  nan(2) = NAN;
  lag(3) = 0.2;
  const Case cases[] = {{Z, Z, Z, Z, true, Reason::kDriveFault},        {nan, Z, Z, Z, false, Reason::kNonFiniteState},
                        {Z, Z, Z, nan, false, Reason::kNonFiniteState}, {far, Z, far, Z, false, Reason::kJointLimit},
                        {Z, fast, Z, Z, false, Reason::kVelocityLimit}, {lag, Z, Z, Z, false, Reason::kFollowingError}};
  for (const Case& c : cases)
    for (int from = 0; from < 3; ++from) {
      Supervisor t = sup6();
      if (from == 1) t.set_tracking(true);
      if (from == 2) t.pause();
      EXPECT_FALSE(t.check(c.q, c.qd, c.q_ref, c.tau, c.drive));
      EXPECT_EQ(t.state(), S::kFault);
      EXPECT_EQ(t.fault(), c.want);
      EXPECT_FALSE(t.motor_on());
      // FAULT stays FAULT: a second failure keeps the first cause, tracking and pause do nothing
      t.trip(Reason::kDriveLinkLost);
      t.set_tracking(true);
      t.pause();
      t.resume(true);
      EXPECT_EQ(t.state(), S::kFault);
      EXPECT_EQ(t.fault(), c.want);
      EXPECT_FALSE(t.accepts_setpoints());
      // ESTOP from FAULT keeps the first cause
      t.estop();
      EXPECT_EQ(t.state(), S::kEstop);
      EXPECT_EQ(t.fault(), c.want);
      // RESET leaves it
      EXPECT_EQ(t.reset(), Reason::kNone);
      EXPECT_EQ(t.state(), S::kHolding);
      EXPECT_EQ(t.fault(), Reason::kNone);
    }
  // ESTOP from each unlatched state, and ESTOP twice
  for (int from = 0; from < 3; ++from) {
    Supervisor t = sup6();
    if (from == 1) t.set_tracking(true);
    if (from == 2) t.pause();
    t.estop();
    t.estop();
    EXPECT_EQ(t.state(), S::kEstop);
    EXPECT_EQ(t.fault(), Reason::kEstopCommand);
    t.trip(Reason::kJointLimit);  // a fault in ESTOP changes nothing
    EXPECT_EQ(t.state(), S::kEstop);
    EXPECT_EQ(t.fault(), Reason::kEstopCommand);
    EXPECT_EQ(t.reset(), Reason::kNone);
    EXPECT_EQ(t.state(), S::kHolding);
  }
  // RESET when not latched is refused and changes nothing
  Supervisor u = sup6();
  u.set_tracking(true);
  EXPECT_EQ(u.reset(), Reason::kNotAllowedNow);
  EXPECT_EQ(u.state(), S::kTracking);
  // shutdown: FAULT 25, final; RESET refused; an earlier latch keeps its cause and becomes final
  Supervisor v = sup6();
  v.shutdown();
  EXPECT_EQ(v.state(), S::kFault);
  EXPECT_EQ(v.fault(), Reason::kSignal);
  EXPECT_EQ(v.reset(), Reason::kShuttingDown);
  EXPECT_EQ(v.state(), S::kFault);
  Supervisor w = sup6();
  w.estop();
  w.shutdown();
  EXPECT_EQ(w.state(), S::kEstop);
  EXPECT_EQ(w.fault(), Reason::kEstopCommand);
  EXPECT_EQ(w.reset(), Reason::kShuttingDown);
}

TEST(Safety, EstopKeepsTheFirstFaultAndFaultEndsTheMove) {
  EngineConfig cfg = thesis();
  cfg.following_error = VectorJ::Constant(6, 0.5 * kDeg);  // trips as soon as the move starts
  Engine eng(cfg);
  double q1[6] = {0.5, 0.5, 2.2, 0.5, 0.5, 0.5};
  ASSERT_EQ(eng.submit_setpoint(1, q1, 6, 2.0), Reason::kNone);
  StatusSample s;
  run(eng, 600, &s);
  ASSERT_EQ(s.state, static_cast<int>(SupervisorState::kFault));
  EXPECT_EQ(s.fault_code, static_cast<int>(Reason::kFollowingError));
  EXPECT_FALSE(s.moving);                                 // the move ended with the fault
  ASSERT_EQ(eng.submit_command(2, 4, 0), Reason::kNone);  // ESTOP
  run(eng, 2, &s);
  EXPECT_EQ(s.state, static_cast<int>(SupervisorState::kEstop));
  EXPECT_EQ(s.fault_code, static_cast<int>(Reason::kFollowingError));  // the first cause
  for (int i = 0; i < 6; ++i) EXPECT_EQ(s.tau_cmd[i], 0.0);
}

TEST(Safety, ASignalsStopIsFinal) {
  Engine eng(thesis());
  StatusSample s;
  run(eng, 5, &s);
  eng.request_stop();
  run(eng, 2, &s);
  ASSERT_EQ(s.fault_code, static_cast<int>(Reason::kSignal));
  ASSERT_EQ(eng.submit_command(1, 5, 0), Reason::kNone);  // RESET: accepted by the I/O side ...
  run(eng, 3, &s);
  EXPECT_EQ(s.state, static_cast<int>(SupervisorState::kFault));  // ... refused by the loop: the stop is final
  EXPECT_EQ(s.fault_code, static_cast<int>(Reason::kSignal));
  EXPECT_EQ(eng.last_refusal(), Reason::kShuttingDown);
}

TEST(Safety, ZeroGainsSagIntoTheFollowingErrorFault) {
  // The measured case: gains of zero (with force) after RESET let the arm sag
  // 74.5 deg while HOLDING with no fault. Force must be allowed by the config,
  // and the following-error limit (10 deg) then stops the arm.
  EngineConfig cfg = thesis();
  cfg.following_error = VectorJ::Constant(6, 10 * kDeg);
  PidGains zero{VectorJ::Zero(6), VectorJ::Zero(6), VectorJ::Zero(6)};
  VsGains vs = VsGains::thesis();
  EXPECT_EQ(std::make_unique<Engine>(cfg)->submit_gains(1, zero, vs, true),
            Reason::kForceNotPermitted);  // off by default
  cfg.allow_force = true;
  Engine eng(cfg);
  ASSERT_EQ(eng.submit_gains(1, zero, vs, true), Reason::kNone);
  StatusSample s;
  run(eng, 3000, &s);
  EXPECT_EQ(s.state, static_cast<int>(SupervisorState::kFault));
  EXPECT_EQ(s.fault_code, static_cast<int>(Reason::kFollowingError));
  double worst = 0;
  for (int i = 0; i < 6; ++i) worst = std::max(worst, std::abs(s.q[i] - s.q_ref[i]));
  EXPECT_LT(worst, 15 * kDeg);  // stopped near the limit, not 74.5 deg away
}

TEST(Safety, GainsAreBoundedAndTheRouthCheckCannotOverflow) {
  Engine eng(thesis());
  const VsGains vs = VsGains::thesis();
  auto pid = [](double kp, double kv, double ki) {
    return PidGains{VectorJ::Constant(6, kp), VectorJ::Constant(6, kv), VectorJ::Constant(6, ki)};
  };
  EXPECT_EQ(eng.submit_gains(1, pid(1.7e308, 1.7e308, 4), vs, false), Reason::kBadGains);  // kp kv overflows to inf
  EXPECT_EQ(eng.submit_gains(2, pid(1e6, 1e4, 4), vs, false), Reason::kBadGains);          // beyond the bounds
  EXPECT_EQ(eng.submit_gains(3, pid(-80, 80, 4), vs, false), Reason::kBadGains);           // Routh
  EXPECT_EQ(eng.submit_gains(4, pid(-80, 80, 4), vs, true), Reason::kForceNotPermitted);
  EXPECT_EQ(eng.submit_gains(5, pid(80, 80, 4), vs, false), Reason::kNone);
  VsGains big = vs;
  big.beta(3) = 1e3;  // beyond joint 4's torque limit (16.8 N m)
  EXPECT_EQ(eng.submit_gains(6, pid(80, 80, 4), big, false), Reason::kBadGains);
  big = vs;
  big.alpha(0) = 1e6;
  EXPECT_EQ(eng.submit_gains(7, pid(80, 80, 4), big, false), Reason::kBadGains);
  // exactly representable Routh boundary: kp kv == ki is refused, just above is accepted
  EXPECT_EQ(eng.submit_gains(8, pid(2, 2, 4), vs, false), Reason::kBadGains);
  EXPECT_EQ(eng.submit_gains(9, pid(2, 2.5, 4), vs, false), Reason::kNone);
}

TEST(Safety, NonFiniteTorqueIsFault22NotADriveFault) {
  // A model giving NaN torque (gains huge enough to overflow the law): the
  // loop's own non-finite output is fault 22.
  EngineConfig cfg = thesis();
  cfg.allow_force = true;
  cfg.gain_limits.kp_max = cfg.gain_limits.kv_max = cfg.gain_limits.ki_max = 1e308;
  Engine eng(cfg);
  PidGains huge{VectorJ::Constant(6, 1e308), VectorJ::Constant(6, 1e308), VectorJ::Constant(6, 1e308)};
  ASSERT_EQ(eng.submit_gains(1, huge, VsGains::thesis(), true), Reason::kNone);
  double q1[6] = {0.5, 0.5, 2.2, 0.5, 0.5, 0.5};
  ASSERT_EQ(eng.submit_setpoint(2, q1, 6, 2.0), Reason::kNone);
  StatusSample s;
  run(eng, 400, &s);
  EXPECT_EQ(s.state, static_cast<int>(SupervisorState::kFault));
  EXPECT_EQ(s.fault_code, static_cast<int>(Reason::kNonFiniteState));
}

TEST(Safety, SwitchingAwayFromTheVsLawDuringAMoveDoesNotFault) {
  // The measured case: CT + PID + VS -> CT + PID (or CT) mid-move faulted with
  // 21 on joint 5 in 10 of 10 tries; the old blend froze one chattering VS
  // sample into a constant offset. Ten switch instants in each direction.
  // Both VS laws: the dissertation's (torque injection, the pure-sign term of
  // App. E that chatters: the measured case) and the certified default.
  for (const char* gains : {"gains/thesis.yaml", "gains/certified.yaml"})
    for (int trial = 0; trial < 10; ++trial)
      for (int to : {2, 1}) {
        EngineConfig cfg = thesis();
        bool force = false;
        load_gains_file(std::string(DENSORT_DATA_DIR) + "/" + gains, 6, cfg.pid, cfg.vs, force);
        cfg.controller = ControllerKind::kCtPidVs;
        Engine eng(cfg);
        double q1[6] = {45 * kDeg, 45 * kDeg, 135 * kDeg, 45 * kDeg, 45 * kDeg, 45 * kDeg};
        ASSERT_EQ(eng.submit_setpoint(1, q1, 6, 2.0), Reason::kNone);
        StatusSample s;
        run(eng, 200 + 150 * trial, &s);
        ASSERT_EQ(eng.submit_command(2, 1, to), Reason::kNone);
        // CT + PID: through the end of the move and a second; CT (open loop on a
        // 20 % wrong model) drifts by design: through the blend and 0.3 s
        const int cycles = to == 2 ? 2000 - 150 * trial + 1000 : 500;
        bool fault = false;
        int code = 0;
        for (int k = 0; k < cycles && !fault; ++k) {
          run(eng, 1, &s);
          fault = s.state == static_cast<int>(SupervisorState::kFault);
          code = s.fault_code;
        }
        EXPECT_FALSE(fault) << gains << ": switch to " << to << " at cycle " << 200 + 150 * trial << ": fault " << code;
        EXPECT_EQ(s.controller, to);
        // and back to the VS law
        if (to == 2) {
          ASSERT_EQ(eng.submit_command(3, 1, 3), Reason::kNone);
          for (int k = 0; k < 600 && !fault; ++k) {
            run(eng, 1, &s);
            fault = s.state == static_cast<int>(SupervisorState::kFault);
          }
          EXPECT_FALSE(fault) << "back to CT + PID + VS: fault " << s.fault_code;
        }
      }
}

TEST(Safety, SetpointsAreTimeScaledThroughTheEngine) {
  auto e1 = std::make_unique<Engine>(thesis());
  Engine& eng = *e1;
  double q1[6] = {160 * kDeg, 0, 90 * kDeg, 0, 0, 0};
  ASSERT_EQ(eng.submit_setpoint(1, q1, 6, 5e-324), Reason::kNone);
  StatusSample s;
  double vmax = 0;
  for (int k = 0; k < 3000; ++k) {
    run(eng, 1, &s);
    vmax = std::max(vmax, std::abs(s.qd_ref[0]));
  }
  EXPECT_LE(vmax, 0.9 * 250 * kDeg * (1 + 1e-9));
  EXPECT_NE(s.state, static_cast<int>(SupervisorState::kFault));
  // the refuse policy refuses it with its reason
  EngineConfig cfg = thesis();
  cfg.setpoint_policy = TimeScaling::kRefuse;
  auto e2 = std::make_unique<Engine>(cfg);  // (an Engine holds an 8192-sample ring: not two on the stack)
  ASSERT_EQ(e2->submit_setpoint(1, q1, 6, 1e-3), Reason::kNone);  // valid for the I/O side ...
  run(*e2, 2, &s);
  EXPECT_EQ(e2->last_refusal(), Reason::kBeyondMotionLimits);  // ... refused by the planner
  EXPECT_FALSE(s.moving);
}
