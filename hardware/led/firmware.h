#pragma once
// The LED sphere controller's firmware logic (protocol v1, docs/led-protocol.md), written as the
// firmware would be: a line handler and a time step, both driven by the caller's clock. The
// emulator runs it on a pseudo-terminal; tests drive it directly with chosen times. Plain C++.
#include <array>
#include <cstdint>
#include <functional>
#include <string>
#include <string_view>
#include <vector>

#include "hardware/led/protocol.h"

namespace skin::led {

using Micros = std::int64_t;  // the controller's monotonic clock, in microseconds

struct FirmwareOptions {
  std::string uid = "EMU-00000001";
  std::string firmwareVersion = "1.0.0";
  double ambientC = 25.0;
  double riseAtFullC = 20.0;  // a board's steady-state rise above ambient at full duty
  double thermalTauS = 30.0;  // first-order thermal time constant
  double overTemperatureC = 70.0;
  double blueLimit = 30.0;    // full-intensity blue seconds allowed ...
  double blueWindowS = 60.0;  // ... within this (leaky) window
  double supplyV = 24.0;
  // Cameras' X-sync after the fire edge: 97 ± 7 ms, as published for a cable release.
  std::array<Micros, kCameraOutputs> shutterLagUs = {97000, 91000,  103000, 95000, 99000,
                                                     93000, 101000, 96000,  98000};
  // Throws skin::Error naming the field and the value.
  void check() const;
};

class LedFirmware {
 public:
  explicit LedFirmware(FirmwareOptions options = {});

  // What one request sends back, in this order: the events that fell due before it, its reply,
  // and the events it caused.
  struct Response {
    std::vector<std::string> due;
    std::string reply;
    std::vector<std::string> caused;
    std::vector<std::string> lines() const;  // all of them, in order
  };
  // One request line (without its LF) at time `now`.
  Response handle(std::string_view line, Micros now);
  // Advances the clock: the events that became due (sequence steps, X-sync, faults, watchdog).
  std::vector<std::string> advance(Micros now);

  const std::array<std::uint32_t, kChannelCount>& levels() const { return levels_; }
  const std::array<double, kChannelCount>& temperatures() const { return temperature_; }
  unsigned faults() const { return faults_; }
  bool running() const { return !timeline_.empty(); }
  double blueDose() const { return blueDose_; }
  // Fault injection: the boards' ambient temperature (e.g. a failed fan).
  void setAmbient(double celsius) { options_.ambientC = celsius; }
  // Called at each camera's X-sync (its shutter opening) with the levels lit at that moment:
  // the camera emulators photograph the sphere through it (hardware triggering).
  using ShutterListener =
      std::function<void(int camera, const std::array<std::uint32_t, kChannelCount>& levels)>;
  void setShutterListener(ShutterListener listener) { shutterListener_ = std::move(listener); }

 private:
  struct Step {
    int preset = 0;
    Micros settleUs = 0, holdUs = 0;
    unsigned cameras = 0;  // fire mask
  };
  struct Action {
    Micros at = 0;
    enum class Kind { Recall, Fire, XSync, Dark, Done } kind = Kind::Recall;
    int step = 0, camera = 0;
  };
  using Levels = std::array<std::uint32_t, kChannelCount>;

  // A request being executed: the events it causes are appended to `events`.
  struct Call {
    const Request& r;
    Micros now;
    std::vector<std::string>& events;
  };
  std::string execute(const Request& r, Micros now, std::vector<std::string>& events);
  static void noArgs(const Request& r);
  void requireIdle() const;
  std::string onHello(const Call& call);
  std::string onPing(const Call& call);
  std::string onStatus(const Call& call);
  std::string onSetLevels(const Call& call);
  std::string onGain(const Call& call);
  std::string onPreset(const Call& call);
  std::string onOff(const Call& call);
  std::string onSequence(const Call& call);
  std::string onRun(const Call& call);
  std::string onAbort(const Call& call);
  std::string onWatchdog(const Call& call);
  std::string onClear(const Call& call);
  Levels levelsFrom(const Fields& fields, bool weights) const;
  void apply(const Levels& levels, int preset);  // the one place outputs change: atomic
  void lightsOff(Micros now, std::vector<std::string>& events, const char* why);
  void requireNoFault(const Levels& next) const;
  void updatePhysics(Micros now, std::vector<std::string>& events);

  FirmwareOptions options_;
  Levels levels_{};
  int preset_ = 0;  // -1: levels set directly
  std::array<Levels, kMaxPreset + 1> presets_{};
  std::array<bool, kMaxPreset + 1> defined_{};
  std::array<double, kChannelCount> gain_;
  std::array<double, kChannelCount> temperature_;
  double blueDose_ = 0;
  unsigned faults_ = 0;
  Micros physicsAt_ = 0;
  Micros lastRequest_ = 0;
  Micros watchdogUs_ = 0;  // 0: off
  bool watchdogTripped_ = false;
  std::vector<Step> sequence_;
  std::vector<Action> timeline_;  // pending actions of a running sequence, in time order
  ShutterListener shutterListener_;
};

}  // namespace skin::led
