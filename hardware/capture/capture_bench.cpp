#include "hardware/capture/capture_bench.h"

#include <algorithm>
#include <chrono>
#include <filesystem>

#include "core/util/atomic_file.h"
#include "core/util/error.h"
#include "hardware/camera/camera_rig.h"
#include "hardware/camera/emulator_rig.h"
#include "hardware/capture/capture_session.h"

namespace skin::capture {
namespace {

using Clock = std::chrono::steady_clock;

double secondsSince(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0.0 : v[v.size() / 2];
}

// The two-light session end to end (lights, fire, download with SHA-256, journal with a sync per
// record, exposure checks), then `verify`. A first session warms the emulators' renders up.
std::vector<bench::Result> sessionCase(const bench::Options& opt) {
  std::vector<bench::Result> out;
  const std::filesystem::path root =
      temporarySiblingPath(std::filesystem::temp_directory_path() / "skinstudio-bench-sessions");
  std::filesystem::create_directories(root);
  struct Remove {
    std::filesystem::path dir;
    ~Remove() {
      std::error_code ec;
      std::filesystem::remove_all(dir, ec);
    }
  } remove{root};
  int n = 0;
  for (const char* trigger : {"software", "hardware"})
    for (const char* format : {"Large Fine JPEG", "RAW + Large Fine JPEG"}) {
      camera::EmulatorRigSpec spec;
      spec.count = 9;
      spec.scene = camera::defaultEmulatorScene();
      spec.led = true;
      camera::EmulatorRig emulators(spec);
      camera::CameraRig rig;
      rig.open(camera::detectCameras(emulators.ports()));
      rig.configure({{"imageformat", format}});
      const RigProfile profile;
      SphereLights lights(emulators.ledDevice(), profile);
      CapturePreset preset = CapturePreset::builtIn("two-light");
      preset.trigger = *camera::parseTrigger(trigger);
      preset.filesPerCamera = std::string(format).rfind("RAW", 0) == 0 ? 2 : 1;
      std::vector<double> times, verifyTimes, spreads;
      int verified = 0, files = 0, complete = 0;
      const int runs = opt.quick ? 1 : 3;
      for (int run = 0; run <= runs; ++run) {
        const std::filesystem::path dir = root / concat("s", ++n);
        const auto t0 = Clock::now();
        const SessionResult r = session::run(dir, preset, {}, profile, rig, lights);
        const double seconds = secondsSince(t0);
        if (run == 0) continue;  // warm-up: renders the subject under both lights
        times.push_back(seconds);
        complete += r.state == "complete";
        double spread = 0;
        for (const auto& s : r.steps) spread = std::max(spread, s.spreadS);
        spreads.push_back(spread);
        const auto v0 = Clock::now();
        const VerifyReport v = session::verify(dir);
        verifyTimes.push_back(secondsSince(v0));
        files += v.files;
        verified += v.ok() ? v.files : 0;
      }
      bench::Result res;
      res.name = "capture.session";
      res.params = {{"cameras", 9},
                    {"steps", "d65m, d65m-blue"},
                    {"trigger", trigger},
                    {"format", format},
                    {"frame", "533x400"}};
      res.accuracy = {
          {"sessions_complete", concat(complete, "/", runs)},
          {"files_verified", concat(verified, "/", files)},
          {"worst_spread_ms", *std::max_element(spreads.begin(), spreads.end()) * 1000}};
      res.seconds = median(times);
      res.extra = {{"verify_s", median(verifyTimes)},
                   {"note", "emulators share the 2 cores with the host: not a camera figure"}};
      if (opt.log)
        opt.log(concat("capture.session ", trigger, " ", format, ": ", res.seconds, " s"));
      out.push_back(res);
    }
  return out;
}

}  // namespace

std::vector<bench::Case> benchCases() {
  return {{"capture.session",
           "the two-light session on nine emulated cameras: software against hardware trigger, "
           "JPEG against RAW+JPEG; session and verification time, spread, files verified",
           sessionCase}};
}

}  // namespace skin::capture
