#include "hardware/camera/ptpip_server.h"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/time.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstring>

#include "core/util/error.h"
#include "hardware/camera/ptp.h"

namespace skin::camera {
namespace {

using namespace ptp;

constexpr int kReadTimeoutMs = 2500;           // libgphoto2's own PTP/IP timeout
constexpr std::size_t kDataPiece = 256 << 10;  // data-phase piece: faults act between pieces
constexpr std::uint32_t kMaxPacket = 64u << 20;

struct ConnectionClosed {};

void readExact(int fd, char* out, std::size_t n) {
  std::size_t got = 0;
  while (got < n) {
    pollfd p{fd, POLLIN, 0};
    const int ready = ::poll(&p, 1, kReadTimeoutMs);
    if (ready <= 0) throw ConnectionClosed{};
    const ssize_t r = ::recv(fd, out + got, n - got, 0);
    if (r <= 0) throw ConnectionClosed{};
    got += static_cast<std::size_t>(r);
  }
}

// One PTP/IP packet: its type and body (after the 8-byte header).
ptpip::Packet readPacket(int fd) {
  char header[8];
  readExact(fd, header, 8);
  const auto [length, type] = ptpip::parseHeader(std::string_view(header, 8));
  if (!length) throw ConnectionClosed{};
  std::string body(*length, '\0');
  if (!body.empty()) readExact(fd, body.data(), body.size());
  return {type, body};
}

void writeAll(int fd, const std::string& bytes) {
  std::size_t sent = 0;
  while (sent < bytes.size()) {
    const ssize_t r = ::send(fd, bytes.data() + sent, bytes.size() - sent, MSG_NOSIGNAL);
    if (r <= 0) {
      if (r < 0 && errno == EINTR) continue;
      throw ConnectionClosed{};
    }
    sent += static_cast<std::size_t>(r);
  }
}

void closeFd(int& fd) {
  if (fd >= 0) ::close(fd);
  fd = -1;
}

}  // namespace

namespace ptpip {

std::pair<std::optional<std::size_t>, std::uint32_t> parseHeader(std::string_view header) {
  Reader h(header, "PTP/IP header");
  const std::uint32_t length = h.u32(), type = h.u32();
  if (length < 8 || length > kMaxPacket) return {std::nullopt, type};
  return {length - 8, type};
}

EmulatedCamera::Operation readCommand(std::string_view request,
                                      const std::function<Packet()>& next) {
  Reader in(request, "PTP/IP command request");
  const std::uint32_t dataPhase = in.u32();
  EmulatedCamera::Operation op;
  op.code = in.u16();
  op.transaction = in.u32();
  while (in.remaining() >= 4) op.params.push_back(in.u32());
  if (dataPhase == 2) {
    // Host → device data: StartData [tid][u64 total], then Data/EndData [tid][bytes].
    const Packet start = next();
    Reader s(start.body, "PTP/IP start data");
    s.u32();
    const std::uint64_t total = s.u64();
    // No property value is this large; a host must not make the camera buffer gigabytes.
    if (total > kMaxPacket) fail("PTP/IP start data: ", total, " bytes is too large");
    while (op.dataIn.size() < total) {
      const Packet piece = next();
      if (piece.body.size() < 4) fail("PTP/IP data: a piece of ", piece.body.size(), " bytes");
      op.dataIn.append(piece.body, 4, std::string::npos);
      if (piece.type == EndData) break;
    }
  }
  return op;
}

}  // namespace ptpip

PtpIpServer::PtpIpServer(EmulatedCamera& camera, std::uint16_t port,
                         std::function<void(const std::string&)> log)
    : camera_(camera), port_(port), log_(std::move(log)) {}

PtpIpServer::~PtpIpServer() {
  stop();
}

std::string PtpIpServer::portString() const {
  return concat("ptpip:127.0.0.1:", port_, ":", port_);
}

bool PtpIpServer::stillListening() const {
  if (listen_ < 0) return false;
  int accepting = 0;
  socklen_t size = sizeof accepting;
  sockaddr_in address{};
  socklen_t addressSize = sizeof address;
  return ::getsockopt(listen_, SOL_SOCKET, SO_ACCEPTCONN, &accepting, &size) == 0 && accepting &&
         ::getsockname(listen_, reinterpret_cast<sockaddr*>(&address), &addressSize) == 0 &&
         ntohs(address.sin_port) == port_;
}

void PtpIpServer::start() {
  if (running()) return;
  listenOnPort();
  stop_ = false;
  thread_ = std::thread([this] { serve(); });
}

void PtpIpServer::listenOnPort() {
  listen_ = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (listen_ < 0) fail("camera emulator: socket: ", std::strerror(errno));
  const int one = 1;
  ::setsockopt(listen_, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
  sockaddr_in address{};
  address.sin_family = AF_INET;
  address.sin_port = htons(port_);
  address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (::bind(listen_, reinterpret_cast<sockaddr*>(&address), sizeof address) != 0 ||
      ::listen(listen_, 4) != 0) {
    const std::string why = std::strerror(errno);
    closeFd(listen_);
    fail("camera emulator: cannot listen on 127.0.0.1:", port_, ": ", why);
  }
  socklen_t size = sizeof address;
  ::getsockname(listen_, reinterpret_cast<sockaddr*>(&address), &size);
  port_ = ntohs(address.sin_port);
}

void PtpIpServer::stop() {
  if (!thread_.joinable()) return;
  stop_ = true;
  thread_.join();
  closeConnections();
  closeFd(listen_);
}

void PtpIpServer::closeConnections() {
  closeFd(command_);
  closeFd(event_);
  camera_.resetSession();
}

void PtpIpServer::sendPacket(int fd, std::uint32_t type, const std::string& body) {
  Writer w;
  w.u32(static_cast<std::uint32_t>(8 + body.size())).u32(type).bytes(body);
  writeAll(fd, w.data());
}

void PtpIpServer::sendData(std::uint32_t transaction, const std::string& payload, bool file) {
  sendPacket(command_, StartData, Writer().u32(transaction).u64(payload.size()).take());
  std::size_t at = 0;
  do {
    const std::size_t n = std::min(kDataPiece, payload.size() - at);
    const bool last = at + n == payload.size();
    const double delay = file ? camera_.sendDelaySeconds(n) : 0.0;
    if (delay > 0) std::this_thread::sleep_for(std::chrono::duration<double>(delay));
    Writer w;
    w.u32(transaction).bytes(std::string_view(payload).substr(at, n));
    sendPacket(command_, last ? EndData : Data, w.data());
    at += n;
    if (camera_.hung()) return;  // stops answering mid-transfer
  } while (at < payload.size());
}

bool PtpIpServer::serveCommand() {
  const ptpip::Packet request = readPacket(command_);
  if (request.type != CommandRequest) return true;  // nothing else is expected from the host here
  const EmulatedCamera::Operation op =
      ptpip::readCommand(request.body, [&] { return readPacket(command_); });
  EmulatedCamera::Reply reply = camera_.handle(op);
  if (reply.dataOut) {
    sendData(op.transaction, *reply.dataOut, reply.fileData);
    if (camera_.hung()) return true;
  }
  Writer w;
  w.u16(reply.code).u32(op.transaction);
  for (auto p : reply.params) w.u32(p);
  sendPacket(command_, CommandResponse, w.data());
  return true;
}

void PtpIpServer::serve() {
  auto say = [&](const std::string& s) {
    if (log_) log_(concat(camera_.spec().serial, " :", port_, ": ", s));
  };
  unsigned polls = 0;
  bool relistenFailed = false;
  while (!stop_) {
    if (camera_.hung()) {
      // Stops answering; the connections stay open, as with a camera whose firmware hung.
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
      continue;
    }
    pollfd fds[3] = {{listen_, POLLIN, 0}, {command_, POLLIN, 0}, {event_, POLLIN, 0}};
    ::poll(fds, 3, 5);
    // In-process, the host's libgphoto2 shares this fd table: its error paths can close a
    // descriptor twice, and the number may be ours. A listening socket lost that way is made
    // again; a lost connection is dropped (without closing: the number is no longer ours).
    const bool check = (fds[0].revents & POLLNVAL) || ++polls % 20 == 0;  // ~100 ms
    if (check && !stillListening()) {
      if (listen_ >= 0) say("listening socket lost: listening again");
      listen_ = -1;
      try {
        listenOnPort();
      } catch (const Error& e) {
        if (!relistenFailed) say(e.what());  // once, not at every retry
        relistenFailed = true;
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
        continue;
      }
      relistenFailed = false;
      continue;
    }
    if (fds[1].revents & POLLNVAL) command_ = -1;
    if (fds[2].revents & POLLNVAL) event_ = -1;
    try {
      if (fds[0].revents & POLLIN) {
        int fd = ::accept4(listen_, nullptr, nullptr, SOCK_CLOEXEC);
        if (fd >= 0) {
          const int one = 1;
          ::setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
          // A host that stops reading must not block the camera (or its unplug) forever.
          const timeval sendTimeout{kReadTimeoutMs / 1000, (kReadTimeoutMs % 1000) * 1000};
          ::setsockopt(fd, SOL_SOCKET, SO_SNDTIMEO, &sendTimeout, sizeof sendTimeout);
          try {
            const std::uint32_t type = readPacket(fd).type;
            if (type == InitCommandRequest) {
              closeConnections();  // a new host replaces the old one
              Writer ack;
              ack.u32(1);
              for (int i = 0; i < 16; ++i)
                ack.u8(static_cast<std::uint8_t>(
                    camera_.spec().serial[i % camera_.spec().serial.size()]));
              for (char c : camera_.spec().serial) ack.u16(static_cast<unsigned char>(c));
              ack.u16(0).u16(0).u16(1);  // NUL, version minor 0, major 1
              sendPacket(fd, InitCommandAck, ack.data());
              command_ = fd;
              say("host connected");
            } else if (type == InitEventRequest && command_ >= 0) {
              sendPacket(fd, InitEventAck, {});
              closeFd(event_);
              event_ = fd;
            } else {
              sendPacket(fd, InitFail, Writer().u32(1).take());
              ::close(fd);
            }
          } catch (const ConnectionClosed&) {
            ::close(fd);
          }
        }
      }
      if (command_ >= 0 && (fds[1].revents & (POLLIN | POLLHUP | POLLERR))) serveCommand();
      if (event_ >= 0 && (fds[2].revents & (POLLIN | POLLHUP | POLLERR))) {
        char scratch[64];
        const ssize_t r = ::recv(event_, scratch, sizeof scratch, MSG_DONTWAIT);
        if (r == 0 || (r < 0 && errno != EAGAIN && errno != EINTR)) closeFd(event_);
      }
      if (event_ >= 0)
        for (const auto& e : camera_.takeEvents()) {
          Writer w;
          w.u16(e.code).u32(e.transaction);
          for (auto p : e.params) w.u32(p);
          sendPacket(event_, EventPacket, w.data());
        }
    } catch (const ConnectionClosed&) {
      say("host disconnected");
      closeConnections();
    } catch (const std::exception& e) {
      say(concat("bad request: ", e.what()));
      closeConnections();
    }
  }
}

}  // namespace skin::camera
