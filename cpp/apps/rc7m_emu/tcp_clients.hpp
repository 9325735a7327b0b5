// b-CAP over TCP for the emulated controller: a listener and up to kMax
// connections at once, each its own client (Denso's server serves up to 20; its
// ROS driver opens one, or two with its ACT service over TCP too). Frames are
// cut by b-CAP's length field (bcap::peek_length). Listening allocates nothing
// later: the buffers are the object's own; recv/send/poll are non-blocking.
#pragma once

#include <poll.h>

#include <cstddef>
#include <cstdint>
#include <string>

namespace densort::emu {

class TcpClients {
 public:
  static constexpr int kMax = 4;
  TcpClients() = default;
  TcpClients(const TcpClients&) = delete;
  TcpClients& operator=(const TcpClients&) = delete;
  ~TcpClients() { close_all(); }

  /// Listen on host:port (0: any free port); throws std::runtime_error naming it.
  void listen(const std::string& host, int port);
  void close_all() noexcept;
  bool open() const noexcept { return fd_ >= 0; }
  int port() const noexcept { return port_; }
  /// The listener and the connections into p (at most 1 + kMax); their number, or -1
  /// if a whole frame is buffered already (ready now).
  int poll_fds(pollfd* p) const noexcept;
  /// The next frame from any connection into out: its length (> 0), or 0 if none;
  /// `conn` its connection (0 .. kMax-1). Accepts new connections first.
  long recv(std::uint8_t* out, std::size_t cap, int& conn) noexcept;
  /// One frame to connection conn; false if it is gone.
  bool send(int conn, const std::uint8_t* p, std::size_t n) noexcept;
  /// A connection that ended since the last call (its index), or -1.
  int take_closed() noexcept;
  std::uint64_t refused() const noexcept { return refused_; }

 private:
  static constexpr std::size_t kBuf = 16384;
  struct Conn {
    int fd = -1;
    bool closed = false;  // ended, not reported by take_closed() yet
    std::size_t have = 0;
    std::uint8_t buf[kBuf];
  };
  void accept_pending() noexcept;
  long frame(Conn& c, std::uint8_t* out, std::size_t cap) noexcept;
  void drop(Conn& c) noexcept;
  int fd_ = -1, port_ = 0, next_ = 0;
  std::uint64_t refused_ = 0;
  Conn conns_[kMax];
};

}  // namespace densort::emu
