#pragma once
// One unit of a plan, as `skinstudio batch unit` runs it (locally or as a Slurm array task),
// and what the disk says about it. A unit checks its inputs against the plan (a captured file
// that changed since planning is refused: make the plan again), runs its command in a private
// temporary folder (node-local: $TMPDIR), moves the output into place atomically, and then writes
// its record (`<session>/batch/.units/<output>.json`: the inputs' and the output's SHA-256, size
// and modification time, seconds, peak memory, host). A unit killed at any point leaves no output
// and no record; a failed one leaves a failure record (`….failed.json`, the attempts so far).
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>

#include "hardware/batch/batch_plan.h"

namespace skin::batch {

enum class UnitState {
  Done,     // its record matches the output on disk and the inputs
  Stale,    // a record exists but an input or the output changed since: runs again
  Failed,   // the last attempt failed (a failure record, no valid record)
  Waiting,  // not run; a unit it waits for is not done
  Ready,    // not run; everything it waits for is done
};
const char* unitStateName(UnitState s);

struct UnitDiskState {
  UnitState state = UnitState::Ready;
  std::string why;     // Stale: what changed; Failed: the last error
  int attempts = 0;    // failed attempts recorded
  double seconds = 0;  // Done: the command's time
  long maxRssKiB = 0;  // Done: its peak memory
  std::string sha256;  // Done: the output's
};

std::filesystem::path unitRecordPath(const Plan& plan, const PlanUnit& u);
std::filesystem::path unitFailurePath(const Plan& plan, const PlanUnit& u);

// Reads the unit's records and compares them with the files (size and modification time; the
// SHA-256 only where those differ). Never throws for a missing or unreadable record: that unit
// is not done.
UnitDiskState unitDiskState(const Plan& plan, const PlanUnit& u);

// Throws skin::Error naming the file when an input is missing, a captured input's SHA-256 is not
// the plan's ("changed since the plan was made"), or a produced input is not its producer's
// recorded output. Such a unit will not succeed by trying again.
void checkUnitInputs(const Plan& plan, const PlanUnit& u);

// Writes (or counts up) the unit's failure record: what `batch status` shows until it succeeds.
void recordUnitFailure(const Plan& plan, const PlanUnit& u, int exitCode, const std::string& error);

struct UnitRunOptions {
  std::filesystem::path executable;  // skinstudio; empty: this process's executable
  bool force = false;                // run even when done
  // Fault injection for tests (and for trying a cluster set-up): "fail-once:ID" fails unit ID's
  // first attempt; "hold:ID" waits (until stopped, at most 10 minutes) after the command and
  // before the output is moved into place. Items separated by commas. Default: the environment
  // variable SKINSTUDIO_BATCH_FAULT.
  std::string faults;
};

struct UnitRunResult {
  bool skipped = false;  // it was done already
  double seconds = 0;
  long maxRssKiB = 0;
  std::string output;  // the output's path
  std::string sha256;
};

// Runs the unit. SIGTERM, SIGINT or SIGHUP stop it: the command is ended, the temporary folder
// removed, nothing installed, and skin::Error("stopped by signal N") thrown. A failing command
// writes the failure record and throws naming the unit and the exit status.
UnitRunResult runUnit(const Plan& plan, const PlanUnit& u, const UnitRunOptions& options = {});

}  // namespace skin::batch
