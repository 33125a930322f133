#include "hardware/camera/camera_bench.h"

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <thread>

#include "core/util/atomic_file.h"
#include "core/util/error.h"
#include "core/util/sha256.h"
#include "hardware/camera/camera_rig.h"
#include "hardware/camera/emulator_rig.h"

namespace skin::camera {
namespace {

using Clock = std::chrono::steady_clock;

EmulatorRigSpec rigSpec(int count, bool canon, int width, int height) {
  EmulatorRigSpec spec;
  spec.count = count;
  spec.canon = canon;
  spec.scene = defaultEmulatorScene();
  spec.scene.subject.width = width;
  spec.scene.subject.height = height;
  return spec;
}

// A scratch folder for one capture, removed afterwards.
struct Scratch {
  std::filesystem::path dir;
  Scratch() {
    dir = temporarySiblingPath(std::filesystem::temp_directory_path() / "skinstudio-bench");
    std::filesystem::create_directories(dir);
  }
  ~Scratch() {
    std::error_code ec;
    std::filesystem::remove_all(dir, ec);
  }
};

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0.0 : v[v.size() / 2];
}

// Nine cameras, one shot each, trigger to the last verified file on disk. The emulators' render
// is warmed up first (the subject is rendered once per light), so the time is libgphoto2, the
// PTP/IP link and the disk — not the simulator.
std::vector<bench::Result> captureToDisk(const bench::Options& opt) {
  std::vector<bench::Result> out;
  const std::vector<std::pair<int, int>> sizes =
      opt.quick ? std::vector<std::pair<int, int>>{{600, 400}}
                : std::vector<std::pair<int, int>>{{600, 400}, {1500, 1000}, {3000, 2000}};
  for (const auto& [w, h] : sizes)
    for (const char* format : {"Large Fine JPEG", "RAW"}) {
      EmulatorRig emulators(rigSpec(9, true, w, h));
      CameraRig rig;
      rig.open(detectCameras(emulators.ports()));
      rig.configure({{"imageformat", format}});
      int verified = 0, files = 0;
      std::uint64_t bytes = 0;
      std::vector<double> times;
      const int runs = opt.quick ? 2 : 4;
      for (int run = 0; run <= runs; ++run) {
        Scratch scratch;
        const CaptureReport r = rig.capture(scratch.dir, {});
        if (run == 0) continue;  // warm-up: renders the subject
        times.push_back(r.seconds);
        for (const auto& c : r.cameras)
          for (const auto& f : c.files) {
            ++files;
            bytes += f.bytes;
            verified += sha256File(f.path) == f.sha256;
          }
      }
      bench::Result res;
      res.name = "camera.capture-to-disk";
      res.params = {{"cameras", 9},
                    {"size", concat(w * 8 / 9, "x", h)},
                    {"format", std::string(format) == "RAW" ? "raw (16-bit TIFF)" : "jpeg"}};
      res.accuracy = {{"files_verified", concat(verified, "/", files)}};
      res.seconds = median(times);
      res.extra = {{"mb_per_shot", bytes / 1e6 / std::max(1, runs)},
                   {"mb_per_s", bytes / 1e6 / std::max(1, runs) / std::max(res.seconds, 1e-9)}};
      out.push_back(res);
      if (opt.log)
        opt.log(concat("capture-to-disk ", w, "x", h, " ", format, ": ", res.seconds, " s"));
    }
  return out;
}

// The software trigger: every camera's trigger call at one instant; the spread of their
// returns, generic InitiateCapture against the Canon remote release (half press, ≥ 100 ms of
// focus polling in MF, full press — docs/hardware.md §1.3).
std::vector<bench::Result> triggerSpread(const bench::Options& opt) {
  std::vector<bench::Result> out;
  for (const bool canon : {false, true}) {
    EmulatorRig emulators(rigSpec(9, canon, 180, 120));
    CameraRig rig;
    rig.open(detectCameras(emulators.ports()));
    std::vector<double> spreads, latencies;
    const int rounds = opt.quick ? 3 : 8;
    for (int round = 0; round <= rounds; ++round) {
      Scratch scratch;
      const CaptureReport r = rig.capture(scratch.dir, {});
      if (round == 0) continue;  // the Canon "prepare capture" happens on the first trigger
      spreads.push_back(r.spreadS);
      for (const auto& c : r.cameras) latencies.push_back(c.triggerEndS - c.triggerStartS);
    }
    bench::Result res;
    res.name = "camera.trigger-spread";
    res.params = {{"cameras", 9},
                  {"mode", canon ? "canon remote release" : "generic InitiateCapture"}};
    res.accuracy = {{"spread_ms_median", median(spreads) * 1000},
                    {"spread_ms_max", *std::max_element(spreads.begin(), spreads.end()) * 1000}};
    res.seconds = median(latencies);
    res.extra = {{"note", "emulators share the 2 cores with the host: not a camera figure"}};
    out.push_back(res);
  }
  return out;
}

// Live view: frames per second per camera with 1, 3 or 9 cameras streaming at once (no rate
// limit: the link's and the host's own cost).
std::vector<bench::Result> liveViewRate(const bench::Options& opt) {
  std::vector<bench::Result> out;
  EmulatorRig emulators(rigSpec(9, true, 600, 400));
  CameraRig rig;
  rig.open(detectCameras(emulators.ports()));
  const int frames = opt.quick ? 10 : 40;
  for (const int streams : {1, 3, 9}) {
    Scratch scratch;
    std::vector<std::thread> threads;
    std::vector<double> seconds(static_cast<std::size_t>(streams));
    std::vector<std::string> errors(static_cast<std::size_t>(streams));
    const auto t0 = Clock::now();
    for (int i = 0; i < streams; ++i)
      threads.emplace_back([&, i] {
        try {
          const auto dir = scratch.dir / std::to_string(i);
          std::filesystem::create_directories(dir);
          rig.liveView(i, frames, 0, dir);
        } catch (const Error& e) {
          errors[static_cast<std::size_t>(i)] = e.what();
        }
        seconds[static_cast<std::size_t>(i)] =
            std::chrono::duration<double>(Clock::now() - t0).count();
      });
    for (auto& t : threads) t.join();
    for (const auto& e : errors)
      if (!e.empty()) fail("live-view bench: ", e);
    const double slowest = *std::max_element(seconds.begin(), seconds.end());
    bench::Result res;
    res.name = "camera.liveview-rate";
    res.params = {{"cameras_streaming", streams}, {"frame", "533x400 JPEG"}};
    res.accuracy = {{"fps_per_camera", frames / slowest},
                    {"fps_total", streams * frames / slowest}};
    res.seconds = slowest / frames;
    out.push_back(res);
  }
  return out;
}

}  // namespace

std::vector<bench::Case> benchCases() {
  return {{"camera.capture-to-disk",
           "nine emulated cameras through libgphoto2: trigger to verified files on disk, against "
           "image size and format",
           captureToDisk},
          {"camera.trigger-spread",
           "software trigger on nine cameras: spread of the trigger returns, generic and Canon",
           triggerSpread},
          {"camera.liveview-rate", "live-view frames per second against cameras streaming",
           liveViewRate}};
}

}  // namespace skin::camera
