#pragma once
// One emulated camera behind the PTP/IP server: the operations libgphoto2's ptp2 camlib needs
// for detection, configuration, capture (generic PTP InitiateCapture, and Canon EOS remote
// release with GetEvent polling), downloads, deletion and live view (docs/hardware.md §2.2-2.3).
// Images come from a renderer (the simulator, emulator_scene.h) under the light the camera sees
// when its shutter opens, so a capture responds to the LED preset. Plain C++, thread-safe: the
// server thread calls handle(), the LED emulator may open the shutter from its own thread.
#include <array>
#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <map>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>
#include <thread>
#include <vector>

namespace skin::camera {

inline constexpr int kLightChannels = 6;  // W27, W40, W57, Red, Green, Blue (led::kChannels)
using LightWeights = std::array<double, kLightChannels>;

// What a renderer is asked for: one file's bytes.
struct ShotRequest {
  int viewpoint = 0;
  LightWeights light{};  // LED weights in [0, 1] of full duty, while the shutter was open
  double exposure = 1;   // ISO × time / N², relative to ISO 100, 1/125 s, f/5.6
  bool raw = false;      // a 16-bit linear TIFF in place of the JPEG (stands in for CR2)
  bool liveView = false;
  std::uint64_t sequence = 0;
};
using ShotRenderer = std::function<std::string(const ShotRequest&)>;
using LightSource = std::function<LightWeights()>;

// Faults a test or an operator injects ("hang-after-bytes=2MiB,rate=4MB/s,card=20MB").
struct CameraFaults {
  std::uint64_t hangAfterBytes = 0;  // stops answering once this much file data was sent; 0: never
  double bytesPerSecond = 0;         // download rate limit; 0: as fast as loopback goes
  std::uint64_t cardBytes = 0;       // card capacity; 0: 32 GB
  static CameraFaults parse(std::string_view text);  // throws skin::Error naming the item
  void check() const;  // throws skin::Error naming the field and the value
};

struct EmulatedCameraSpec {
  std::string serial = "EMU0000001";
  std::string model = "Canon EOS 800D";
  bool canon = false;  // Canon EOS vendor extension (0x0B) in place of a generic PTP camera
  int viewpoint = 0;
  CameraFaults faults;
  void check() const;  // throws skin::Error naming the field and the value
};

class EmulatedCamera {
 public:
  struct Operation {
    std::uint16_t code = 0;
    std::uint32_t transaction = 0;
    std::vector<std::uint32_t> params;
    std::string dataIn;  // host → device data phase
  };
  struct Reply {
    std::uint16_t code = 0x2001;
    std::vector<std::uint32_t> params;
    std::optional<std::string> dataOut;  // device → host data phase
    bool fileData = false;               // dataOut is file data (rate and hang faults act)
  };
  struct Event {
    std::uint16_t code = 0;
    std::uint32_t transaction = 0;
    std::vector<std::uint32_t> params;
  };

  EmulatedCamera(EmulatedCameraSpec spec, ShotRenderer renderer, LightSource light);
  ~EmulatedCamera();
  EmulatedCamera(const EmulatedCamera&) = delete;
  EmulatedCamera& operator=(const EmulatedCamera&) = delete;

  const EmulatedCameraSpec& spec() const { return spec_; }
  Reply handle(const Operation& op);
  // Generic PTP events that became due (sent on the PTP/IP event connection).
  std::vector<Event> takeEvents();
  // A new host session: the Canon property dump is due again at the first GetEvent (§2.3).
  void resetSession();
  // The shutter, fired by the LED controller's camera output (hardware trigger) or by a remote
  // release. The light is read now; rendering happens on the camera's own thread.
  void openShutter();
  void openShutter(const LightWeights& light);  // the light already known (the LED firmware's)
  // True once a hang fault has fired: the server stops answering.
  bool hung() const { return hung_.load(); }
  // Seconds the server should spend sending `bytes` of file data (the rate fault); also counts
  // them towards the hang fault. Only file data counts (GetObject, GetPartialObject, ...).
  double sendDelaySeconds(std::size_t bytes);
  int capturesTaken() const { return captures_.load(); }
  // Blocks until every opened shutter has its file (or `seconds` passed); for tests and shutdown.
  bool waitForRenders(double seconds);

 private:
  struct Object {
    std::uint32_t parent = 0;
    std::uint16_t format = 0;
    std::string name;
    std::string data;
    bool onCard = true;  // false: a Canon capture to the PC, waiting for its transfer
  };
  struct Property {
    std::uint16_t type = 0x0004;
    bool settable = true;
    std::uint32_t value = 0;
    std::vector<std::uint32_t> values;  // enumeration; empty with a range
    std::uint32_t min = 0, max = 0, step = 1;
  };

  Reply standard(const Operation& op);
  Reply canon(const Operation& op, bool& handled);
  std::string deviceInfo() const;
  std::string storageInfo() const;
  std::string objectInfo(const Object& o) const;
  std::string propertyDescription(std::uint16_t code, const Property& p) const;
  std::string canonPropertyDump() const;
  std::uint64_t usedBytes() const;
  std::uint64_t capacity() const;
  double exposure() const;
  std::vector<bool> shotFormats() const;      // per file of a shot: raw?
  void queueShot(const LightWeights& light);  // with mutex_ held
  std::string propertyRecord(std::uint32_t code, std::uint32_t value) const;
  void renderLoop();
  void finishShot(ShotRequest request);  // renders, stores, announces

  EmulatedCameraSpec spec_;
  ShotRenderer renderer_;
  LightSource light_;

  mutable std::mutex mutex_;
  bool sessionOpen_ = false;
  std::map<std::uint32_t, Object> objects_;
  std::uint32_t nextHandle_ = 0x100;
  std::uint64_t sequence_ = 0;                    // shots: the file numbers
  std::uint64_t liveFrames_ = 0;                  // live-view frames
  std::map<std::uint16_t, Property> properties_;  // generic PTP
  std::map<std::uint32_t, std::uint32_t> eos_;    // Canon EOS property values
  std::map<std::uint32_t, std::vector<std::uint32_t>> eosLists_;
  bool eosFirstEvent_ = true;
  std::string eosRecords_;  // queued GetEvent records
  std::vector<Event> events_;
  std::uint64_t bytesSent_ = 0;
  std::atomic<bool> hung_{false};
  std::atomic<int> captures_{0};

  std::deque<ShotRequest> renderQueue_;
  int rendering_ = 0;
  std::condition_variable renderWake_, renderDone_;
  bool stopping_ = false;
  std::thread renderThread_;
};

}  // namespace skin::camera
