#pragma once
// A batch plan (docs/formats.md, "Batch plan"): every unit of work over a set of sessions — one
// view's fit, a render of its maps under one light — with its `skinstudio` command line, its
// inputs (captured files with their SHA-256, or the output of an earlier unit), its output, and
// the units it waits for. The local runner and the Slurm job arrays run the same units through
// `skinstudio batch unit`, so a plan run half here and half on a cluster ends identical.
#include <cstdint>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/jobs/job.h"

namespace skin::batch {

inline constexpr int kPlanVersion = 1;
// Far above any real study (a hundred sessions of nine views and a few lights are ~3000 units)
// and far below what the status table or a Slurm array can hold.
inline constexpr std::size_t kMaxPlanUnits = 100000;
inline constexpr std::size_t kMaxUnitArgs = 64;
inline constexpr std::size_t kMaxUnitInputs = 16;
inline constexpr std::size_t kMaxUnitAfter = 64;
inline constexpr std::size_t kMaxPlanText = 4096;  // one argument, path or id

// Where a unit's output goes in its command line.
inline constexpr const char* kOutputPlaceholder = "{output}";

struct UnitInput {
  std::string path;    // relative to the unit's session folder
  std::string sha256;  // a captured file: its hash when the plan was made
  std::string from;    // or the id of the unit that writes it
};

struct PlanUnit {
  std::string id;                 // "<session>/fit/<view>", "<session>/render/<view>/<light>"
  std::string stage;              // one of Plan::stages
  std::string session;            // a Plan::sessions name: the folder the command runs in
  std::vector<std::string> args;  // skinstudio's arguments, kOutputPlaceholder for the output
  std::vector<UnitInput> inputs;
  std::string output;              // relative to the session folder, under kOutputFolder
  std::vector<std::string> after;  // ids of units that must have finished first
  std::int64_t pixels = 0;         // the image size the unit works on (its cost driver)
};

struct PlanSession {
  std::string name;  // unique within the plan
  std::filesystem::path path;
  std::string kind;  // "capture" (session.json) or "simulation" (manifest.json)
  std::string infoSha256;
};

struct Plan {
  std::vector<std::string> steps;         // what was asked for: fit, render
  std::vector<std::string> renderLights;  // the render step's lights
  std::vector<std::string> stages;        // the units' stages in the order they run
  std::vector<PlanSession> sessions;
  std::vector<PlanUnit> units;

  nlohmann::json toJson() const;
  // Checks the whole plan (checkPlan); errors name `source` and the unit or key.
  static Plan fromJson(const nlohmann::json& j, const std::string& source);
  static Plan load(const std::filesystem::path& path);  // bounded read
  void save(const std::filesystem::path& path) const;   // atomic

  const PlanUnit& unit(const std::string& id) const;  // throws naming the id
  const PlanSession& session(const std::string& name) const;
  std::filesystem::path sessionPath(const PlanUnit& u) const { return session(u.session).path; }
  std::filesystem::path outputPath(const PlanUnit& u) const { return sessionPath(u) / u.output; }
};

// Unique ids, known sessions and stages, inputs and outputs inside the session folder (relative,
// no ".."), one writer per output, every `from` input written by a unit in `after`, no cycle
// (named), and every dependency in an earlier stage (a stage is one job array). Throws
// skin::Error naming `source` and what is wrong.
void checkPlan(const Plan& plan, const std::string& source);

// The folder of a session that batch outputs go to, and what the plan's units may write.
inline constexpr const char* kOutputFolder = "batch";

struct PlanOptions {
  std::vector<std::filesystem::path> sessions;  // capture sessions or simulation folders
  std::vector<std::string> steps = {"fit", "render"};
  std::vector<std::string> renderLights = {"W27", "D65"};
  void check() const;  // throws skin::Error naming the option
};

// Reads each session (capture: its complete broadband and blue-mix pairs and fit hint;
// simulation: its manifest), hashes the inputs, and lists the units. Throws skin::Error naming
// the session folder when it is missing, not a session, or has nothing to fit.
Plan makePlan(const PlanOptions& options, const JobContext& ctx = {});

}  // namespace skin::batch
