// The 1 kHz path allocates nothing: ControlCycle (estimator, trajectory,
// controller, limits) and SimDrive (plant, RK4) under the counting allocator.
#include <gtest/gtest.h>

#include <unistd.h>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <mutex>

#include <vector>

#include "alloc_counter.hpp"
#include "densort/control_cycle.hpp"
#include "densort/registry.hpp"
#include "densort/scenario.hpp"

using namespace densort;

TEST(RealTime, ControlCycleAndSimDriveAllocateNothing) {
  const Scenario s = load_scenario(std::string(DENSORT_DATA_DIR) + "/scenarios/thesis.yaml");
  VsGains certified = VsGains::thesis();  // the VS term inside M_hat (docs/lmi.md)
  certified.injection = VsInjection::kModel;
  certified.beta = VectorJ::Constant(6, 100.0);
  certified.boundary_layer = 0.2;
  for (int run = 0; run < 4; ++run) {
    const ControllerKind kind = run == 0   ? ControllerKind::kComputedTorque
                                : run == 1 ? ControllerKind::kCtPid
                                           : ControllerKind::kCtPidVs;
    const VsGains vs = run == 3 ? certified : VsGains::thesis();
    Plant plant(s.plant, s.payload, s.substeps);
    SimDrive drive(plant, s.dt, true);
    drive.activate(0);
    auto model = std::make_shared<RigidBodyInverseModel>(s.model);
    ControlCycle cycle(s.plant, make_controller(kind, LawArgs{model, PidGains::thesis(6), vs}), s.dt,
                       s.velocity_cutoff_hz, s.velocity_order);
    VectorJ q0(6);
    q0 << 0, 0, M_PI / 2, 0, 0, 0;
    plant.reset(q0, VectorJ::Zero(6));
    DriveState st(6);
    DriveCommand cmd(6);
    drive.read(st);
    cycle.reset(st.q, q0);
    VectorJ q1 = q0 + VectorJ::Constant(6, M_PI / 4);
    test::AllocationCounter c;
    for (int k = 0; k < 2000; ++k) {
      if (k == 100) ASSERT_EQ(cycle.set_target(q1, 1.0), TargetError::kNone);
      if (k == 600) ASSERT_EQ(cycle.set_target(q0, 1.0), TargetError::kNone);  // mid-move retarget
      drive.read(st);
      cycle.step(st, cmd);
      ASSERT_EQ(drive.write(cmd), DriveResult::kOk);
    }
    EXPECT_EQ(c.count(), 0) << to_string(kind) << " " << to_string(vs.injection);
    EXPECT_FALSE(cycle.record().fault);
  }
}

// A drive that is the clock (the RC7M stream side): a cycle without a fresh
// state does not advance the reference; each fresh sample advances it one period.
TEST(ControlCycle, ReferenceFollowsTheDrivesClock) {
  const Scenario s = load_scenario(std::string(DENSORT_DATA_DIR) + "/scenarios/thesis.yaml");
  auto model = std::make_shared<RigidBodyInverseModel>(s.model);
  auto make = [&] {
    return std::make_unique<ControlCycle>(
        s.plant, make_controller(ControllerKind::kCtPid, LawArgs{model, PidGains::thesis(6), VsGains::thesis()}), s.dt,
        s.velocity_cutoff_hz);
  };
  auto per_period = make(), clocked = make(), legacy = make();
  clocked->follow_drive_clock(true);
  VectorJ q0 = VectorJ::Constant(6, 0.2), q1 = VectorJ::Constant(6, 0.6);
  for (auto* c : {per_period.get(), clocked.get(), legacy.get()}) {
    c->reset(q0, q0);
    ASSERT_EQ(c->set_target(q1, 1.0), TargetError::kNone);
  }
  DriveState fresh(6), miss(6), late(6);
  DriveCommand cmd(6), cmd_legacy(6);
  fresh.q = miss.q = late.q = q0;
  miss.fresh = false;
  late.age = 3;  // after 2 lost frames
  // clocked: 10 fresh, 5 misses, 1 fresh, 1 fresh of age 3, 2 fresh = 14 fresh samples in 19 cycles
  for (int k = 0; k < 14; ++k) per_period->step(fresh, cmd);
  std::vector<const DriveState*> seq;
  for (int k = 0; k < 10; ++k) seq.push_back(&fresh);
  for (int k = 0; k < 5; ++k) seq.push_back(&miss);
  for (const DriveState* st : {&fresh, &late, &fresh, &fresh}) seq.push_back(st);
  ASSERT_EQ(seq.size(), 19u);
  for (const DriveState* st : seq) {
    clocked->step(*st, cmd);
    legacy->step(*st, cmd_legacy);
  }
  EXPECT_GT((per_period->record().q_d - q0).cwiseAbs().maxCoeff(), 1e-6) << "the move has begun";
  EXPECT_LT((clocked->record().q_d - per_period->record().q_d).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LT((clocked->record().qd_d - per_period->record().qd_d).cwiseAbs().maxCoeff(), 1e-9);
  // one period per cycle instead (not following the drive): 19 periods, 5 ahead
  EXPECT_GT((legacy->record().q_d - per_period->record().q_d).cwiseAbs().maxCoeff(), 1e-6);
  // a miss holds the reference and the command
  const VectorJ qd_before = clocked->record().q_d;
  const VectorJ i_before = cmd.tau;
  clocked->step(miss, cmd);
  EXPECT_EQ(clocked->record().q_d, qd_before);
  EXPECT_EQ(cmd.tau, i_before);
}

TEST(ControlCycle, VelocityStepIsTheDrivesStampedTimeWhereItHasOne) {
  // An RC8's samples every 8 engine periods (age 8, h = 8 ms), but 16 ms apart on the
  // controller's clock (the engine's host lost 8 periods): the arm moved 16 ms worth. Over
  // the stamps the velocity is the arm's; over the engine's periods it reads twice that. A
  // stamp step outside [h/3, 3h] (a broken or hostile clock, or a repeated stamp) is not used.
  const Scenario s = load_scenario(std::string(DENSORT_DATA_DIR) + "/scenarios/thesis.yaml");
  auto model = std::make_shared<RigidBodyInverseModel>(s.model);
  auto make = [&] {
    auto c = std::make_unique<ControlCycle>(
        s.plant, make_controller(ControllerKind::kCtPid, LawArgs{model, PidGains::thesis(6), VsGains::thesis()}), s.dt,
        s.velocity_cutoff_hz);
    c->follow_drive_clock(true);
    c->reset(VectorJ::Zero(6), VectorJ::Zero(6));
    return c;
  };
  const double v = 0.5;  // [rad/s] every joint
  auto run = [&](std::int64_t stamp_step_us, bool stamped) {
    auto c = make();
    DriveState st(6);
    DriveCommand cmd(6);
    st.age = 8;
    for (int k = 1; k <= 60; ++k) {
      st.stamp_us = stamped ? 1000000 + k * stamp_step_us : -1;
      st.q = VectorJ::Constant(6, v * k * 16e-3);  // the arm: 16 ms of motion per sample
      c->step(st, cmd);
    }
    return c->record().qd(0);
  };
  EXPECT_NEAR(run(16000, true), v, 1e-3 * v) << "over the controller's stamps";
  EXPECT_NEAR(run(16000, false), 2 * v, 2e-3 * v) << "no stamps: the engine's periods";
  EXPECT_NEAR(run(24000, true), v * 16.0 / 24.0, 1e-3 * v) << "3h: used";
  EXPECT_NEAR(run(25000, true), 2 * v, 2e-3 * v) << "beyond 3h: the periods";
  EXPECT_NEAR(run(3000, true), v * 16.0 / 3.0, 1e-2 * v) << "above h/3: used";
  EXPECT_NEAR(run(2000, true), 2 * v, 2e-3 * v) << "below h/3: the periods";
  EXPECT_NEAR(run(0, true), 2 * v, 2e-3 * v) << "a repeated stamp: the periods";
}

TEST(Safety, NonFiniteMeasurementGivesFaultAndZeroCurrent) {
  const Scenario s = load_scenario(std::string(DENSORT_DATA_DIR) + "/scenarios/thesis.yaml");
  auto model = std::make_shared<RigidBodyInverseModel>(s.model);
  ControlCycle cycle(s.plant,
                     make_controller(ControllerKind::kCtPid, LawArgs{model, PidGains::thesis(6), VsGains::thesis()}),
                     s.dt, s.velocity_cutoff_hz);
  VectorJ q0 = VectorJ::Constant(6, 0.5);
  cycle.reset(q0, q0);
  DriveState st(6);
  DriveCommand cmd(6);
  st.q = q0;
  st.q(2) = std::nan("");
  cycle.step(st, cmd);
  EXPECT_TRUE(cycle.record().fault);
  EXPECT_FALSE(cmd.motor_on);
  EXPECT_TRUE(cmd.tau.isZero());
}

TEST(Safety, PlantGoingNonFiniteFaultsAndKeepsItsLastFiniteState) {
  const Scenario s = load_scenario(std::string(DENSORT_DATA_DIR) + "/scenarios/thesis.yaml");
  Plant plant(s.plant, s.payload, s.substeps);
  VectorJ q0 = VectorJ::Constant(6, 0.5);
  q0(2) = 1.5;
  plant.reset(q0, VectorJ::Zero(6));
  ASSERT_TRUE(plant.step(VectorJ::Zero(6), 1e-3));
  const VectorJ q_before = plant.q();
  // A torque so large the integration overflows to inf within the step.
  EXPECT_FALSE(plant.step(VectorJ::Constant(6, 1e306), 1e-3));
  EXPECT_TRUE(plant.faulted());
  EXPECT_TRUE(plant.q().allFinite());
  EXPECT_EQ(plant.q(), q_before);
  // Latched: later steps refuse too, and the SimDrive reports the fault in its status.
  EXPECT_FALSE(plant.step(VectorJ::Zero(6), 1e-3));
  SimDrive drive(plant, 1e-3, true);
  drive.activate(0);
  DriveState st(6);
  drive.read(st);
  EXPECT_TRUE(st.status & kStatusFault);
  EXPECT_TRUE(st.q.allFinite());
  // NaN torque is refused the same way.
  Plant p2(s.plant, s.payload, s.substeps);
  p2.reset(q0, VectorJ::Zero(6));
  EXPECT_FALSE(p2.step(VectorJ::Constant(6, std::nan("")), 1e-3));
  EXPECT_TRUE(p2.faulted());
}

// ---------------------------------------------------------------- the engine's RT path
#include <dlfcn.h>
#include <pthread.h>

#include "densort/engine.hpp"

namespace densort::test {
std::atomic<long> g_lock_count{0};
}
namespace {
using LockFn = int (*)(pthread_mutex_t*);
LockFn real_lock() {
  static LockFn f = reinterpret_cast<LockFn>(dlsym(RTLD_NEXT, "pthread_mutex_lock"));
  return f;
}
[[maybe_unused]] const LockFn g_resolved = real_lock();  // resolve before any test arms the counters
}  // namespace
extern "C" int pthread_mutex_lock(pthread_mutex_t* m) {
  if (densort::test::g_alloc_armed.load(std::memory_order_relaxed)) densort::test::g_lock_count.fetch_add(1);
  return real_lock()(m);
}

// "Logs nothing": count every way output reaches stdout / stderr / syslog while
// armed — stdio (buffered or not) and the write() they end in.
namespace densort::test {
std::atomic<long> g_log_count{0};
}
namespace {
template <class F>
F real(const char* name) {
  return reinterpret_cast<F>(dlsym(RTLD_NEXT, name));
}
using WriteFn = ssize_t (*)(int, const void*, size_t);
using FwriteFn = size_t (*)(const void*, size_t, size_t, FILE*);
using VfprintfFn = int (*)(FILE*, const char*, va_list);
using FputsFn = int (*)(const char*, FILE*);
using PutsFn = int (*)(const char*);
[[maybe_unused]] const WriteFn g_write = real<WriteFn>("write");
[[maybe_unused]] const FwriteFn g_fwrite = real<FwriteFn>("fwrite");
[[maybe_unused]] const VfprintfFn g_vfprintf = real<VfprintfFn>("vfprintf");
[[maybe_unused]] const FputsFn g_fputs = real<FputsFn>("fputs");
[[maybe_unused]] const PutsFn g_puts = real<PutsFn>("puts");
void count_log() {
  if (densort::test::g_alloc_armed.load(std::memory_order_relaxed)) densort::test::g_log_count.fetch_add(1);
}
}  // namespace
extern "C" ssize_t write(int fd, const void* b, size_t n) {
  if (fd == 1 || fd == 2) count_log();
  return g_write(fd, b, n);
}
extern "C" size_t fwrite(const void* p, size_t s, size_t n, FILE* f) {
  if (f == stdout || f == stderr) count_log();
  return g_fwrite(p, s, n, f);
}
extern "C" int vfprintf(FILE* f, const char* fmt, va_list ap) {
  count_log();
  return g_vfprintf(f, fmt, ap);
}
extern "C" int fprintf(FILE* f, const char* fmt, ...) {
  count_log();
  va_list ap;
  va_start(ap, fmt);
  const int r = g_vfprintf(f, fmt, ap);
  va_end(ap);
  return r;
}
extern "C" int printf(const char* fmt, ...) {
  count_log();
  va_list ap;
  va_start(ap, fmt);
  const int r = g_vfprintf(stdout, fmt, ap);
  va_end(ap);
  return r;
}
extern "C" int fputs(const char* s, FILE* f) {
  if (f == stdout || f == stderr) count_log();
  return g_fputs(s, f);
}
extern "C" int puts(const char* s) {
  count_log();
  return g_puts(s);
}
extern "C" void syslog(int, const char*, ...) { count_log(); }

TEST(RealTime, EngineStepAllocatesAndLocksNothing) {
  EngineConfig cfg = load_engine_config(std::string(DENSORT_DATA_DIR) + "/engine/thesis.yaml");
  Engine eng(cfg);
  const int n = eng.dof();
  double q1[6] = {0.2, 0.2, 1.8, 0.2, 0.2, 0.2};
  // Hand-offs queued before arming (the I/O side may allocate; the RT side may not).
  ASSERT_EQ(eng.submit_setpoint(1, q1, n, 0.5), Reason::kNone);
  ASSERT_EQ(eng.submit_command(2, 1, 3), Reason::kNone);  // switch to CT+PID+VS (bumpless blend)
  ASSERT_EQ(eng.submit_gains(3, cfg.pid, cfg.vs, false), Reason::kNone);
  ASSERT_EQ(eng.submit_command(4, 2, 0), Reason::kNone);  // HOLD
  ASSERT_EQ(eng.submit_command(5, 3, 0), Reason::kNone);  // RESUME
  StatusSample s;
  test::AllocationCounter c;
  const long locks0 = test::g_lock_count.load(), logs0 = test::g_log_count.load();
  for (int k = 0; k < 1500; ++k) {
    eng.step(k * 1e-3, k * 1000);
    while (eng.pop_status(s)) {
    }
    if (k == 700) eng.submit_command(6, 4, 0);    // ESTOP (noexcept, no allocation)
    if (k == 800) eng.submit_command(7, 5, 0);    // RESET
    if (k == 900) eng.submit_command(8, 1, 6);    // every law of the registry runs here: PD + gravity,
    if (k == 1100) eng.submit_command(9, 1, 1);   // open-loop CT,
    if (k == 1300) eng.submit_command(10, 1, 2);  // and CT + PID
  }
  const long logs = test::g_log_count.load() - logs0;
  EXPECT_EQ(c.count(), 0);
  EXPECT_EQ(test::g_lock_count.load() - locks0, 0);
  EXPECT_EQ(logs, 0);  // nothing printed, nothing written to stdout/stderr, no syslog
  EXPECT_EQ(eng.status_dropped(), 0);
  EXPECT_EQ(eng.state(), SupervisorState::kHolding);
}

TEST(RealTime, LogCounterDetectsOutput) {
  long n;
  {
    test::AllocationCounter c;
    const long l0 = test::g_log_count.load();
    std::fprintf(stderr, "%s", "");
    std::fputs("", stdout);
    const char nothing = 0;
    (void)!::write(2, &nothing, 0);
    n = test::g_log_count.load() - l0;
  }
  EXPECT_GE(n, 3);
}

TEST(RealTime, LockCounterDetectsAMutex) {
  std::mutex m;
  test::AllocationCounter c;
  const long l0 = test::g_lock_count.load();
  m.lock();
  m.unlock();
  EXPECT_GE(test::g_lock_count.load() - l0, 1);
}

TEST(Engine, RefusesBadInputWithReasons) {
  Engine eng(load_engine_config(std::string(DENSORT_DATA_DIR) + "/engine/thesis.yaml"));
  double nanq[6] = {0, 0, NAN, 0, 0, 0};
  double far[6] = {0, 0, 3.0, 0, 0, 0};
  double ok[6] = {0, 0, 1.6, 0, 0, 0};
  EXPECT_EQ(eng.submit_setpoint(1, nanq, 6, 1.0), Reason::kNotFinite);
  EXPECT_EQ(eng.submit_setpoint(2, far, 6, 1.0), Reason::kOutOfLimits);
  EXPECT_EQ(eng.submit_setpoint(3, ok, 6, -1.0), Reason::kBadDuration);
  EXPECT_EQ(eng.submit_setpoint(4, ok, 5, 1.0), Reason::kWrongJointCount);
  EXPECT_EQ(eng.submit_command(5, 9, 0), Reason::kUnknownCommand);
  EXPECT_EQ(eng.submit_command(6, 1, 7), Reason::kUnknownController);
  EXPECT_EQ(eng.submit_command(7, 1, 4), Reason::kUnknownController);  // NN + VS: no network loaded
  PidGains bad = PidGains::thesis(6);
  bad.ki(0) = 1e6;
  EXPECT_EQ(eng.submit_gains(8, bad, VsGains::thesis(), false), Reason::kBadGains);
  EXPECT_EQ(eng.refusals(), 8);
  // E-stop latches; setpoints are refused in the loop until RESET.
  EXPECT_EQ(eng.submit_command(9, 4, 0), Reason::kNone);
  eng.step(0, 0);
  EXPECT_EQ(eng.state(), SupervisorState::kEstop);
  EXPECT_EQ(eng.submit_setpoint(10, ok, 6, 1.0), Reason::kNone);  // valid: accepted by I/O ...
  eng.step(1e-3, 1000);
  EXPECT_EQ(eng.last_refusal(), Reason::kNotAllowedNow);  // ... refused by the supervisor
  for (int k = 0; k < 100; ++k) eng.step(k * 1e-3, k);
  EXPECT_EQ(eng.state(), SupervisorState::kEstop);  // still latched
  EXPECT_EQ(eng.submit_command(11, 5, 0), Reason::kNone);
  eng.step(0.2, 0);
  EXPECT_EQ(eng.state(), SupervisorState::kHolding);
}

TEST(Engine, ControllerSwitchIsBumpless) {
  // Documented bound (control_cycle.hpp): no torque step at the switch — the
  // first cycle gives what the old law gives — and the old/new difference is
  // faded out linearly over blend_time (0.2 s = 200 cycles).
  Engine eng(load_engine_config(std::string(DENSORT_DATA_DIR) + "/engine/thesis.yaml"));
  double q1[6] = {0.5, 0.5, 2.2, 0.5, 0.5, 0.5};
  ASSERT_EQ(eng.submit_setpoint(1, q1, 6, 2.0), Reason::kNone);
  StatusSample s, prev{};
  double step_at_switch = 0, max_step_before = 0;
  int blending_cycles = 0;
  for (int k = 0; k < 1400; ++k) {
    if (k == 1000) ASSERT_EQ(eng.submit_command(2, 1, 3), Reason::kNone);  // mid-move: CT+PID -> CT+PID+VS
    eng.step(k * 1e-3, k);
    while (eng.pop_status(s)) {
      for (int i = 0; i < 6 && k > 1; ++i) {
        const double d = std::abs(s.tau_cmd[i] - prev.tau_cmd[i]);
        if (k == 1000) step_at_switch = std::max(step_at_switch, d);
        if (k > 900 && k < 1000) max_step_before = std::max(max_step_before, d);
      }
      blending_cycles += s.blending;
      prev = s;
    }
  }
  EXPECT_EQ(prev.controller, 3);
  EXPECT_LE(step_at_switch, 2.0 * max_step_before + 1e-9) << step_at_switch << " vs " << max_step_before;
  EXPECT_NEAR(blending_cycles, 200, 1);
}

// Hard stops (plant.hpp, docs/model.md): a joint driven into its limit rests on it,
// never beyond; a torque away from it frees it; the stop allocates nothing.
TEST(Plant, HardStopsHoldTheJointAndReleaseIt) {
  const Scenario s = load_scenario(std::string(DENSORT_DATA_DIR) + "/scenarios/thesis.yaml");
  Plant plant(s.plant, s.payload, s.substeps);
  const VectorJ hi = plant.stop_max(), lo = plant.stop_min();
  VectorJ q0(6);
  q0 << 0.3, hi(1) - 0.02, 1.6, 0.2, 0.3, 0.1;
  plant.reset(q0, VectorJ::Zero(6));
  VectorJ tau = VectorJ::Zero(6);
  tau(1) = 60.0;  // joint 2 pushed up into its stop, the others let fall
  int on_stop = 0;
  {
    test::AllocationCounter c;
    for (int k = 0; k < 2000; ++k) {
      ASSERT_TRUE(plant.step(tau, 1e-3));
      for (int i = 0; i < 6; ++i) {
        ASSERT_LE(plant.q()(i), hi(i)) << "joint " << i + 1 << " beyond its stop at cycle " << k;
        ASSERT_GE(plant.q()(i), lo(i)) << "joint " << i + 1 << " beyond its stop at cycle " << k;
      }
      if (plant.q()(1) == hi(1)) {
        ++on_stop;
        EXPECT_EQ(plant.qd()(1), 0.0);
      }
    }
    EXPECT_EQ(c.count(), 0);
  }
  EXPECT_GT(on_stop, 1500) << on_stop;  // measured 1985 of 2000
  EXPECT_GE(plant.stop_impacts(), 1);
  EXPECT_TRUE(plant.on_stop() & 2u);
  EXPECT_TRUE(plant.q().allFinite() && plant.qd().allFinite());
  tau(1) = -60.0;  // away from the stop: released
  for (int k = 0; k < 200; ++k) ASSERT_TRUE(plant.step(tau, 1e-3));
  EXPECT_LT(plant.q()(1), hi(1) - 1e-3);
  EXPECT_LT(plant.qd()(1), 0.0);
  // a start beyond a stop is put on it
  q0(1) = hi(1) + 0.5;
  plant.reset(q0, VectorJ::Zero(6));
  EXPECT_EQ(plant.q()(1), hi(1));
}
