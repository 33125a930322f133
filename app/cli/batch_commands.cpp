// skinstudio batch plan | run | slurm | status | unit: many sessions, on this machine or as
// Slurm job arrays (docs/user-guide.md "Many sessions", docs/formats.md "Batch plan").
#include <map>
#include <sstream>

#include "app/cli/command.h"
#include "app/cli/progress.h"
#include "hardware/batch/batch_plan.h"
#include "hardware/batch/batch_run.h"
#include "hardware/batch/batch_slurm.h"
#include "hardware/batch/batch_unit.h"

namespace skin::cli {
namespace {

using namespace batch;

int wholeOption(const Args& a, const char* name, double lo, double hi) {
  return static_cast<int>(a.wholeNumber(name, lo, hi));
}

nlohmann::json runPlan(const Args& a) {
  a.requireSafeOutput({});
  PlanOptions o;
  for (const auto& s : a.positional()) o.sessions.emplace_back(s);
  if (const auto steps = a.get("steps")) o.steps = splitList(*steps);
  if (const auto lights = a.get("render-lights")) o.renderLights = splitList(*lights);
  CliJob job("sessions");
  const Plan plan = makePlan(o, job.ctx);
  plan.save(a.value("output"));
  std::map<std::string, int> perStage;
  for (const auto& u : plan.units) ++perStage[u.stage];
  return {{"output", a.value("output")},
          {"sessions", plan.sessions.size()},
          {"units", plan.units.size()},
          {"stages", perStage}};
}

std::string planText(const nlohmann::json& r) {
  std::ostringstream s;
  s << "wrote " << r["output"].get<std::string>() << ": " << r["units"] << " units over "
    << r["sessions"] << " session(s) (";
  bool first = true;
  for (const auto& [stage, n] : r["stages"].items()) {
    s << (first ? "" : ", ") << stage << " " << n;
    first = false;
  }
  s << ")\n";
  return s.str();
}

nlohmann::json runRun(const Args& a) {
  LocalRunOptions o;
  o.planPath = a.positional().at(0);
  o.jobs = wholeOption(a, "jobs", 1, 256);
  o.retries = wholeOption(a, "retries", 0, 10);
  const Plan plan = Plan::load(o.planPath);
  InterruptGuard guard;
  CliJob job("units");
  job.ctx.cancel = &guard.token();
  const LocalRunResult r = runLocal(plan, o, job.ctx);
  const nlohmann::json j = r.toJson();
  if (!r.failures.empty())
    throw FailedWithReport(concat(r.failures.size(), " unit(s) failed (first: ", r.failures[0].id,
                                  ": ", r.failures[0].error, "); `skinstudio batch run ",
                                  o.planPath.string(), "` again runs what is left"),
                           j);
  return j;
}

std::string runText(const nlohmann::json& r) {
  std::ostringstream s;
  s << r["units"] << " units: " << r["ran"] << " ran, " << r["skipped"] << " already done, "
    << r["failed"] << " failed, " << r["not_run"] << " not run, "
    << formatNumber(r["seconds"].get<double>(), 3) << " s\n";
  for (const auto& f : r["failures"])
    s << "  failed " << f["unit"].get<std::string>() << " after " << f["attempts"]
      << " attempt(s): " << f["error"].get<std::string>() << "\n";
  return s.str();
}

nlohmann::json runSlurm(const Args& a) {
  SlurmOptions o;
  o.planPath = a.positional().at(0);
  o.partition = a.get("partition").value_or("");
  o.time = a.get("time").value_or("");
  o.mem = a.get("mem").value_or("");
  o.cpus = wholeOption(a, "cpus", 1, 1024);
  o.submit = a.has("submit");
  if (const auto d = a.get("scripts")) o.scriptsDir = *d;
  if (const auto e = a.get("skinstudio")) o.executable = *e;
  return writeSlurm(Plan::load(o.planPath), o).toJson();
}

std::string slurmText(const nlohmann::json& r) {
  std::ostringstream s;
  if (r["stages"].empty()) s << "every unit is done (" << r["done"] << "): nothing to submit\n";
  for (const auto& st : r["stages"]) {
    s << st["stage"].get<std::string>() << ": " << st["units"] << " task(s), --time "
      << st["time"].get<std::string>() << " --mem " << st["mem"].get<std::string>() << " (from "
      << st["estimate"].get<std::string>() << "), " << st["script"].get<std::string>();
    if (!st["job_id"].is_null()) s << ", job " << st["job_id"].get<std::string>();
    s << "\n";
  }
  if (!r["stages"].empty() && r["stages"][0]["job_id"].is_null())
    s << "submit with: bash " << r["submit_script"].get<std::string>()
      << " (or skinstudio batch slurm --submit)\n";
  return s.str();
}

nlohmann::json runStatus(const Args& a) {
  const std::filesystem::path planPath = a.positional().at(0);
  return batchStatus(Plan::load(planPath), planPath, a.get("scripts").value_or(""));
}

std::string statusText(const nlohmann::json& r) {
  std::ostringstream s;
  for (const auto& u : r["units"]) {
    s << u["state"].get<std::string>() << "\t" << u["unit"].get<std::string>();
    if (u.contains("slurm")) s << "\t" << u["slurm"]["task"].get<std::string>();
    if (u.contains("why")) s << "\t" << u["why"].get<std::string>();
    s << "\n";
  }
  s << r["total"] << " units:";
  for (const auto& [state, n] : r["counts"].items()) s << " " << state << " " << n;
  s << "\n";
  return s.str();
}

nlohmann::json runUnitCommand(const Args& a) {
  const Plan plan = Plan::load(a.positional().at(0));
  UnitRunOptions o;
  o.force = a.has("force");
  const UnitRunResult r = runUnit(plan, plan.unit(a.value("unit")), o);
  return {{"unit", a.value("unit")}, {"skipped", r.skipped}, {"output", r.output},
          {"sha256", r.sha256},      {"seconds", r.seconds}, {"max_rss_kib", r.maxRssKiB}};
}

std::string unitText(const nlohmann::json& r) {
  return (r["skipped"].get<bool>() ? "already done: " : "wrote ") + r["output"].get<std::string>() +
         "\n";
}

}  // namespace

std::vector<Command> batchCommands() {
  const PlanOptions plan;
  const LocalRunOptions run;
  const SlurmOptions slurm;
  std::vector<Command> out;
  out.push_back(
      {{"batch", "plan"},
       "list every unit of work over session folders: fits, renders, with inputs and hashes",
       "SESSION_DIR...",
       "Each capture session gives one fit per camera (its broadband and blue-mix pair, decoded "
       "as the session's fit hint says); a simulation folder gives one fit of its pair. Each fit "
       "is rendered under each --render-lights light. Outputs go to <session>/batch/. The plan "
       "records the SHA-256 of every captured input: a unit whose input changed is refused.",
       {{"output", "FILE", "the plan to write (JSON, docs/formats.md)", "", 'o'},
        {"steps", "LIST", "what to do: fit, render", "fit,render"},
        {"render-lights", "LIST", "the render step's lights",
         [&] {
           std::string s;
           for (const auto& l : plan.renderLights) s += (s.empty() ? "" : ",") + l;
           return s;
         }()}},
       1,
       kMaxPlanUnits,
       runPlan,
       planText});
  out.push_back(
      {{"batch", "run"},
       "run a plan on this machine: resumable, failed units retried, the others go on",
       "PLAN",
       "Units already done (their record matches the output and the inputs) are skipped, so "
       "running again after an interruption or a failure does what is left. Each unit runs as "
       "`skinstudio batch unit PLAN --unit ID`, the command a Slurm array task runs. Ctrl-C "
       "stops the running units; they leave no output.",
       {{"jobs", "N", "units at once (they share the cores)", std::to_string(run.jobs)},
        {"retries", "N", "further attempts of a failed unit", std::to_string(run.retries)}},
       1,
       1,
       runRun,
       runText});
  out.push_back(
      {{"batch", "slurm"},
       "write the plan's stages as Slurm job arrays, and submit them with --submit",
       "PLAN",
       "One sbatch script per stage with one array task per unit not done yet; later stages "
       "wait for the earlier one (--dependency=afterok) and Slurm cancels them if it fails, so "
       "submitting again runs what is left. --time and --mem default to three (and one and a "
       "half) times the worst unit's measured cost where units of the stage ran already, else "
       "to built-in estimates per megapixel.",
       {{"partition", "P", "the partition to run in", ""},
        {"time", "T", "time limit per task (sbatch --time)", ""},
        {"mem", "M", "memory per task (sbatch --mem, e.g. 4G)", ""},
        {"cpus", "N", "CPUs per task", std::to_string(slurm.cpus)},
        {"scripts", "DIR", "where the scripts go (default: PLAN's name + .slurm)", ""},
        {"skinstudio", "FILE", "skinstudio as the nodes see it (default: this executable)", ""},
        {"submit", "", "submit through sbatch and record the job ids", ""}},
       1,
       1,
       runSlurm,
       slurmText});
  out.push_back({{"batch", "status"},
                 "each unit's state: the outputs on disk with Slurm's (squeue, sacct)",
                 "PLAN",
                 "States: done, ready, waiting, stale (an input or the output changed), failed, "
                 "and Slurm's pending, running, cancelled, timeout, out-of-memory, ... for units "
                 "submitted with `batch slurm --submit`.",
                 {{"scripts", "DIR", "the scripts folder of `batch slurm`", ""}},
                 1,
                 1,
                 runStatus,
                 statusText});
  out.push_back({{"batch", "unit"},
                 "run one unit of a plan (what `batch run` and each Slurm array task run)",
                 "PLAN",
                 "Checks the inputs against the plan, runs the command in a temporary folder "
                 "($TMPDIR), moves the output into place and records it. SIGTERM leaves no "
                 "output. A done unit is skipped unless --force.",
                 {{"unit", "ID", "the unit's id", ""}, {"force", "", "run even if done", ""}},
                 1,
                 1,
                 runUnitCommand,
                 unitText});
  return out;
}

}  // namespace skin::cli
