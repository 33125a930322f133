#include "hardware/batch/batch_bench.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <set>

#include "core/util/atomic_file.h"
#include "core/util/error.h"
#include "hardware/batch/batch_plan.h"
#include "hardware/batch/batch_unit.h"
#include "hardware/batch/process.h"

namespace skin::batch {
namespace {

namespace fs = std::filesystem;

// A study as the issue describes it: nine views a session, each fitted and rendered under two
// lights; stages run one after the other (the renders wait for every fit).
constexpr int kSessions = 100, kViews = 9, kLights = 2;

// Wall time of the study on `nodes` nodes like this one, one unit per node at a time.
double studyHours(int nodes, double fitSeconds, double renderSeconds) {
  const double fits = kSessions * kViews, renders = fits * kLights;
  return (std::ceil(fits / nodes) * fitSeconds + std::ceil(renders / nodes) * renderSeconds) /
         3600.0;
}

std::vector<bench::Result> unitsCase(const bench::Options& opt) {
  const int width = opt.quick ? 1500 : 6000, height = opt.quick ? 1000 : 4000;
  const fs::path root = temporarySiblingPath(fs::temp_directory_path() / "skinstudio-bench-batch");
  fs::create_directories(root);
  struct Remove {
    fs::path dir;
    ~Remove() {
      std::error_code ec;
      fs::remove_all(dir, ec);
    }
  } remove{root};
  const fs::path session = root / "S001";
  if (opt.log) opt.log(concat("batch.units: simulating a ", width, "x", height, " capture pair"));
  ProcessSpec sim;
  sim.argv = {thisExecutable().string(),  "simulate", "capture-pair",  "--size",
              concat(width, "x", height), "-o",       session.string()};
  sim.captureOutput = true;
  if (const ProcessResult p = runProcess(sim); p.exitCode != 0)
    fail("batch.units: simulate failed: ", p.err);
  PlanOptions po;
  po.sessions = {session};
  po.renderLights = {"W27"};
  const Plan plan = makePlan(po);
  const fs::path planFile = root / "plan.json";
  plan.save(planFile);

  // Each unit as `batch unit --force` runs it (a Slurm array task's command), several times.
  std::map<std::string, std::vector<double>> times;
  std::map<std::string, long> rss;
  std::map<std::string, std::set<std::string>> outputs;
  const int runs = bench::timedRuns(opt);
  for (int run = 0; run < runs; ++run)
    for (const auto& u : plan.units) {
      ProcessSpec spec;
      spec.argv = {
          thisExecutable().string(), "batch", "unit", planFile.string(), "--unit", u.id, "--force"};
      spec.captureOutput = true;
      const ProcessResult p = runProcess(spec);
      if (p.exitCode != 0) fail("batch.units: unit ", u.id, " failed: ", p.err);
      times[u.stage].push_back(p.seconds);
      rss[u.stage] = std::max(rss[u.stage], p.maxRssKiB);
      outputs[u.stage].insert(unitDiskState(plan, u).sha256);
      if (opt.log) opt.log(concat("batch.units: ", u.id, " ", p.seconds, " s"));
    }
  std::vector<bench::Result> out;
  for (const auto& [stage, t] : times) {
    bench::Result r;
    r.name = "batch.units";
    r.params = {
        {"stage", stage},
        {"frame", concat(width, "x", height)},
        {"unit", stage == "fit" ? "one view's fit (LUT search, joint)" : "one render (W27)"}};
    r.accuracy = {{"identical_outputs", outputs[stage].size() == 1 ? "yes" : "no"},
                  {"runs", t.size()}};
    r.seconds = bench::median(t);
    r.extra = {{"worst_s", *std::max_element(t.begin(), t.end())},
               {"units_per_hour", 3600.0 / r.seconds},
               {"max_rss_mib", rss[stage] / 1024}};
    out.push_back(r);
  }
  const double fit = bench::median(times["fit"]), render = bench::median(times["render"]);
  bench::Result study;
  study.name = "batch.units";
  study.params = {{"stage", "study"},
                  {"sessions", kSessions},
                  {"views", kViews},
                  {"render_lights", kLights},
                  {"frame", concat(width, "x", height)}};
  study.accuracy = {{"from", "the per-unit medians above, one unit per node at a time"}};
  study.seconds = fit + kLights * render;  // one view, fitted and rendered
  for (int nodes : {1, 4, 16, 64})
    study.extra[concat("hours_on_", nodes, "_nodes")] = studyHours(nodes, fit, render);
  out.push_back(study);
  return out;
}

}  // namespace

std::vector<bench::Case> benchCases() {
  return {{"batch.units",
           "a batch unit at the rig's full frame as a Slurm task runs it: per-unit time of fit "
           "and render, units per hour, a 100-session study's wall time on N nodes",
           unitsCase}};
}

}  // namespace skin::batch
