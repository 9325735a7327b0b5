// densort/drives/link.hpp — a non-blocking frame link over UDP or TCP, for
// the RC7M drives and their emulator. UDP: one datagram is one frame. TCP:
// a byte stream cut into frames by a framing function (fixed-size stream
// frames, or b-CAP's length field), TCP_NODELAY on.
//
// Set-up (connect, listen) allocates and may block; send/recv/wait are
// RT-safe: no allocation, non-blocking system calls only (wait() is poll()).
//
// A server has at most one peer, and no frame moves it by itself (once,
// last-sender-wins let any local user take over the RC7M link):
//   UDP: every datagram is returned with from_peer() telling whether it came
//        from the locked peer; the caller locks a sender with lock_peer()
//        (the stream emulator after an authenticated hello), and send() goes
//        to the locked peer only. send_to() answers one sender (b-CAP).
//   TCP: new connections wait as candidates (at most kCandidates, each closed
//        after kCandidateSeconds); their frames come back with from_peer()
//        false, and promote() makes the last one's connection the peer. An
//        established peer is never displaced by a connect.
// The UDP socket is bound without SO_REUSEADDR, so no other socket (of any
// user) can share its port; the TCP listener keeps SO_REUSEADDR, which on
// Linux only allows re-binding over TIME_WAIT, never a second listener.
#pragma once

#include <netinet/in.h>

#include <cstddef>
#include <cstdint>
#include <string>

namespace densort {

enum class Transport { kUdp, kTcp };
/// "udp" | "tcp"; throws std::invalid_argument otherwise.
Transport parse_transport(const std::string& s);

/// How many bytes the frame starting at buf needs: > 0 the length, 0 not
/// known yet (need more bytes), < 0 not a frame start (the link skips a byte).
using FrameLength = long (*)(const std::uint8_t* buf, std::size_t len) noexcept;

class FrameLink {
 public:
  FrameLink() = default;
  FrameLink(const FrameLink&) = delete;
  FrameLink& operator=(const FrameLink&) = delete;
  FrameLink(FrameLink&& o) noexcept;
  FrameLink& operator=(FrameLink&& o) noexcept;
  ~FrameLink();

  /// Client: UDP connects the socket (so a dead peer shows as ECONNREFUSED);
  /// TCP connects within timeout_s. Throws std::runtime_error naming host:port.
  static FrameLink connect(Transport t, const std::string& host, int port, double timeout_s, FrameLength framing);
  /// Server: bind host:port (TCP: listen). See the head comment for peers.
  static FrameLink listen(Transport t, const std::string& host, int port, FrameLength framing);

  /// Send one frame to the peer. False if there is no peer or the link failed
  /// (a full socket buffer counts as a dropped frame, not a failure). RT-safe.
  bool send(const std::uint8_t* p, std::size_t n) noexcept;
  /// Next received frame: its size (> 0), 0 if none is pending, -1 if the
  /// link is down (peer closed or refused). Frames larger than cap are
  /// skipped and counted in oversized(). RT-safe.
  long recv(std::uint8_t* out, std::size_t cap) noexcept;
  /// Block until something is readable or timeout_ns passes. RT-safe.
  bool wait(long timeout_ns) noexcept;

  bool open() const noexcept { return fd_ >= 0; }
  /// The socket (UDP; TCP: the client's, or the server's listener), for a caller that polls several at once.
  int fd() const noexcept { return fd_; }
  bool has_peer() const noexcept;
  Transport transport() const noexcept { return t_; }
  int port() const noexcept { return port_; }  ///< bound / connected port (0 = ephemeral resolved)
  std::uint64_t skipped_bytes() const noexcept { return skipped_; }
  std::uint64_t oversized() const noexcept { return oversized_; }
  /// Server, TCP: drop the current peer (the emulator's "die" is a process exit instead).
  void drop_peer() noexcept;

  /// Server: did the frame recv() returned last come from the peer?
  bool from_peer() const noexcept { return last_from_peer_; }
  /// Server: make the sender of the last frame the peer (UDP: its address;
  /// TCP: its candidate connection, closing the old peer). RT-safe.
  void promote() noexcept;
  /// Server, UDP: the address of the last frame's sender; send_to() answers it.
  const sockaddr_in& last_sender() const noexcept { return last_from_; }
  bool send_to(const std::uint8_t* p, std::size_t n, const sockaddr_in& to) noexcept;
  static constexpr int kCandidates = 4;
  static constexpr double kCandidateSeconds = 2.0;

 private:
  void accept_pending() noexcept;
  long frame_from(int fd, std::uint8_t* buf, std::size_t& have, std::uint8_t* out, std::size_t cap,
                  bool& closed) noexcept;
  long recv_udp(std::uint8_t* out, std::size_t cap) noexcept;
  long recv_tcp(std::uint8_t* out, std::size_t cap) noexcept;
  Transport t_ = Transport::kUdp;
  bool server_ = false;
  int fd_ = -1;       ///< UDP socket, TCP connected socket (client) or listener (server)
  int peer_fd_ = -1;  ///< TCP server: the accepted connection
  int port_ = 0;
  sockaddr_in peer_{};  ///< UDP server: the locked peer
  bool udp_peer_known_ = false;
  sockaddr_in last_from_{};
  bool last_from_peer_ = false;
  int last_cand_ = -1;  ///< TCP server: candidate index of the last frame (-1: the peer)
  struct Candidate {
    int fd = -1;
    std::int64_t since_ns = 0;
    std::uint8_t* buf = nullptr;
    std::size_t have = 0;
  };
  Candidate cand_[kCandidates];
  FrameLength framing_ = nullptr;
  // TCP reassembly buffer
  static constexpr std::size_t kBuf = 65536;
  std::uint8_t* buf_ = nullptr;
  std::size_t have_ = 0;
  std::uint64_t skipped_ = 0, oversized_ = 0;
};

}  // namespace densort
