#pragma once
// The firmware emulator on a pseudo-terminal: `skinstudio led emulate --pty` and the tests serve
// LedFirmware on the master side while the host opens the slave like a USB CDC device. Faults
// can be injected to exercise the host's timeouts, retries and reconnects. POSIX, no Qt.
#include <atomic>
#include <filesystem>
#include <functional>
#include <random>
#include <string>

#include "hardware/led/firmware.h"

namespace skin::led {

struct FaultSpec {
  double dropReplies = 0;   // probability that a reply is not sent
  double garbage = 0;       // probability of a junk line before a reply
  Micros delayUs = 0;       // every reply and event this late
  int disconnectAfter = 0;  // unplug (and replug after 300 ms) after this many requests; 0: never
  double overTemperatureAfterS = 0;  // the boards' ambient jumps to 95 °C after this; 0: never
  unsigned seed = 1;

  // "drop=0.2,garbage=0.1,delay=50ms,disconnect-after=10,overtemp-after=5s,seed=7"; "" is none.
  static FaultSpec parse(std::string_view text);
  // Throws skin::Error naming the field and the value (probabilities in 0..1, the delay in
  // 0..3600 s, counts and times not negative).
  void check() const;
};

class PtyEmulator {
 public:
  // With a `link`, the device is also reachable at that path (a symlink, replaced atomically on
  // every replug), as a real device keeps its /dev/serial/by-id name.
  PtyEmulator(FirmwareOptions firmware = {}, FaultSpec faults = {},
              std::filesystem::path link = {});
  ~PtyEmulator();
  PtyEmulator(const PtyEmulator&) = delete;
  PtyEmulator& operator=(const PtyEmulator&) = delete;

  std::string slavePath() const { return slavePath_; }
  // The path a host should open: the link if there is one.
  std::string devicePath() const { return link_.empty() ? slavePath_ : link_.string(); }

  // The levels lit now (any thread), and the camera outputs' shutters (LedFirmware).
  std::array<std::uint32_t, kChannelCount> levels() const;
  void setShutterListener(LedFirmware::ShutterListener listener) {
    firmware_.setShutterListener(std::move(listener));
  }

  // Serves until `stop` is set. `log` gets connection events (replug, faults injected).
  void serve(const std::atomic<bool>& stop,
             const std::function<void(const std::string&)>& log = {});

 private:
  void openPty();
  void closePty();

  FirmwareOptions options_;
  LedFirmware firmware_;
  std::array<std::atomic<std::uint32_t>, kChannelCount> lit_{};  // levels(), updated by serve()
  FaultSpec faults_;
  std::filesystem::path link_;
  std::mt19937 rng_;
  int master_ = -1, slave_ = -1;
  std::string slavePath_;
};

}  // namespace skin::led
