#pragma once
// `skinstudio bench`: every user-visible accuracy/time trade-off registers a case here. A case
// prints what it varied (params), an accuracy measure and the median time of several runs.
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace skin::bench {

struct Result {
  std::string name;
  nlohmann::json params = nlohmann::json::object();
  nlohmann::json accuracy = nlohmann::json::object();
  double seconds = 0;                               // median over runs
  nlohmann::json extra = nlohmann::json::object();  // throughput, memory, ...
};

struct Options {
  bool quick = false;  // smaller batches and fewer repeats, for CI and a first look
  std::function<void(const std::string&)> log;  // progress lines (stderr in the CLI)
};

struct Case {
  std::string name;  // "<module>.<what>", matched by --filter
  std::string description;
  std::function<std::vector<Result>(const Options&)> run;
};

std::vector<Case> allCases();

// A case's `seconds`, and every time in its `extra`, is to be a median: of at least three runs in
// the full bench, of one with --quick. timedRuns and medianSeconds(opt, ...) are the way to time:
//
// The runs for a timed figure: 1 with --quick, else max(3, full).
int timedRuns(const Options& opt, int full = 3);
// Median wall time of timedRuns(opt) calls of fn (after one untimed warm-up call when warmUp is
// set; leave it off for long work, whose first run is then one of the timed ones). `times`, when
// given, receives each run's seconds.
double medianSeconds(const Options& opt, const std::function<void()>& fn, bool warmUp = true,
                     std::vector<double>* times = nullptr);
// The same with an explicit number of runs (at least 1).
double medianSeconds(int runs, const std::function<void()>& fn, bool warmUp = true,
                     std::vector<double>* times = nullptr);
// The median of values measured per run by the caller (a stage's own time, say); 0 when empty.
double median(std::vector<double> values);
// Wall time of one call of fn: for a single measurement inside a case's own median (medianSeconds
// is the way to time a reported figure).
double wallSeconds(const std::function<void()>& fn);

// What the machine is and how fast it runs two fixed single-thread workloads: the project's
// CIELAB conversion (arithmetic and cube roots) and a dependent random walk over 64 MiB (memory
// latency, what a kd-tree walk waits on). The machines this bench runs on differ in speed from
// one session to the next (docs/accuracy.md); these figures say by how much.
// Takes about 1.5 s.
nlohmann::json machineReference();

// Per-module registrations (explicit, so static linking never drops them).
std::vector<Case> colorCases();
std::vector<Case> modelCases();
std::vector<Case> fitCases();
std::vector<Case> frontierCases();  // fit.frontier (frontier_cases.cpp)
std::vector<Case> simCases();
std::vector<Case> calibCases();
std::vector<Case> nnCases();
std::vector<Case> renderCases();
std::vector<Case> profileCases();

}  // namespace skin::bench
