#include "core/bench/bench.h"

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <fstream>
#include <numeric>
#include <random>

#include "core/color/conversions.h"
#include "core/jobs/job.h"

namespace skin::bench {

std::vector<Case> allCases() {
  std::vector<Case> all;
  for (auto& c : colorCases()) all.push_back(std::move(c));
  for (auto& c : modelCases()) all.push_back(std::move(c));
  for (auto& c : fitCases()) all.push_back(std::move(c));
  for (auto& c : frontierCases()) all.push_back(std::move(c));
  for (auto& c : simCases()) all.push_back(std::move(c));
  for (auto& c : calibCases()) all.push_back(std::move(c));
  for (auto& c : nnCases()) all.push_back(std::move(c));
  for (auto& c : renderCases()) all.push_back(std::move(c));
  for (auto& c : profileCases()) all.push_back(std::move(c));
  return all;
}

int timedRuns(const Options& opt, int full) {
  return opt.quick ? 1 : std::max(3, full);
}

double median(std::vector<double> values) {
  if (values.empty()) return 0;
  std::nth_element(values.begin(), values.begin() + static_cast<long>(values.size() / 2),
                   values.end());
  return values[values.size() / 2];
}

double medianSeconds(int runs, const std::function<void()>& fn, bool warmUp,
                     std::vector<double>* times) {
  if (warmUp) fn();
  std::vector<double> t;
  for (int i = 0; i < std::max(1, runs); ++i) t.push_back(wallSeconds(fn));
  if (times) *times = t;
  return median(std::move(t));
}

double medianSeconds(const Options& opt, const std::function<void()>& fn, bool warmUp,
                     std::vector<double>* times) {
  return medianSeconds(timedRuns(opt), fn, warmUp, times);
}

double wallSeconds(const std::function<void()>& fn) {
  const auto t0 = std::chrono::steady_clock::now();
  fn();
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

namespace {

std::string cpuModel() {
  std::ifstream cpuinfo("/proc/cpuinfo");
  for (std::string line; std::getline(cpuinfo, line);)
    if (line.rfind("model name", 0) == 0) {
      const auto colon = line.find(':');
      if (colon != std::string::npos && colon + 2 <= line.size()) return line.substr(colon + 2);
    }
  return "unknown";
}

// Nanoseconds per xyzToLab call over a fixed, deterministic sequence of colours (median of 3).
double labNanoseconds() {
  constexpr int kCalls = 1 << 20;
  const Vec3 white(95.047, 100.0, 108.883);
  double sink = 0;
  const double seconds = medianSeconds(3, [&] {
    for (int i = 0; i < kCalls; ++i) {
      const double t = static_cast<double>(i) / kCalls;
      sink += xyzToLab(Vec3(1 + 90 * t, 2 + 95 * t * t, 3 + 100 * (1 - t)), white)[0];
    }
  });
  volatile double keep = sink;  // the loop's result is used, so it is not optimised away
  (void)keep;
  return seconds * 1e9 / kCalls;
}

// Nanoseconds per step of a dependent walk through one random cycle over 64 MiB: every load
// waits for the one before, so this is the memory latency (caches missed, TLB included).
double memoryLatencyNanoseconds() {
  constexpr std::size_t kSlots = (std::size_t(64) << 20) / sizeof(std::uint32_t);
  constexpr std::size_t kSteps = std::size_t(1) << 20;
  std::vector<std::uint32_t> order(kSlots), next(kSlots);
  std::iota(order.begin(), order.end(), 0u);
  std::shuffle(order.begin() + 1, order.end(), std::mt19937_64(20201207));
  for (std::size_t i = 0; i < kSlots; ++i) next[order[i]] = order[(i + 1) % kSlots];
  std::uint32_t at = 0;
  // No warm-up: building the cycle has just touched every page.
  const double seconds = medianSeconds(
      3,
      [&] {
        for (std::size_t i = 0; i < kSteps; ++i) at = next[at];
      },
      false);
  volatile std::uint32_t keep = at;
  (void)keep;
  return seconds * 1e9 / kSteps;
}

}  // namespace

nlohmann::json machineReference() {
  return {{"cpu", cpuModel()},
          {"threads", hardwareThreads()},
          {"lab_ns_per_call", labNanoseconds()},
          {"memory_latency_ns", memoryLatencyNanoseconds()}};
}

}  // namespace skin::bench
