#include "core/bench/bench.h"

#include <algorithm>
#include <chrono>

namespace skin::bench {

std::vector<Case> allCases() {
  std::vector<Case> all;
  for (auto& c : colorCases()) all.push_back(std::move(c));
  for (auto& c : modelCases()) all.push_back(std::move(c));
  for (auto& c : fitCases()) all.push_back(std::move(c));
  for (auto& c : simCases()) all.push_back(std::move(c));
  for (auto& c : calibCases()) all.push_back(std::move(c));
  for (auto& c : nnCases()) all.push_back(std::move(c));
  for (auto& c : renderCases()) all.push_back(std::move(c));
  return all;
}

double medianSeconds(int runs, const std::function<void()>& fn, bool warmUp) {
  if (warmUp) fn();
  std::vector<double> times;
  for (int i = 0; i < std::max(1, runs); ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    fn();
    times.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  }
  std::nth_element(times.begin(), times.begin() + static_cast<long>(times.size() / 2), times.end());
  return times[times.size() / 2];
}

double wallSeconds(const std::function<void()>& fn) {
  const auto t0 = std::chrono::steady_clock::now();
  fn();
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace skin::bench
