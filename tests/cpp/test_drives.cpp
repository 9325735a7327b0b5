// RC7M drives: b-CAP bytes against the reference's worked examples, malformed
// packets, bounded fuzzing of every decoder, the stream frame layout and its
// CRC, and the allocation-free RT path of both drive sides over real sockets.
#include <gtest/gtest.h>

#include <netinet/in.h>
#include <stdlib.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstring>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "alloc_counter.hpp"
#include "densort/auth.hpp"
#include "densort/drives/bcap.hpp"
#include "densort/drives/bcap_drive.hpp"
#include "densort/drives/link.hpp"
#include "densort/drives/stream_drive.hpp"
#include "densort/drives/stream_frame.hpp"
#include "densort/engine.hpp"
#include "densort/loop.hpp"

namespace densort::test {
extern std::atomic<long> g_lock_count;
extern std::atomic<long> g_log_count;
}  // namespace densort::test

using namespace densort;
using namespace densort::test;

#include "drive_fixtures.hpp"

TEST(Bcap, ServiceStartIsTheReferences16Bytes) {
  std::uint8_t buf[64];
  bcap::Writer w(buf, sizeof buf);
  w.begin(0, 0, bcap::kServiceStart);
  const std::size_t n = w.finish();
  const auto want = hex(kServiceStartHex);
  ASSERT_EQ(n, 16u);
  EXPECT_EQ(std::vector<std::uint8_t>(buf, buf + n), want);
  bcap::Packet p;
  ASSERT_EQ(bcap::decode(want.data(), want.size(), p), bcap::Error::kNone);
  EXPECT_EQ(p.id, 1u);
  EXPECT_EQ(p.argc, 0);
}

TEST(Bcap, SlvChangeModeRequestIsTheReferences84Bytes) {
  std::uint8_t buf[256];
  bcap::Writer w(buf, sizeof buf);
  w.begin(8, 0, bcap::kRobotExecute);
  w.add_i4(3);
  w.add_bstr("slvChangeMode");
  w.add_i4(0x001);
  const std::size_t n = w.finish();
  const auto want = hex(slv_change_mode_hex());
  ASSERT_EQ(want.size(), 84u);
  ASSERT_EQ(n, 84u);
  EXPECT_EQ(std::vector<std::uint8_t>(buf, buf + n), want);
  bcap::Packet p;
  ASSERT_EQ(bcap::decode(want.data(), want.size(), p), bcap::Error::kNone);
  EXPECT_EQ(p.serial, 8);
  EXPECT_EQ(p.id, static_cast<std::uint32_t>(bcap::kRobotExecute));
  ASSERT_EQ(p.argc, 3);
  std::int32_t h = 0, mode = 0;
  EXPECT_TRUE(bcap::get_int(p.args[0], h));
  EXPECT_EQ(h, 3);
  EXPECT_TRUE(bcap::string_equals(p.args[1], "slvChangeMode"));
  char name[32];
  ASSERT_TRUE(bcap::get_string(p.args[1], name, sizeof name));
  EXPECT_STREQ(name, "slvChangeMode");
  EXPECT_TRUE(bcap::get_int(p.args[2], mode));
  EXPECT_EQ(mode, 1);
}

TEST(Bcap, ReplyWithOneEmptyIs26Bytes) {
  std::uint8_t buf[64];
  bcap::Writer w(buf, sizeof buf);
  w.begin(8, 0, bcap::kSOk);
  w.add_empty();
  const std::size_t n = w.finish();
  ASSERT_EQ(n, 26u);
  bcap::Packet p;
  ASSERT_EQ(bcap::decode(buf, n, p), bcap::Error::kNone);
  EXPECT_EQ(p.id, bcap::kSOk);
  EXPECT_EQ(p.serial, 8);
  ASSERT_EQ(p.argc, 1);
  EXPECT_EQ(p.args[0].vt, bcap::kVtEmpty);
  EXPECT_EQ(p.args[0].size, 0u);
}

TEST(Bcap, FloatArraysRoundTrip) {
  std::uint8_t buf[256];
  const double v[7] = {10.5, -20.25, 95.0, 0.125, 44.0, -45.0, 0.0};
  for (bool r4 : {true, false}) {
    bcap::Writer w(buf, sizeof buf);
    w.begin(1, 1, bcap::kRobotExecute);
    w.add_i4(3);
    w.add_bstr("slvMove");
    if (r4) w.add_r4_array(v, 7);
    else w.add_r8_array(v, 7);
    const std::size_t n = w.finish();
    ASSERT_EQ(n, 15u + 14u + (10u + 4u + 14u) + 10u + (r4 ? 28u : 56u) + 1u);
    bcap::Packet p;
    ASSERT_EQ(bcap::decode(buf, n, p), bcap::Error::kNone);
    double out[8];
    int m = 0;
    ASSERT_TRUE(bcap::get_reals(p.args[2], out, 8, m));
    ASSERT_EQ(m, 7);
    for (int i = 0; i < 7; ++i) EXPECT_EQ(out[i], v[i]);  // exact in float32 too
    EXPECT_FALSE(bcap::get_reals(p.args[2], out, 6, m));  // more than the caller's room
  }
}

TEST(Bcap, MalformedPacketsAreRefusedWithTheirReason) {
  const auto good = hex(slv_change_mode_hex());
  bcap::Packet p;
  auto dec = [&](std::vector<std::uint8_t> b) { return bcap::decode(b.data(), b.size(), p); };
  // every truncation
  for (std::size_t k = 0; k < good.size(); ++k)
    EXPECT_NE(dec(std::vector<std::uint8_t>(good.begin(), good.begin() + k)), bcap::Error::kNone) << k;
  auto b = good;
  b[0] = 0x02;
  EXPECT_EQ(dec(b), bcap::Error::kBadSoh);
  b = good;
  b[1] = 0x55;  // length 85 for 84 bytes
  EXPECT_EQ(dec(b), bcap::Error::kBadLength);
  b = good;
  b.back() = 0x00;
  EXPECT_EQ(dec(b), bcap::Error::kNoEot);
  b = good;
  b[13] = 0xFF;
  b[14] = 0xFF;  // 65535 arguments
  EXPECT_EQ(dec(b), bcap::Error::kTooManyArgs);
  b = good;
  b[13] = 0x04;  // 4 arguments claimed, 3 present
  EXPECT_EQ(dec(b), bcap::Error::kTruncatedArg);
  b = good;
  b[13] = 0x02;  // 2 claimed: bytes left over
  EXPECT_EQ(dec(b), bcap::Error::kTrailingBytes);
  b = good;
  std::memset(&b[15], 0xFF, 4);  // argument length 0xFFFFFFFF
  EXPECT_EQ(dec(b), bcap::Error::kTruncatedArg);
  b = good;
  b[19] = 0x63;  // VARTYPE 99
  EXPECT_EQ(dec(b), bcap::Error::kBadVartype);
  b = good;
  b[21] = 0x02;  // I4 with count 2 but 4 data bytes
  EXPECT_EQ(dec(b), bcap::Error::kBadArg);
  b = good;
  b[39] = 0x1B;  // BSTR byte length 27 (odd, and past its argument)
  EXPECT_EQ(dec(b), bcap::Error::kBadArg);
  // a 488-byte UDP maximum is fine; beyond densort's cap is refused
  std::vector<std::uint8_t> big(bcap::kMaxPacket + 1, 0);
  big[0] = 1;
  const std::uint32_t L = static_cast<std::uint32_t>(big.size());
  std::memcpy(&big[1], &L, 4);
  big.back() = 4;
  EXPECT_EQ(dec(big), bcap::Error::kBadLength);
  EXPECT_EQ(bcap::peek_length(big.data(), big.size()), -1);
}

TEST(Bcap, WriterRefusesOverflowInsteadOfWritingPastTheBuffer) {
  std::uint8_t buf[40];
  std::memset(buf, 0xAB, sizeof buf);
  bcap::Writer w(buf, 32);
  w.begin(1, 0, bcap::kRobotExecute);
  w.add_bstr("a string too long for thirty-two bytes");
  EXPECT_EQ(w.finish(), 0u);
  for (int i = 32; i < 40; ++i) EXPECT_EQ(buf[i], 0xAB);
}

// Denso's driver sends handles as UI4 and reads VARIANT arrays (denso_robot_rc8.cpp):
// the codec writes and reads both, with every element of the receive format.
TEST(Bcap, Ui4HandlesAndVariantArraysRoundTrip) {
  std::uint8_t buf[512];
  bcap::Writer w(buf, sizeof buf);
  w.begin(5, 5, bcap::kRobotExecute);
  w.add_ui4(3);
  w.add_bstr("slvMove");
  const double pose[8] = {1, 2, 90, 4, 5, 6, 0, 0}, cur[8] = {0.1, -0.2, 0.3, 0, 0, 0, 0, 0};
  const std::uint8_t io[3] = {7, 8, 9};
  w.begin_variant_array(5);
  w.elem_i4(1234);
  w.elem_r8_array(pose, 8);
  w.elem_ui1_array(io, 3);
  w.elem_bstr("ok");
  w.elem_r8_array(cur, 8);
  w.end_variant_array();
  const std::int32_t two[2] = {0x174, 1};
  w.add_i4_array(two, 2);
  const std::size_t n = w.finish();
  ASSERT_GT(n, 0u);
  bcap::Packet p;
  ASSERT_EQ(bcap::decode(buf, n, p), bcap::Error::kNone);
  ASSERT_EQ(p.argc, 4);
  std::int32_t h = 0;
  ASSERT_TRUE(bcap::get_int(p.args[0], h));
  EXPECT_EQ(p.args[0].vt, bcap::kVtUi4);
  EXPECT_EQ(h, 3);
  const bcap::Arg& v = p.args[2];
  EXPECT_EQ(v.vt, bcap::kVtVariant | bcap::kVtArray);
  EXPECT_EQ(v.count, 5u);
  bcap::Arg e;
  std::int32_t ts = 0;
  ASSERT_TRUE(bcap::variant_element(v, 0, e));
  ASSERT_TRUE(bcap::get_int(e, ts));
  EXPECT_EQ(ts, 1234);
  double out[8];
  int m = 0;
  ASSERT_TRUE(bcap::variant_element(v, 1, e));
  ASSERT_TRUE(bcap::get_reals(e, out, 8, m));
  EXPECT_EQ(m, 8);
  EXPECT_EQ(out[2], 90.0);
  ASSERT_TRUE(bcap::variant_element(v, 2, e));
  EXPECT_EQ(e.vt, bcap::kVtUi1 | bcap::kVtArray);
  EXPECT_EQ(e.count, 3u);
  EXPECT_EQ(e.data[2], 9);
  ASSERT_TRUE(bcap::variant_element(v, 3, e));
  EXPECT_TRUE(bcap::string_equals(e, "ok"));
  ASSERT_TRUE(bcap::variant_element(v, 4, e));
  ASSERT_TRUE(bcap::get_reals(e, out, 8, m));
  EXPECT_EQ(out[1], -0.2);
  EXPECT_FALSE(bcap::variant_element(v, 5, e));          // past the end
  EXPECT_FALSE(bcap::variant_element(p.args[1], 0, e));  // not a VARIANT array
  std::int32_t iv[2];
  ASSERT_TRUE(bcap::get_ints(p.args[3], iv, 2, m));
  EXPECT_EQ(iv[0], 0x174);
  EXPECT_EQ(iv[1], 1);
  // a VARIANT array with fewer elements than announced is not written
  w.begin(6, 6, bcap::kRobotExecute);
  w.begin_variant_array(2);
  w.elem_i4(1);
  w.end_variant_array();
  EXPECT_EQ(w.finish(), 0u);
}

TEST(Bcap, SerialsWrapTo1) {
  EXPECT_EQ(bcap::next_serial(65535), 1);
  EXPECT_EQ(bcap::next_serial(1), 2);
}

TEST(Stream, FramesRoundTripAndHaveTheDocumentedLayout) {
  stream::CommandFrame c;
  c.seq = 0xFFFFFFFEu;
  c.flags = stream::kCmdMotorOn | stream::kCmdAck;
  for (int i = 0; i < 6; ++i) {
    c.current[i] = 0.1 * (i + 1);
    c.q_target[i] = -0.2 * i;
    c.kp[i] = i;
  }
  c.session = 0x0123456789ABCDEFull;
  c.dq[5] = 1e-4;
  std::uint8_t b[stream::kCommandSize];
  stream::encode(c, test_key(), b);
  EXPECT_EQ(stream::kCommandSize, 344u);
  EXPECT_EQ(std::memcmp(b, "DNSC", 4), 0);
  EXPECT_EQ(b[4], 2);  // version
  EXPECT_EQ(b[6], 6);  // joints
  std::uint32_t seq;
  std::memcpy(&seq, b + 8, 4);
  EXPECT_EQ(seq, c.seq);
  double cur0;
  std::memcpy(&cur0, b + 16, 8);
  EXPECT_EQ(cur0, 0.1);
  std::uint64_t sess;
  std::memcpy(&sess, b + 256, 8);
  EXPECT_EQ(sess, c.session);
  double dq5;
  std::memcpy(&dq5, b + 264 + 40, 8);
  EXPECT_EQ(dq5, 1e-4);
  // the MAC is HMAC-SHA-256(key, prefix || 0 || bytes 0..311), at 312
  std::uint8_t mac[auth::kMacBytes];
  auth::sign(test_key(), "densort.stream.command", b, 312, mac);
  EXPECT_EQ(std::memcmp(mac, b + 312, 32), 0);
  stream::CommandFrame d;
  ASSERT_EQ(stream::decode(b, sizeof b, test_key(), d), stream::Error::kNone);
  EXPECT_EQ(d.seq, c.seq);
  EXPECT_EQ(d.flags, c.flags);
  EXPECT_EQ(d.session, c.session);
  EXPECT_EQ(d.dq[5], 1e-4);
  for (int i = 0; i < 6; ++i) EXPECT_EQ(d.current[i], c.current[i]);
  stream::StateFrame s;
  s.seq = 7;
  s.ack = 6;
  s.flags = stream::kStWatchdog;
  s.error[5] = 0x1234;
  s.session = 77;
  std::uint8_t sb[stream::kStateSize];
  stream::encode(s, test_key(), sb);
  EXPECT_EQ(stream::kStateSize, 208u);
  EXPECT_EQ(std::memcmp(sb, "DNSS", 4), 0);
  auth::sign(test_key(), "densort.stream.state", sb, 176, mac);
  EXPECT_EQ(std::memcmp(mac, sb + 176, 32), 0);
  stream::StateFrame t;
  ASSERT_EQ(stream::decode(sb, sizeof sb, test_key(), t), stream::Error::kNone);
  EXPECT_EQ(t.ack, 6u);
  EXPECT_EQ(t.error[5], 0x1234u);
  EXPECT_EQ(t.session, 77u);
  // the wrong kind of frame, the wrong size
  EXPECT_EQ(stream::decode(sb, sizeof sb, test_key(), d), stream::Error::kWrongSize);
  EXPECT_EQ(stream::decode(b, sizeof b - 1, test_key(), d), stream::Error::kWrongSize);
  // another key: refused, whatever the frame says (a frame nobody
  // with the key signed never reaches the arm)
  auth::Key other = test_key();
  other.bytes[0] ^= 1;
  EXPECT_EQ(stream::decode(b, sizeof b, other, d), stream::Error::kBadMac);
  EXPECT_EQ(stream::decode(sb, sizeof sb, other, t), stream::Error::kBadMac);
  // the other prefix: a state frame re-labelled as a command does not pass
  sb[0] = 'D';
  sb[1] = 'N';
  sb[2] = 'S';
  sb[3] = 'C';
  std::uint8_t big[stream::kCommandSize] = {};
  std::memcpy(big, sb, sizeof sb);
  EXPECT_NE(stream::decode(big, sizeof big, test_key(), d), stream::Error::kNone);
}

TEST(Stream, EverySingleBitErrorIsCaught) {
  stream::StateFrame s;
  for (int i = 0; i < 6; ++i) s.q[i] = 0.3 * i;
  std::uint8_t b[stream::kStateSize];
  stream::encode(s, test_key(), b);
  stream::StateFrame t;
  int caught = 0;
  for (std::size_t bit = 0; bit < 8 * sizeof b; ++bit) {
    b[bit / 8] ^= static_cast<std::uint8_t>(1u << (bit % 8));
    caught += stream::decode(b, sizeof b, test_key(), t) != stream::Error::kNone;
    b[bit / 8] ^= static_cast<std::uint8_t>(1u << (bit % 8));
  }
  EXPECT_EQ(caught, static_cast<int>(8 * sizeof b));
  ASSERT_EQ(stream::decode(b, sizeof b, test_key(), t), stream::Error::kNone);
}

TEST(Stream, NonFiniteValuesAreRefusedEvenWithAGoodMac) {
  stream::CommandFrame c;
  c.current[2] = std::nan("");
  std::uint8_t b[stream::kCommandSize];
  stream::encode(c, test_key(), b);
  stream::CommandFrame d;
  EXPECT_EQ(stream::decode(b, sizeof b, test_key(), d), stream::Error::kNotFinite);
  c.current[2] = 0.0;
  c.dq[0] = INFINITY;
  stream::encode(c, test_key(), b);
  EXPECT_EQ(stream::decode(b, sizeof b, test_key(), d), stream::Error::kNotFinite);
}

TEST(Stream, SerialComparisonWraps) {
  EXPECT_TRUE(stream::newer(1, 0xFFFFFFFFu));
  EXPECT_FALSE(stream::newer(0xFFFFFFFFu, 1));
  EXPECT_FALSE(stream::newer(5, 5));
  EXPECT_TRUE(stream::newer(6, 5));
  EXPECT_EQ(stream::next_seq(0xFFFFFFFFu), 1u);
}

TEST(Stream, SequenceJumpsAreBounded) {
  EXPECT_TRUE(stream::acceptable(5, 0));  // the first frame
  EXPECT_TRUE(stream::acceptable(6, 5));
  EXPECT_TRUE(stream::acceptable(5 + stream::kMaxSeqJump, 5));
  EXPECT_FALSE(stream::acceptable(6 + stream::kMaxSeqJump, 5));  // one frame may not move the window far
  EXPECT_FALSE(stream::acceptable(0x80000004u, 5));
  EXPECT_FALSE(stream::acceptable(5, 5));
  EXPECT_FALSE(stream::acceptable(4, 5));
  EXPECT_TRUE(stream::acceptable(2, 0xFFFFFFF0u));  // across the wrap
}

// Bounded-time fuzzing: mutated valid packets and random bytes through every
// decoder and accessor; the test fails on a crash (or a sanitizer report).
// ---------------------------------------------------------------- sockets

namespace {

/// A minimal RC7M stream side in a thread: answers every command frame with a
/// state frame (allocation-free after start-up).
struct FakeRc7m {
  FrameLink link = FrameLink::listen(Transport::kUdp, "127.0.0.1", 0, nullptr);
  std::atomic<bool> stop{false};
  std::atomic<long> commands{0};
  std::thread th;
  FakeRc7m() {
    th = std::thread([this] {
      std::uint8_t rx[512], tx[stream::kStateSize];
      stream::StateFrame s;
      stream::CommandFrame c;
      for (int i = 0; i < 6; ++i) s.q[i] = i == 2 ? M_PI / 2 : 0.0;
      while (!stop.load()) {
        if (!link.wait(2'000'000)) continue;
        long n;
        while ((n = link.recv(rx, sizeof rx)) > 0) {
          if (stream::decode(rx, static_cast<std::size_t>(n), test_key(), c) != stream::Error::kNone) continue;
          if (!link.from_peer()) link.promote();
          commands.fetch_add(1);
          s.seq = stream::next_seq(s.seq);
          s.ack = c.seq;
          s.session = 99;
          s.flags = (c.flags & stream::kCmdMotorOn) ? stream::kStMotorOn : 0u;
          stream::encode(s, test_key(), tx);
          link.send(tx, sizeof tx);
        }
      }
    });
  }
  ~FakeRc7m() {
    stop = true;
    th.join();
  }
};

}  // namespace

TEST(RealTime, StreamDriveAndEngineAllocateAndLockNothingOverASocket) {
  FakeRc7m rc;
  EngineConfig cfg = load_engine_config(std::string(DENSORT_DATA_DIR) + "/engine/stream.yaml");
  cfg.drive.stream.port = rc.link.port();
  cfg.drive.stream.key_file = test_key_path();
  Engine eng(cfg);
  ASSERT_EQ(eng.drive().kind(), DriveKind::kStream);
  double q1[6] = {0.2, 0.2, 1.8, 0.2, 0.2, 0.2};
  ASSERT_EQ(eng.submit_setpoint(1, q1, 6, 0.5), Reason::kNone);
  StatusSample s;
  int fresh = 0;
  test::AllocationCounter c;
  const long locks0 = test::g_lock_count.load(), logs0 = test::g_log_count.load();
  for (int k = 0; k < 1500; ++k) {
    eng.wait_drive(3'000'000);
    eng.step(k * 1e-3, k * 1000);
    while (eng.pop_status(s)) fresh += s.drive_fresh;
    if (k == 700) eng.submit_command(6, 4, 0);  // ESTOP
    if (k == 800) eng.submit_command(7, 5, 0);  // RESET: the drive sends ACKs
  }
  const long allocs = c.count(), locks = test::g_lock_count.load() - locks0, logs = test::g_log_count.load() - logs0;
  EXPECT_EQ(allocs, 0);
  EXPECT_EQ(locks, 0);
  EXPECT_EQ(logs, 0);
  EXPECT_GT(fresh, 1400);  // lock-step with the fake RC7M: nearly every cycle fresh
  EXPECT_EQ(eng.drive().stats().rejected, 0u);
  EXPECT_GE(rc.commands.load(), 1500);  // the fake RC7M answered every cycle
}

TEST(StreamDrive, RefusesAMissingPeerWithAClearError) {
  StreamDriveConfig c;
  c.torque_per_amp = VectorJ::Constant(6, 45.6);
  c.port = 1;  // nothing listens on udp 1
  c.connect_timeout = 0.2;
  c.key_file = test_key_path();
  try {
    StreamDrive d(c, 6);  // configures, does not connect
    d.activate(c.connect_timeout);
    FAIL() << "connected to nothing";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("no authenticated state frame from udp://127.0.0.1:1"), std::string::npos)
        << e.what();
  }
}

TEST(StreamDrive, StaleDuplicateAndCorruptFramesAreNeverUsed) {
  FrameLink server = FrameLink::listen(Transport::kUdp, "127.0.0.1", 0, nullptr);
  std::atomic<bool> stop{false};
  std::uint8_t rx[512];
  // answer the drive's hello so the constructor returns
  std::thread hello([&] {
    stream::StateFrame s;
    s.seq = 10;
    s.session = 5;
    std::uint8_t tx[stream::kStateSize];
    stream::encode(s, test_key(), tx);
    while (!stop) {
      if (server.wait(1'000'000) && server.recv(rx, sizeof rx) > 0) {
        server.promote();
        server.send(tx, sizeof tx);
      }
    }
  });
  StreamDriveConfig c;
  c.torque_per_amp = VectorJ::Constant(6, 45.6);
  c.port = server.port();
  c.max_misses = 3;
  c.key_file = test_key_path();
  StreamDrive d(c, 6);
  d.activate(c.connect_timeout);
  stop = true;
  hello.join();
  while (server.recv(rx, sizeof rx) > 0) {
  }
  auto send_state = [&](std::uint32_t seq, double q0, bool corrupt = false, std::uint64_t session = 5) {
    stream::StateFrame s;
    s.seq = seq;
    s.q[0] = q0;
    s.session = session;
    std::uint8_t tx[stream::kStateSize];
    stream::encode(s, test_key(), tx);
    if (corrupt) tx[30] ^= 0x10;
    server.send(tx, sizeof tx);
  };
  DriveState st(6);
  // The hello thread has joined, so every frame it sent is already in the drive's
  // socket (a loopback send queues the datagram before it returns): drain them.
  (void)d.read(st);
  const auto rejected0 = d.stats().rejected;
  send_state(12, 0.12);
  send_state(11, 0.11);                           // reordered: older than 12
  send_state(12, 0.99);                           // duplicate seq
  send_state(13, 0.13, true);                     // corrupt
  send_state(14, 0.14, false, 6);                 // another session (a replay, or another RC7M side)
  send_state(12 + stream::kMaxSeqJump + 1, 0.5);  // an unbounded jump
  ASSERT_TRUE(d.wait(50'000'000));                // a usable frame is pending
  ASSERT_EQ(d.read(st), DriveResult::kOk);
  EXPECT_TRUE(st.fresh);
  EXPECT_EQ(st.q(0), 0.12);
  EXPECT_EQ(st.age, 2);  // 10 -> 12: one frame lost in between
  EXPECT_EQ(d.stats().rejected - rejected0, 5u);
  // no frames: misses, then link lost at max_misses
  EXPECT_EQ(d.read(st), DriveResult::kOk);
  EXPECT_FALSE(st.fresh);
  EXPECT_EQ(st.q(0), 0.12);  // the last state, held
  EXPECT_EQ(d.read(st), DriveResult::kOk);
  EXPECT_EQ(d.read(st), DriveResult::kLinkDown);
  EXPECT_EQ(d.stats().consecutive_misses, 3);
  EXPECT_FALSE(d.clocked());  // after max_misses the engine keeps its own period
}

// Once, with its peer dead the drive's wait() returned at once (the
// socket's error, or end of file, is "readable"), so the SCHED_FIFO loop spun
// at ~600 000 cycles/s. wait() must sit out its timeout for anything that
// read() will not use: junk, frames of another key, and a dead peer.
TEST(StreamDrive, WaitNeverReturnsEarlyForJunkOrADeadPeer) {
  for (Transport t : {Transport::kUdp, Transport::kTcp}) {
    auto server = std::make_unique<FrameLink>(FrameLink::listen(t, "127.0.0.1", 0, &StreamDrive::frame_length));
    std::atomic<bool> stop{false};
    std::thread hello([&] {
      std::uint8_t rx[512], tx[stream::kStateSize];
      stream::StateFrame s;
      s.seq = 1;
      s.session = 5;
      stream::encode(s, test_key(), tx);
      while (!stop) {
        if (server->wait(1'000'000) && server->recv(rx, sizeof rx) > 0) {
          if (!server->from_peer()) server->promote();
          server->send(tx, sizeof tx);
        }
      }
    });
    StreamDriveConfig c;
    c.torque_per_amp = VectorJ::Constant(6, 45.6);
    c.transport = t;
    c.port = server->port();
    c.key_file = test_key_path();
    StreamDrive d(c, 6);
    d.activate(c.connect_timeout);
    stop = true;
    hello.join();
    DriveState st(6);
    (void)d.read(st);
    // junk and a frame signed with another key: readable, never usable
    auth::Key other = test_key();
    other.bytes[3] ^= 0x40;
    stream::StateFrame s;
    s.seq = 2;
    s.session = 5;
    std::uint8_t tx[stream::kStateSize];
    stream::encode(s, other, tx);
    server->send(tx, sizeof tx);
    const std::uint8_t junk[stream::kStateSize] = {'D', 'N', 'S', 'S', 9};
    server->send(junk, sizeof junk);
    const long timeout = 20'000'000;
    auto t0 = std::chrono::steady_clock::now();
    EXPECT_FALSE(d.wait(timeout));
    EXPECT_GE(std::chrono::steady_clock::now() - t0, std::chrono::nanoseconds(timeout));
    // the peer dies: the socket reports it at once, and wait() still waits
    server.reset();
    DriveCommand off(6);
    for (int k = 0; k < 3; ++k) {
      (void)d.write(off);  // UDP: the ICMP port-unreachable comes back for these
      t0 = std::chrono::steady_clock::now();
      EXPECT_FALSE(d.wait(timeout));
      EXPECT_GE(std::chrono::steady_clock::now() - t0, std::chrono::nanoseconds(timeout))
          << (t == Transport::kUdp ? "udp" : "tcp");
      (void)d.read(st);
    }
    EXPECT_EQ(d.read(st), DriveResult::kLinkDown);  // the link is lost
    EXPECT_FALSE(d.clocked());                      // and the drive no longer paces the loop
  }
}

// The server side of a link. Nobody else can bind its UDP port,
// and a TCP connect does not displace the established peer.
TEST(FrameLink, AServersPortCannotBeSharedAndAConnectDoesNotDisplaceItsPeer) {
  FrameLink udp = FrameLink::listen(Transport::kUdp, "127.0.0.1", 0, nullptr);
  EXPECT_THROW(FrameLink::listen(Transport::kUdp, "127.0.0.1", udp.port(), nullptr), std::runtime_error);
  {  // even a socket that asks for SO_REUSEADDR itself
    const int fd = ::socket(AF_INET, SOCK_DGRAM, 0);
    int one = 1;
    setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(static_cast<std::uint16_t>(udp.port()));
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    EXPECT_NE(::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
    ::close(fd);
  }
  FrameLink tcp = FrameLink::listen(Transport::kTcp, "127.0.0.1", 0, &StreamDrive::frame_length);
  EXPECT_THROW(FrameLink::listen(Transport::kTcp, "127.0.0.1", tcp.port(), nullptr), std::runtime_error);
  FrameLink a = FrameLink::connect(Transport::kTcp, "127.0.0.1", tcp.port(), 1.0, &StreamDrive::frame_length);
  std::uint8_t f[stream::kStateSize] = {}, rx[512];
  stream::StateFrame s;
  stream::encode(s, test_key(), f);
  ASSERT_TRUE(a.send(f, sizeof f));
  long n = 0;
  for (int k = 0; k < 200 && n <= 0; ++k) n = tcp.wait(5'000'000) ? tcp.recv(rx, sizeof rx) : 0;
  ASSERT_EQ(n, static_cast<long>(sizeof f));
  EXPECT_FALSE(tcp.from_peer());  // a candidate until promoted
  EXPECT_FALSE(tcp.has_peer());
  tcp.promote();
  EXPECT_TRUE(tcp.has_peer());
  // a second connection (a bare connect, then a frame): the peer stays
  FrameLink b = FrameLink::connect(Transport::kTcp, "127.0.0.1", tcp.port(), 1.0, &StreamDrive::frame_length);
  ASSERT_TRUE(b.send(f, sizeof f));
  n = 0;
  for (int k = 0; k < 200 && n <= 0; ++k) n = tcp.wait(5'000'000) ? tcp.recv(rx, sizeof rx) : 0;
  ASSERT_EQ(n, static_cast<long>(sizeof f));
  EXPECT_FALSE(tcp.from_peer());
  // the peer still gets what the server sends, and the newcomer nothing
  ASSERT_TRUE(tcp.send(f, sizeof f));
  n = 0;
  for (int k = 0; k < 200 && n <= 0; ++k) n = a.wait(5'000'000) ? a.recv(rx, sizeof rx) : 0;
  EXPECT_EQ(n, static_cast<long>(sizeof f));
  EXPECT_FALSE(b.wait(20'000'000));
}

namespace {

/// A minimal b-CAP controller in a thread: logs every request (serial,
/// reserved, function, command) and answers it; drops the very first one, so
/// the client must retry.
struct FakeController {
  FrameLink link = FrameLink::listen(Transport::kUdp, "127.0.0.1", 0, &bcap::peek_length);
  std::atomic<bool> stop{false};
  struct Req {
    std::uint16_t serial, reserved;
    std::int32_t id;
    std::string cmd;
  };
  std::vector<Req> log;  // read after stop
  std::atomic<long> moves{0};
  std::atomic<long> answered{0};  // replies sent: what a test waits on, not a sleep
  std::thread th;
  explicit FakeController(bool drop_first = true) {
    log.reserve(4096);
    th = std::thread([this, drop_first] {
      std::uint8_t rx[bcap::kMaxPacket], tx[bcap::kMaxPacket];
      bcap::Packet p;
      while (!stop.load()) {
        if (!link.wait(2'000'000)) continue;
        long n;
        while ((n = link.recv(rx, sizeof rx)) > 0) {
          if (bcap::decode(rx, static_cast<std::size_t>(n), p) != bcap::Error::kNone) continue;
          char cmd[32] = "";
          if ((p.id == 64 || p.id == 17) && p.argc > 1) (void)bcap::get_string(p.args[1], cmd, sizeof cmd);
          const bool move = std::strcmp(cmd, "slvMove") == 0;
          if (move) moves.fetch_add(1);
          if (!move || log.size() < 64)
            log.push_back({p.serial, p.reserved, static_cast<std::int32_t>(p.id), move ? "" : cmd});
          if (drop_first && log.size() == 1) continue;  // the first try is lost
          bcap::Writer w(tx, sizeof tx);
          w.begin(p.serial, 0, bcap::kSOk);
          const std::int32_t id = static_cast<std::int32_t>(p.id);
          if (id == bcap::kControllerConnect) w.add_i4(1);
          else if (id == bcap::kControllerGetTask) w.add_i4(2);
          else if (id == bcap::kControllerGetRobot) w.add_i4(3);
          else if (id == bcap::kRobotGetVariable) w.add_i4(4);
          else if (id == bcap::kVariableGetValue) {
            const double q[8] = {0, 0, 90, 0, 0, 0, 0, 0};
            w.add_r8_array(q, 8);
          } else if (move && p.argc > 2) {  // the servo is perfect: the target is the answer
            double v[8];
            int m = 0;
            (void)bcap::get_reals(p.args[2], v, 8, m);
            if ((p.args[2].vt & ~bcap::kVtArray) == bcap::kVtR4) w.add_r4_array(v, m);
            else w.add_r8_array(v, m);
          } else w.add_empty();
          const std::size_t len = w.finish();
          link.send_to(tx, len, link.last_sender());
          answered.fetch_add(1);
        }
      }
    });
  }
  ~FakeController() {
    stop = true;
    if (th.joinable()) th.join();
  }
  std::vector<std::string> calls() {
    stop = true;
    th.join();
    std::vector<std::string> out;
    for (std::size_t k = 1; k < log.size(); ++k)
      // slvMoves are counted, not listed; a retry (reserved = the first try's
      // serial, Denso's rule) is the same call again: a loaded host may cause one
      if (!(log[k].id == bcap::kRobotExecute && log[k].cmd.empty()) && (k == 1 || log[k].reserved == log[k].serial))
        out.push_back(log[k].cmd.empty() ? std::to_string(log[k].id) : log[k].cmd);
    return out;
  }
};

}  // namespace

TEST(BcapDrive, TheControllersTimeStampIsUnwrappedAcrossItsI4Range) {
  // the first stamp as it is; then each reply adds its signed 32-bit difference
  EXPECT_EQ(unwrap_stamp(-1, 0, 123u), 123);
  EXPECT_EQ(unwrap_stamp(123, 123u, 8123u), 8123);
  // the I4 wraps (2^32 us, 71.6 min): the count goes on
  const std::uint32_t near = 0xFFFFF000u;                      // 4096 us before the wrap
  const std::int64_t at = 10'000'000'000LL;                    // 2.8 h of unwrapped time
  EXPECT_EQ(unwrap_stamp(at, near, near + 8000u), at + 8000);  // raw wrapped to 3904
  EXPECT_EQ(near + 8000u, 3904u);
  // a stamp that goes back (a repeated or reordered reply) is reported as it is: the fit drops it
  EXPECT_EQ(unwrap_stamp(at, 5000u, 4000u), at - 1000);
  // as the controller sends it: an I4 whose bits are the count
  EXPECT_EQ(unwrap_stamp(at, static_cast<std::uint32_t>(std::int32_t{-8000}), 0u), at + 8000);
}

// Denso's retry rule (its b-CAP server): a retry has a new serial and the first
// try's serial in the reserved field. And each controller kind's call order.
TEST(BcapDrive, RetriesTheDensoWayAndRunsEachKindsSequence) {
  for (BcapController kind : {BcapController::kRc7m, BcapController::kRc8}) {
    FakeController fc;
    BcapDriveConfig c;
    c.port = fc.link.port();
    c.controller = kind;
    c.period_cycles = kind == BcapController::kRc8 ? 8 : 1;
    c.call_timeout = 0.3;  // only the dropped first try waits it out; a reply late past it is retried (counted once)
    {
      BcapDrive d(c, 6);
      d.activate(1.0);
      EXPECT_EQ(d.recv_format(), kind == BcapController::kRc8 ? 0x52 : 0);  // J + time stamp + current
    }                                                                       // the destructor runs the exit sequence
    const std::vector<std::string> got = fc.calls();
    ASSERT_GE(fc.log.size(), 2u);
    EXPECT_EQ(fc.log[0].id, bcap::kServiceStart);
    EXPECT_EQ(fc.log[1].id, bcap::kServiceStart);
    EXPECT_NE(fc.log[1].serial, fc.log[0].serial);    // a new serial
    EXPECT_EQ(fc.log[1].reserved, fc.log[0].serial);  // naming the first try
    EXPECT_EQ(fc.log[2].reserved, fc.log[2].serial);  // a first try: its own serial (UDP)
    const std::vector<std::string> rc7m = {
        "1",     "3",  "PutAutoMode", "8",   "88", "7",  "62", "101", "Motor", "slvChangeMode", "slvChangeMode",
        "Motor", "89", "PutAutoMode", "111", "99", "84", "4",  "2"};
    const std::vector<std::string> rc8 = {"1",
                                          "3",
                                          "7",
                                          "62",
                                          "101",
                                          "Motor",
                                          "slvSendFormat",
                                          "slvRecvFormat",
                                          "TakeArm",
                                          "slvChangeMode",
                                          "slvChangeMode",
                                          "GiveArm",
                                          "Motor",
                                          "111",
                                          "84",
                                          "4",
                                          "2"};
    EXPECT_EQ(got, kind == BcapController::kRc8 ? rc8 : rc7m);
  }
}

// The b-CAP drive's cycle (read, slvMove, replies) allocates, locks and logs
// nothing, on an RC7M (1 ms) and an RC8 (8 ms, current format) alike.
TEST(RealTime, BcapDriveAndEngineAllocateAndLockNothingOverASocket) {
  for (BcapController kind : {BcapController::kRc7m, BcapController::kRc8}) {
    FakeController fc(false);
    EngineConfig cfg = load_engine_config(std::string(DENSORT_DATA_DIR) + "/engine/bcap.yaml");
    cfg.drive.bcap.port = fc.link.port();
    cfg.drive.bcap.controller = kind;
    cfg.drive.bcap.period_cycles = kind == BcapController::kRc8 ? 8 : 1;
    cfg.drive.bcap.float32 = kind == BcapController::kRc7m;
    cfg.drive.bcap.current_readback = false;  // the fake answers a bare array
    cfg.drive.bcap.time_stamp = false;
    Engine eng(cfg);
    double q1[6] = {0.2, 0.2, 1.8, 0.2, 0.2, 0.2};
    ASSERT_EQ(eng.submit_setpoint(1, q1, 6, 1.0), Reason::kNone);
    StatusSample s;
    int fresh = 0;
    test::AllocationCounter c;
    const long locks0 = test::g_lock_count.load(), logs0 = test::g_log_count.load();
    const long offset = static_cast<long>(eng.drive().stats().sent) - fc.answered.load();
    for (int k = 0; k < 1500; ++k) {
      eng.step(k * 1e-3, k * 1000);
      // The event: the controller has answered every packet the drive sent (a
      // loopback datagram is in our socket once its send_to returned). Bounded,
      // so a drive that stops sending fails the counts below instead of hanging.
      const auto until = std::chrono::steady_clock::now() + std::chrono::milliseconds(500);
      while (fc.answered.load() < static_cast<long>(eng.drive().stats().sent) - offset &&
             std::chrono::steady_clock::now() < until)
        std::this_thread::yield();
      while (eng.pop_status(s)) fresh += s.drive_fresh;
    }
    const long allocs = c.count(), locks = test::g_lock_count.load() - locks0, logs = test::g_log_count.load() - logs0;
    EXPECT_EQ(allocs, 0);
    EXPECT_EQ(locks, 0);
    EXPECT_EQ(logs, 0);
    const int per = kind == BcapController::kRc8 ? 8 : 1;
    EXPECT_GT(fresh, 1500 / per * 8 / 10);  // nearly one reply per slave cycle
    EXPECT_GE(fc.moves.load(), 1500 / per - 2);
    EXPECT_EQ(eng.drive().stats().consecutive_misses, 0);
  }
}

// The drive's lifecycle (ros2_control's configure, then activate): an engine
// built with DriveStart::kDeferred has not spoken to the controller, so slave
// mode (and the controller's watchdog) starts only at activate_drive(), which
// densort-engine calls after its own set-up, right before the first cycle.
// Before it, step() does nothing and a Loop refuses to start.
TEST(BcapDrive, TheEngineEntersSlaveModeOnlyWhenItsDriveIsActivated) {
  FakeController fc(false);
  EngineConfig cfg = load_engine_config(std::string(DENSORT_DATA_DIR) + "/engine/bcap.yaml");
  cfg.drive.bcap.port = fc.link.port();
  cfg.drive.bcap.current_readback = false;  // the fake answers a bare array
  cfg.drive.bcap.time_stamp = false;
  Engine eng(cfg, Engine::DriveStart::kDeferred);
  EXPECT_FALSE(eng.drive_active());
  EXPECT_EQ(fc.answered.load(), 0);  // with kNow the constructor returns only after the set-up's replies
  eng.step(0.0, 0);
  StatusSample s;
  EXPECT_EQ(eng.cycles(), 0);
  EXPECT_FALSE(eng.pop_status(s));
  EXPECT_EQ(fc.answered.load(), 0);
  {
    LoopOptions lo;
    lo.clock = ClockKind::kVirtual;
    Loop loop(eng, lo);
    EXPECT_THROW(loop.start(), std::logic_error);
  }
  eng.activate_drive();
  EXPECT_TRUE(eng.drive_active());
  const long setup = fc.answered.load();
  EXPECT_GE(setup, 8);  // Service_Start ... slvChangeMode
  EXPECT_EQ(fc.moves.load(), 0);
  EXPECT_THROW(eng.activate_drive(), std::logic_error);
  eng.step(0.0, 0);  // the first cycle sends the first target
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(2);
  while (fc.moves.load() < 1 && std::chrono::steady_clock::now() < until) std::this_thread::yield();
  EXPECT_EQ(fc.moves.load(), 1);
  EXPECT_EQ(eng.cycles(), 1);
  const std::vector<std::string> got = fc.calls();
  ASSERT_GE(got.size(), 2u);
  EXPECT_EQ(got.back(), "slvChangeMode");  // slave mode was the set-up's last call before the first target
}
