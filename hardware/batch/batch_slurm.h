#pragma once
// `skinstudio batch slurm` and `batch status`: a plan as Slurm job arrays. One sbatch script per
// stage, one array task per unit not done yet, each task running the local runner's command
// (`skinstudio batch unit PLAN --unit ID`); later stages wait with --dependency=afterok on the
// earlier stage's array and are cancelled by Slurm when it fails (--kill-on-invalid-dep), so
// submitting again runs what is left. skinstudio never schedules, queues or retries across
// machines itself: Slurm does. Submissions are recorded beside the scripts
// (`submissions.jsonl`), which `batch status` reads with squeue and sacct.
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/jobs/job.h"
#include "hardware/batch/batch_plan.h"

namespace skin::batch {

struct SlurmOptions {
  std::filesystem::path planPath;
  std::filesystem::path executable;  // skinstudio as the nodes see it; empty: this one
  std::filesystem::path scriptsDir;  // empty: PLAN without .json + ".slurm"
  std::string partition;             // empty: the cluster's default
  std::string time;                  // per task; empty: from the measured cost
  std::string mem;                   // per task (e.g. 4G); empty: from the measured cost
  int cpus = 4;                      // per task
  bool submit = false;               // run sbatch and record the job ids
  void check() const;                // throws skin::Error naming the option
};

struct SlurmStage {
  std::string stage;
  std::filesystem::path script;
  std::vector<std::string> units;  // the array's tasks in index order
  std::string time, mem;           // what each task asks for
  std::string estimateSource;      // "records" (measured units of this stage) or "defaults"
  std::string jobId;               // with submit
};

struct SlurmResult {
  std::filesystem::path scriptsDir;
  std::filesystem::path submitScript;  // submits every stage in order, by hand
  std::vector<SlurmStage> stages;      // only stages with units left
  std::size_t done = 0;                // units already done (not submitted)
  nlohmann::json toJson() const;
};

SlurmResult writeSlurm(const Plan& plan, const SlurmOptions& options);

// Per unit: the state on disk, and Slurm's for the latest submission that included it
// (PENDING, RUNNING, COMPLETED, FAILED, CANCELLED, TIMEOUT, ...: squeue while the controller
// holds the job, including finished tasks until MinJobAge; sacct after that where the cluster
// keeps accounting), combined into one state. Counts per state as well.
nlohmann::json batchStatus(const Plan& plan, const std::filesystem::path& planPath,
                           const std::filesystem::path& scriptsDir = {});

// The scripts folder of a plan: "plan.json" → "plan.slurm".
std::filesystem::path defaultScriptsDir(const std::filesystem::path& planPath);

}  // namespace skin::batch
