#include "densort/drives/link.hpp"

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

namespace densort {

namespace {

sockaddr_in resolve(const std::string& host, int port) {
  if (port < 0 || port > 65535) throw std::runtime_error("link: port " + std::to_string(port) + " out of range");
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<std::uint16_t>(port));
  if (inet_pton(AF_INET, host.c_str(), &a.sin_addr) == 1) return a;
  addrinfo hints{}, *res = nullptr;
  hints.ai_family = AF_INET;
  if (getaddrinfo(host.c_str(), nullptr, &hints, &res) != 0 || !res)
    throw std::runtime_error("link: cannot resolve host '" + host + "'");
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
  throw std::invalid_argument("transport must be 'udp' or 'tcp', not '" + s + "'");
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
    framing_ = o.framing_;
    buf_ = std::exchange(o.buf_, nullptr);
    have_ = std::exchange(o.have_, 0);
    skipped_ = o.skipped_;
    oversized_ = o.oversized_;
  }
  return *this;
}
FrameLink::~FrameLink() {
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
  if (l.fd_ < 0) throw std::runtime_error("link: socket(): " + std::string(std::strerror(errno)));
  if (t == Transport::kUdp) {
    int sz = 1 << 20;
    setsockopt(l.fd_, SOL_SOCKET, SO_RCVBUF, &sz, sizeof sz);
    if (::connect(l.fd_, reinterpret_cast<const sockaddr*>(&a), sizeof a) != 0)
      throw std::runtime_error("link: udp connect " + where(host, port) + ": " + std::strerror(errno));
    set_nonblocking(l.fd_);
  } else {
    set_nonblocking(l.fd_);
    int rc = ::connect(l.fd_, reinterpret_cast<const sockaddr*>(&a), sizeof a);
    if (rc != 0 && errno != EINPROGRESS)
      throw std::runtime_error("link: tcp connect " + where(host, port) + ": " + std::strerror(errno));
    if (rc != 0) {
      pollfd p{l.fd_, POLLOUT, 0};
      rc = ::poll(&p, 1, static_cast<int>(timeout_s * 1000));
      int err = 0;
      socklen_t n = sizeof err;
      getsockopt(l.fd_, SOL_SOCKET, SO_ERROR, &err, &n);
      if (rc <= 0 || err != 0)
        throw std::runtime_error("link: tcp connect " + where(host, port) + ": " +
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
  if (l.fd_ < 0) throw std::runtime_error("link: socket(): " + std::string(std::strerror(errno)));
  int one = 1;
  setsockopt(l.fd_, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
  if (t == Transport::kUdp) {
    int sz = 1 << 20;
    setsockopt(l.fd_, SOL_SOCKET, SO_RCVBUF, &sz, sizeof sz);
  }
  if (::bind(l.fd_, reinterpret_cast<const sockaddr*>(&a), sizeof a) != 0)
    throw std::runtime_error("link: bind " + where(host, port) + ": " + std::strerror(errno));
  if (t == Transport::kTcp && ::listen(l.fd_, 4) != 0)
    throw std::runtime_error("link: listen " + where(host, port) + ": " + std::strerror(errno));
  set_nonblocking(l.fd_);
  if (t == Transport::kTcp) l.buf_ = new std::uint8_t[kBuf];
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
  const int c = ::accept(fd_, nullptr, nullptr);
  if (c < 0) return;
  if (peer_fd_ >= 0) ::close(peer_fd_);  // the newest connection wins
  peer_fd_ = c;
  set_nonblocking(c);
  set_nodelay(c);
  have_ = 0;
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
    const ssize_t rc = server_ ? ::recvfrom(fd_, out, cap, MSG_DONTWAIT | MSG_TRUNC, reinterpret_cast<sockaddr*>(&from), &fl)
                               : ::recv(fd_, out, cap, MSG_DONTWAIT | MSG_TRUNC);
    if (rc < 0) {
      if (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR) return 0;
      if (server_) return 0;  // an ICMP error for an old peer: the server stays up
      return -1;              // ECONNREFUSED: the peer is gone
    }
    if (server_) {
      peer_ = from;
      udp_peer_known_ = true;
    }
    if (static_cast<std::size_t>(rc) > cap) {
      ++oversized_;
      continue;
    }
    if (rc == 0) continue;
    return static_cast<long>(rc);
  }
}

long FrameLink::recv_tcp(std::uint8_t* out, std::size_t cap) noexcept {
  accept_pending();
  const int fd = server_ ? peer_fd_ : fd_;
  if (fd < 0) return server_ ? 0 : -1;
  bool closed = false;
  if (have_ < kBuf) {
    const ssize_t rc = ::recv(fd, buf_ + have_, kBuf - have_, MSG_DONTWAIT);
    if (rc > 0) have_ += static_cast<std::size_t>(rc);
    else if (rc == 0) closed = true;
    else if (errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR) closed = true;
  }
  for (;;) {
    if (have_ == 0) break;
    const long need = framing_ ? framing_(buf_, have_) : static_cast<long>(have_);
    if (need < 0) {  // not a frame start: resynchronise one byte later
      std::memmove(buf_, buf_ + 1, --have_);
      ++skipped_;
      continue;
    }
    if (need == 0 || static_cast<std::size_t>(need) > have_) {
      if (need > 0 && static_cast<std::size_t>(need) > kBuf) {  // cannot ever fit
        have_ = 0;
        ++oversized_;
      }
      break;
    }
    const std::size_t n = static_cast<std::size_t>(need);
    long result = 0;
    if (n <= cap) {
      std::memcpy(out, buf_, n);
      result = static_cast<long>(n);
    } else {
      ++oversized_;
    }
    std::memmove(buf_, buf_ + n, have_ - n);
    have_ -= n;
    if (result > 0) return result;
  }
  if (closed) {
    if (server_) {
      drop_peer();
      return 0;
    }
    return -1;
  }
  return 0;
}

bool FrameLink::wait(long timeout_ns) noexcept {
  if (fd_ < 0) return false;
  if (t_ == Transport::kTcp && have_ > 0) return true;
  pollfd p[2];
  int np = 0;
  const int fd = (server_ && t_ == Transport::kTcp && peer_fd_ >= 0) ? peer_fd_ : fd_;
  p[np++] = pollfd{fd, POLLIN, 0};
  if (fd != fd_) p[np++] = pollfd{fd_, POLLIN, 0};
  timespec ts{timeout_ns / 1000000000L, timeout_ns % 1000000000L};
  return ::ppoll(p, static_cast<nfds_t>(np), &ts, nullptr) > 0;
}

}  // namespace densort
