#include "tcp_clients.hpp"

#include <arpa/inet.h>
#include <errno.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cstring>
#include <stdexcept>

#include "densort/drives/bcap.hpp"

namespace densort::emu {

void TcpClients::listen(const std::string& host, int port) {
  close_all();
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<std::uint16_t>(port));
  const std::string where = host + ":" + std::to_string(port);
  if (inet_pton(AF_INET, host.c_str(), &a.sin_addr) != 1) throw std::runtime_error("tcp: bad address " + where);
  fd_ = ::socket(AF_INET, SOCK_STREAM | SOCK_NONBLOCK, 0);
  if (fd_ < 0) throw std::runtime_error("tcp: socket(): " + std::string(std::strerror(errno)));
  int one = 1;  // re-bind over TIME_WAIT after a restart (Linux never lets a second socket listen so)
  setsockopt(fd_, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
  if (::bind(fd_, reinterpret_cast<const sockaddr*>(&a), sizeof a) != 0 || ::listen(fd_, kMax) != 0) {
    const std::string why = std::strerror(errno);
    close_all();
    throw std::runtime_error("tcp: bind " + where + ": " + why);
  }
  socklen_t n = sizeof a;
  getsockname(fd_, reinterpret_cast<sockaddr*>(&a), &n);
  port_ = ntohs(a.sin_port);
}

void TcpClients::close_all() noexcept {
  for (Conn& c : conns_) {
    if (c.fd >= 0) ::close(c.fd);
    c.fd = -1;
    c.have = 0;
    c.closed = false;
  }
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
}

int TcpClients::poll_fds(pollfd* p) const noexcept {
  if (fd_ < 0) return 0;
  int np = 0;
  p[np++] = pollfd{fd_, POLLIN, 0};
  for (const Conn& c : conns_) {
    if (c.fd < 0) continue;
    if (c.have >= 5 && bcap::peek_length(c.buf, c.have) > 0 &&
        static_cast<std::size_t>(bcap::peek_length(c.buf, c.have)) <= c.have)
      return -1;
    p[np++] = pollfd{c.fd, POLLIN, 0};
  }
  return np;
}

void TcpClients::accept_pending() noexcept {
  for (;;) {
    const int fd = ::accept4(fd_, nullptr, nullptr, SOCK_NONBLOCK);
    if (fd < 0) return;
    Conn* slot = nullptr;
    for (Conn& c : conns_)
      if (c.fd < 0 && !c.closed) {
        slot = &c;
        break;
      }
    if (!slot) {  // as many clients as the emulator serves: refused
      ::close(fd);
      ++refused_;
      continue;
    }
    int one = 1;
    setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
    slot->fd = fd;
    slot->have = 0;
  }
}

void TcpClients::drop(Conn& c) noexcept {
  ::close(c.fd);
  c.fd = -1;
  c.have = 0;
  c.closed = true;
}

long TcpClients::frame(Conn& c, std::uint8_t* out, std::size_t cap) noexcept {
  if (c.have < kBuf) {
    const ssize_t rc = ::recv(c.fd, c.buf + c.have, kBuf - c.have, MSG_DONTWAIT);
    if (rc > 0) c.have += static_cast<std::size_t>(rc);
    else if (rc == 0 || (errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR)) {
      drop(c);  // the peer closed (what it sent before is not served: its objects go)
      return 0;
    }
  }
  while (c.have > 0) {
    const long need = bcap::peek_length(c.buf, c.have);
    if (need < 0) {  // not a packet start: resynchronise one byte later
      std::memmove(c.buf, c.buf + 1, --c.have);
      continue;
    }
    if (need == 0 || static_cast<std::size_t>(need) > c.have) return 0;
    const std::size_t n = static_cast<std::size_t>(need);
    const bool fits = n <= cap;
    if (fits) std::memcpy(out, c.buf, n);
    std::memmove(c.buf, c.buf + n, c.have - n);
    c.have -= n;
    if (fits) return static_cast<long>(n);
  }
  return 0;
}

long TcpClients::recv(std::uint8_t* out, std::size_t cap, int& conn) noexcept {
  if (fd_ < 0) return 0;
  accept_pending();
  for (int k = 0; k < kMax; ++k) {  // round robin: no connection starves the others
    const int i = (next_ + k) % kMax;
    if (conns_[i].fd < 0) continue;
    if (const long n = frame(conns_[i], out, cap); n > 0) {
      conn = i;
      next_ = (i + 1) % kMax;
      return n;
    }
  }
  return 0;
}

bool TcpClients::send(int conn, const std::uint8_t* p, std::size_t n) noexcept {
  if (conn < 0 || conn >= kMax || conns_[conn].fd < 0) return false;
  const ssize_t rc = ::send(conns_[conn].fd, p, n, MSG_DONTWAIT | MSG_NOSIGNAL);
  if (rc < 0 && errno != EAGAIN && errno != EWOULDBLOCK) {
    drop(conns_[conn]);
    return false;
  }
  return true;  // a full buffer drops the frame; on loopback at these sizes a partial send does not happen
}

int TcpClients::take_closed() noexcept {
  for (int i = 0; i < kMax; ++i)
    if (conns_[i].closed) {
      conns_[i].closed = false;
      return i;
    }
  return -1;
}

}  // namespace densort::emu
