#pragma once
// `skinstudio batch run`: a plan on this machine. Each unit runs as its own process,
// `skinstudio batch unit PLAN --unit ID` (the command a Slurm array task runs), up to `jobs` at
// once, in dependency order. Units already done are skipped, so an interrupted batch resumes
// where it stopped; a failing unit is tried again up to `retries` more times and the others go
// on; units that wait for a unit that failed are not run.
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/jobs/job.h"
#include "hardware/batch/batch_plan.h"

namespace skin::batch {

struct LocalRunOptions {
  std::filesystem::path planPath;    // the plan file the units are run from
  std::filesystem::path executable;  // skinstudio; empty: this process's executable
  int jobs = 1;                      // units at once (they share the cores)
  int retries = 2;                   // further attempts of a failed unit
  void check() const;                // throws skin::Error naming the option
};

struct UnitFailure {
  std::string id;
  int attempts = 0;
  std::string error;  // the unit's last error line
};

struct LocalRunResult {
  std::size_t units = 0;
  std::size_t skipped = 0;  // done before this run
  std::size_t ran = 0;      // done by this run
  std::size_t notRun = 0;   // waiting for a unit that failed
  std::vector<UnitFailure> failures;
  std::vector<double> unitSeconds;  // of the units this run completed
  double seconds = 0;
  nlohmann::json toJson() const;
};

// Throws skin::Cancelled when ctx is cancelled (the running units are stopped first, leaving
// no output); unit failures are in the result, not thrown.
LocalRunResult runLocal(const Plan& plan, const LocalRunOptions& options,
                        const JobContext& ctx = {});

}  // namespace skin::batch
