#pragma once
// A PTP/IP responder on loopback for one EmulatedCamera (docs/hardware.md §2.1): the command and
// event connections libgphoto2 opens to one port, TCP_NODELAY, data phases in pieces so that the
// rate and hang faults act mid-download. start()/stop() are a plug and an unplug. POSIX, no Qt.
#include <atomic>
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <string_view>
#include <thread>
#include <utility>

#include "hardware/camera/emulated_camera.h"

namespace skin::camera {

// What the emulator parses of the host's bytes (the fuzz target tests/fuzz/fuzz_ptpip.cpp).
namespace ptpip {
struct Packet {
  std::uint32_t type = 0;
  std::string body;  // after the 8-byte header
};
// The body length and type of an 8-byte PTP/IP header; no length when it is out of range.
std::pair<std::optional<std::size_t>, std::uint32_t> parseHeader(std::string_view header);
// One command from the body of its CommandRequest packet and, for a host → device data phase,
// the StartData and Data/EndData packets `next` reads. Throws skin::Error for a malformed one.
EmulatedCamera::Operation readCommand(std::string_view request,
                                      const std::function<Packet()>& next);
}  // namespace ptpip

class PtpIpServer {
 public:
  // `port` 0 takes a free port. `log` gets connection events (may be empty).
  PtpIpServer(EmulatedCamera& camera, std::uint16_t port,
              std::function<void(const std::string&)> log = {});
  ~PtpIpServer();
  PtpIpServer(const PtpIpServer&) = delete;
  PtpIpServer& operator=(const PtpIpServer&) = delete;

  // Binds 127.0.0.1:port and serves on a thread; throws skin::Error naming the port.
  void start();
  void stop();  // closes every connection and the listening socket (an unplug)
  bool running() const { return thread_.joinable(); }
  std::uint16_t port() const { return port_; }
  // libgphoto2's port string; the event port is repeated (§2.1: it defaults to 15740 otherwise).
  std::string portString() const;

 private:
  void serve();
  void listenOnPort();  // binds and listens on port_ (a free one when 0); throws naming it
  bool stillListening() const;
  bool serveCommand();  // false: the host closed the connection
  void sendPacket(int fd, std::uint32_t type, const std::string& body);
  void sendData(std::uint32_t transaction, const std::string& payload, bool file);
  void closeConnections();

  EmulatedCamera& camera_;
  std::uint16_t port_;
  std::function<void(const std::string&)> log_;
  int listen_ = -1, command_ = -1, event_ = -1;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

}  // namespace skin::camera
