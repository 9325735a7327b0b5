#include "densort/drives/link.hpp"
#include "densort/error.hpp"

#include <arpa/inet.h>
#include <errno.h>
#include <fcntl.h>
#include <netdb.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cstring>
#include <stdexcept>
#include <utility>

#include "wire.hpp"

namespace densort {

namespace {

sockaddr_in resolve(const std::string& host, int port) {
  if (port < 0 || port > 65535) throw DriveError("link: port " + std::to_string(port) + " out of range");
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<std::uint16_t>(port));
  if (inet_pton(AF_INET, host.c_str(), &a.sin_addr) == 1) return a;
  addrinfo hints{}, *res = nullptr;
  hints.ai_family = AF_INET;
  if (getaddrinfo(host.c_str(), nullptr, &hints, &res) != 0 || !res)
    throw DriveError("link: cannot resolve host '" + host + "'");
  a.sin_addr = reinterpret_cast<sockaddr_in*>(res->ai_addr)->sin_addr;
  freeaddrinfo(res);
  return a;
}

void set_nonblocking(int fd) { fcntl(fd, F_SETFL, fcntl(fd, F_GETFL, 0) | O_NONBLOCK); }
void set_nodelay(int fd) {
  int one = 1;
  setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
}
std::string where(const std::string& host, int port) { return host + ":" + std::to_string(port); }

int bound_port(int fd) {
  sockaddr_in a{};
  socklen_t n = sizeof a;
  getsockname(fd, reinterpret_cast<sockaddr*>(&a), &n);
  return ntohs(a.sin_port);
}

}  // namespace

Transport parse_transport(const std::string& s) {
  if (s == "udp") return Transport::kUdp;
  if (s == "tcp") return Transport::kTcp;
  throw ConfigError("transport must be 'udp' or 'tcp', not '" + s + "'");
}

FrameLink::FrameLink(FrameLink&& o) noexcept { *this = std::move(o); }
FrameLink& FrameLink::operator=(FrameLink&& o) noexcept {
  if (this != &o) {
    this->~FrameLink();
    t_ = o.t_;
    server_ = o.server_;
    fd_ = std::exchange(o.fd_, -1);
    peer_fd_ = std::exchange(o.peer_fd_, -1);
    port_ = o.port_;
    peer_ = o.peer_;
    udp_peer_known_ = o.udp_peer_known_;
    last_from_ = o.last_from_;
    last_from_peer_ = o.last_from_peer_;
    last_cand_ = o.last_cand_;
    for (int i = 0; i < kCandidates; ++i) {
      cand_[i] = o.cand_[i];
      o.cand_[i] = Candidate{};
    }
    framing_ = o.framing_;
    buf_ = std::exchange(o.buf_, nullptr);
    have_ = std::exchange(o.have_, 0);
    skipped_ = o.skipped_;
    oversized_ = o.oversized_;
  }
  return *this;
}
FrameLink::~FrameLink() {
  for (Candidate& c : cand_) {
    if (c.fd >= 0) ::close(c.fd);
    delete[] c.buf;
    c = Candidate{};
  }
  if (peer_fd_ >= 0) ::close(peer_fd_);
  if (fd_ >= 0) ::close(fd_);
  delete[] buf_;
  fd_ = peer_fd_ = -1;
  buf_ = nullptr;
}

FrameLink FrameLink::connect(Transport t, const std::string& host, int port, double timeout_s, FrameLength framing) {
  FrameLink l;
  l.t_ = t;
  l.framing_ = framing;
  const sockaddr_in a = resolve(host, port);
  l.fd_ = ::socket(AF_INET, t == Transport::kUdp ? SOCK_DGRAM : SOCK_STREAM, 0);
  if (l.fd_ < 0) throw DriveError("link: socket(): " + std::string(std::strerror(errno)));
  if (t == Transport::kUdp) {
    int sz = 1 << 20;
    setsockopt(l.fd_, SOL_SOCKET, SO_RCVBUF, &sz, sizeof sz);
    if (::connect(l.fd_, reinterpret_cast<const sockaddr*>(&a), sizeof a) != 0)
      throw DriveError("link: udp connect " + where(host, port) + ": " + std::strerror(errno));
    set_nonblocking(l.fd_);
  } else {
    set_nonblocking(l.fd_);
    int rc = ::connect(l.fd_, reinterpret_cast<const sockaddr*>(&a), sizeof a);
    if (rc != 0 && errno != EINPROGRESS)
      throw DriveError("link: tcp connect " + where(host, port) + ": " + std::strerror(errno));
    if (rc != 0) {
      pollfd p{l.fd_, POLLOUT, 0};
      rc = ::poll(&p, 1, static_cast<int>(timeout_s * 1000));
      int err = 0;
      socklen_t n = sizeof err;
      getsockopt(l.fd_, SOL_SOCKET, SO_ERROR, &err, &n);
      if (rc <= 0 || err != 0)
        throw DriveError("link: tcp connect " + where(host, port) + ": " +
                         (rc <= 0 ? std::string("timed out") : std::string(std::strerror(err))));
    }
    set_nodelay(l.fd_);
    l.buf_ = new std::uint8_t[kBuf];
  }
  l.port_ = port;
  return l;
}

FrameLink FrameLink::listen(Transport t, const std::string& host, int port, FrameLength framing) {
  FrameLink l;
  l.t_ = t;
  l.server_ = true;
  l.framing_ = framing;
  const sockaddr_in a = resolve(host, port);
  l.fd_ = ::socket(AF_INET, t == Transport::kUdp ? SOCK_DGRAM : SOCK_STREAM, 0);
  if (l.fd_ < 0) throw DriveError("link: socket(): " + std::string(std::strerror(errno)));
  if (t == Transport::kTcp) {
    // TCP: re-bind over TIME_WAIT after a restart; Linux never lets a second
    // socket listen on the port this way. UDP gets no SO_REUSEADDR: with it,
    // any user's socket could bind the same port and take the datagrams.
    int one = 1;
    setsockopt(l.fd_, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
  } else {
    int sz = 1 << 20;
    setsockopt(l.fd_, SOL_SOCKET, SO_RCVBUF, &sz, sizeof sz);
  }
  if (::bind(l.fd_, reinterpret_cast<const sockaddr*>(&a), sizeof a) != 0)
    throw DriveError("link: bind " + where(host, port) + ": " + std::strerror(errno));
  if (t == Transport::kTcp && ::listen(l.fd_, 4) != 0)
    throw DriveError("link: listen " + where(host, port) + ": " + std::strerror(errno));
  set_nonblocking(l.fd_);
  if (t == Transport::kTcp) {
    l.buf_ = new std::uint8_t[kBuf];
    for (Candidate& c : l.cand_) c.buf = new std::uint8_t[kBuf];
  }
  l.port_ = bound_port(l.fd_);
  return l;
}

bool FrameLink::has_peer() const noexcept {
  if (!server_) return fd_ >= 0;
  return t_ == Transport::kUdp ? udp_peer_known_ : peer_fd_ >= 0;
}

void FrameLink::drop_peer() noexcept {
  if (peer_fd_ >= 0) ::close(peer_fd_);
  peer_fd_ = -1;
  udp_peer_known_ = false;
  have_ = 0;
}

void FrameLink::accept_pending() noexcept {
  if (!server_ || t_ != Transport::kTcp) return;
  const std::int64_t now = wire::mono_ns();
  for (Candidate& c : cand_)  // a candidate that never became the peer is closed
    if (c.fd >= 0 && now - c.since_ns > static_cast<std::int64_t>(kCandidateSeconds * 1e9)) {
      ::close(c.fd);
      c.fd = -1;
      c.have = 0;
    }
  for (;;) {
    const int fd = ::accept(fd_, nullptr, nullptr);
    if (fd < 0) return;
    Candidate* slot = nullptr;
    for (Candidate& c : cand_)
      if (c.fd < 0) {
        slot = &c;
        break;
      }
    if (!slot) {  // no room: the newest waits nowhere (the established peer is kept)
      ::close(fd);
      continue;
    }
    set_nonblocking(fd);
    set_nodelay(fd);
    slot->fd = fd;
    slot->since_ns = now;
    slot->have = 0;
  }
}

void FrameLink::promote() noexcept {
  if (!server_) return;
  if (t_ == Transport::kUdp) {
    peer_ = last_from_;
    udp_peer_known_ = true;
    last_from_peer_ = true;
    return;
  }
  if (last_cand_ < 0 || cand_[last_cand_].fd < 0) return;
  Candidate& c = cand_[last_cand_];
  if (peer_fd_ >= 0) ::close(peer_fd_);
  peer_fd_ = c.fd;
  std::memcpy(buf_, c.buf, c.have);  // what followed the promoted frame
  have_ = c.have;
  c.fd = -1;
  c.have = 0;
  last_cand_ = -1;
  last_from_peer_ = true;
}

bool FrameLink::send_to(const std::uint8_t* p, std::size_t n, const sockaddr_in& to) noexcept {
  if (t_ != Transport::kUdp || !server_) return send(p, n);
  const ssize_t rc = ::sendto(fd_, p, n, MSG_DONTWAIT, reinterpret_cast<const sockaddr*>(&to), sizeof to);
  return rc >= 0 || errno == EAGAIN || errno == EWOULDBLOCK || errno == ENOBUFS || errno == ECONNREFUSED;
}

bool FrameLink::send(const std::uint8_t* p, std::size_t n) noexcept {
  if (t_ == Transport::kUdp) {
    ssize_t rc;
    if (server_) {
      if (!udp_peer_known_) return false;
      rc = ::sendto(fd_, p, n, MSG_DONTWAIT, reinterpret_cast<const sockaddr*>(&peer_), sizeof peer_);
    } else {
      rc = ::send(fd_, p, n, MSG_DONTWAIT);
    }
    if (rc < 0) return errno == EAGAIN || errno == EWOULDBLOCK || errno == ENOBUFS ? true : (server_ ? true : false);
    return true;
  }
  accept_pending();
  const int fd = server_ ? peer_fd_ : fd_;
  if (fd < 0) return false;
  const ssize_t rc = ::send(fd, p, n, MSG_DONTWAIT | MSG_NOSIGNAL);
  if (rc < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) return true;  // dropped, link alive
  if (rc < 0) {
    if (server_) drop_peer();
    return false;
  }
  return true;  // a partial send on loopback at these sizes does not happen; the framer resyncs if it does
}

long FrameLink::recv(std::uint8_t* out, std::size_t cap) noexcept {
  if (fd_ < 0) return -1;
  return t_ == Transport::kUdp ? recv_udp(out, cap) : recv_tcp(out, cap);
}

long FrameLink::recv_udp(std::uint8_t* out, std::size_t cap) noexcept {
  for (;;) {
    sockaddr_in from{};
    socklen_t fl = sizeof from;
    const ssize_t rc =
        server_ ? ::recvfrom(fd_, out, cap, MSG_DONTWAIT | MSG_TRUNC, reinterpret_cast<sockaddr*>(&from), &fl)
                : ::recv(fd_, out, cap, MSG_DONTWAIT | MSG_TRUNC);
    if (rc < 0) {
      if (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR) return 0;
      if (server_) return 0;  // an ICMP error for an old peer: the server stays up
      return -1;              // ECONNREFUSED: the peer is gone
    }
    if (server_) {
      last_from_ = from;
      last_from_peer_ =
          udp_peer_known_ && from.sin_addr.s_addr == peer_.sin_addr.s_addr && from.sin_port == peer_.sin_port;
    }
    if (static_cast<std::size_t>(rc) > cap) {
      ++oversized_;
      continue;
    }
    if (rc == 0) continue;
    return static_cast<long>(rc);
  }
}

/// Read what fd has into buf and cut one frame from it; `closed` when the
/// connection ended (the frames still buffered are returned first).
long FrameLink::frame_from(int fd, std::uint8_t* buf, std::size_t& have, std::uint8_t* out, std::size_t cap,
                           bool& closed) noexcept {
  closed = false;
  if (have < kBuf) {
    const ssize_t rc = ::recv(fd, buf + have, kBuf - have, MSG_DONTWAIT);
    if (rc > 0) have += static_cast<std::size_t>(rc);
    else if (rc == 0) closed = true;
    else if (errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR) closed = true;
  }
  for (;;) {
    if (have == 0) break;
    const long need = framing_ ? framing_(buf, have) : static_cast<long>(have);
    if (need < 0) {  // not a frame start: resynchronise one byte later
      std::memmove(buf, buf + 1, --have);
      ++skipped_;
      continue;
    }
    if (need == 0 || static_cast<std::size_t>(need) > have) {
      if (need > 0 && static_cast<std::size_t>(need) > kBuf) {  // cannot ever fit
        have = 0;
        ++oversized_;
      }
      break;
    }
    const std::size_t n = static_cast<std::size_t>(need);
    long result = 0;
    if (n <= cap) {
      std::memcpy(out, buf, n);
      result = static_cast<long>(n);
    } else {
      ++oversized_;
    }
    std::memmove(buf, buf + n, have - n);
    have -= n;
    if (result > 0) return result;
  }
  return 0;
}

long FrameLink::recv_tcp(std::uint8_t* out, std::size_t cap) noexcept {
  accept_pending();
  bool closed = false;
  if (!server_) {
    const long r = frame_from(fd_, buf_, have_, out, cap, closed);
    return r > 0 ? r : (closed ? -1 : 0);
  }
  if (peer_fd_ >= 0) {
    const long r = frame_from(peer_fd_, buf_, have_, out, cap, closed);
    if (r > 0) {
      last_from_peer_ = true;
      last_cand_ = -1;
      return r;
    }
    if (closed) drop_peer();
  }
  for (int i = 0; i < kCandidates; ++i) {
    Candidate& c = cand_[i];
    if (c.fd < 0) continue;
    const long r = frame_from(c.fd, c.buf, c.have, out, cap, closed);
    if (r > 0) {
      last_from_peer_ = false;
      last_cand_ = i;
      return r;
    }
    if (closed) {
      ::close(c.fd);
      c.fd = -1;
      c.have = 0;
    }
  }
  return 0;
}

bool FrameLink::wait(long timeout_ns) noexcept {
  if (fd_ < 0) return false;
  if (t_ == Transport::kTcp && have_ > 0) return true;
  pollfd p[2 + kCandidates];
  int np = 0;
  p[np++] = pollfd{fd_, POLLIN, 0};  // UDP socket, TCP client socket, or listener
  if (server_ && t_ == Transport::kTcp) {
    if (peer_fd_ >= 0) p[np++] = pollfd{peer_fd_, POLLIN, 0};
    for (const Candidate& c : cand_)
      if (c.fd >= 0) p[np++] = pollfd{c.fd, POLLIN, 0};
  }
  timespec ts{timeout_ns / 1000000000L, timeout_ns % 1000000000L};
  return ::ppoll(p, static_cast<nfds_t>(np), &ts, nullptr) > 0;
}

}  // namespace densort
