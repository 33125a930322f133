#include "hardware/batch/batch_slurm.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

#include "core/util/atomic_file.h"
#include "core/util/file_read.h"
#include "core/util/json_io.h"
#include "core/util/parse.h"
#include "hardware/batch/batch_unit.h"
#include "hardware/batch/process.h"
#include "hardware/capture/journal.h"

namespace skin::batch {

namespace fs = std::filesystem;

namespace {

constexpr const char* kSubmissions = "submissions.jsonl";
constexpr std::size_t kMaxSubmissionBytes = 64 << 20;

// What a unit costs before any unit of its stage has run: a fixed start (reading the cached LUT,
// the search tree or the profiles) and a cost per megapixel on one core — about twice what
// `skinstudio bench --filter batch` measures at 6000 × 4000 on a 2-core machine (fit 13.9 s and
// 2.6 GiB, render 21.0 s and 2.0 GiB: docs/user-guide.md, "Many sessions"). Records of units of
// the same stage that ran replace them.
struct StageCost {
  double fixedSeconds, secondsPerMegapixelCore, fixedMiB, mibPerMegapixel;
};
StageCost defaultCost(const std::string& stage) {
  if (stage == "render") return {60, 3.5, 512, 85};
  return {60, 2.5, 512, 110};  // fit
}

std::string shellQuote(const std::string& s) {
  std::string out = "'";
  for (char c : s) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

std::string slurmTime(double seconds) {
  const long minutes = std::max(5L, static_cast<long>(std::ceil(seconds / 60.0)));
  std::ostringstream s;
  if (minutes >= 24 * 60) s << minutes / (24 * 60) << "-";
  const long m = minutes % (24 * 60);
  s << (m / 60 < 10 ? "0" : "") << m / 60 << ":" << (m % 60 < 10 ? "0" : "") << m % 60 << ":00";
  return s.str();
}

// The time and memory to ask for per task of a stage: three times the worst expected unit (from
// the records of units of this stage done already, scaled by pixels and cores, or the defaults).
void estimate(const Plan& plan, SlurmStage& st, int cpus) {
  double secondsPerPixelCore = 0, bytesPerPixel = 0, worstRssMiB = 0;
  int measured = 0;
  for (const auto& u : plan.units) {
    if (u.stage != st.stage || u.pixels <= 0) continue;
    const UnitDiskState d = unitDiskState(plan, u);
    if (d.state != UnitState::Done || d.seconds <= 0) continue;
    // Scaled by pixels only: the record does not say how many cores the unit had (the margin of
    // three below covers a task given fewer).
    secondsPerPixelCore = std::max(secondsPerPixelCore, d.seconds / static_cast<double>(u.pixels));
    bytesPerPixel = std::max(bytesPerPixel, d.maxRssKiB * 1024.0 / static_cast<double>(u.pixels));
    worstRssMiB = std::max(worstRssMiB, d.maxRssKiB / 1024.0);
    ++measured;
  }
  std::int64_t pixels = 0;
  for (const auto& id : st.units) pixels = std::max(pixels, plan.unit(id).pixels);
  const double mp = static_cast<double>(pixels) / 1e6;
  double seconds = 0, mib = 0;
  if (measured > 0) {
    st.estimateSource = "records";
    seconds = secondsPerPixelCore * static_cast<double>(pixels) + 60;
    mib = std::max(worstRssMiB, bytesPerPixel * static_cast<double>(pixels) / (1 << 20));
  } else {
    st.estimateSource = "defaults";
    const StageCost c = defaultCost(st.stage);
    seconds = c.fixedSeconds + c.secondsPerMegapixelCore * mp / cpus;
    mib = c.fixedMiB + c.mibPerMegapixel * mp;
  }
  if (st.time.empty()) st.time = slurmTime(3 * seconds);
  if (st.mem.empty())
    st.mem = std::to_string(static_cast<long>(std::ceil(1.5 * mib / 256) * 256)) + "M";
}

std::string stageScript(const SlurmStage& st, const SlurmOptions& o, const fs::path& exe,
                        const fs::path& plan, const fs::path& dir) {
  std::ostringstream s;
  s << "#!/bin/bash\n"
    << "# skinstudio " << SKIN_VERSION << ": stage " << st.stage << " of " << plan.string()
    << ", one array task per unit (written by `skinstudio batch slurm`)\n"
    << "#SBATCH --job-name=skinstudio-" << st.stage << "\n"
    << "#SBATCH --array=0-" << st.units.size() - 1 << "\n"
    << "#SBATCH --cpus-per-task=" << o.cpus << "\n"
    << "#SBATCH --mem=" << st.mem << "\n"
    << "#SBATCH --time=" << st.time << "\n"
    << "#SBATCH --output=" << (dir / "logs" / (st.stage + "-%A_%a.log")).string() << "\n"
    << "#SBATCH --kill-on-invalid-dep=yes\n";
  if (!o.partition.empty()) s << "#SBATCH --partition=" << o.partition << "\n";
  s << "set -euo pipefail\nunits=(\n";
  for (const auto& id : st.units) s << "  " << shellQuote(id) << "\n";
  s << ")\n"
    << "# The task uses the cores it asked for, not the whole node.\n"
    << "export SKINSTUDIO_THREADS=\"${SLURM_CPUS_PER_TASK:-1}\"\n"
    << "exec " << shellQuote(exe.string()) << " batch unit " << shellQuote(plan.string())
    << " --unit \"${units[$SLURM_ARRAY_TASK_ID]}\"\n";
  return s.str();
}

std::string submitScript(const std::vector<SlurmStage>& stages) {
  std::ostringstream s;
  s << "#!/bin/bash\n# Submits the stages in order, each waiting for the one before.\n"
    << "set -euo pipefail\ncd \"$(dirname \"$0\")\"\nprevious=\n";
  for (const auto& st : stages)
    s << "id=$(sbatch --parsable ${previous:+--dependency=afterok:$previous} "
      << shellQuote(st.script.filename().string()) << ")\nprevious=${id%%;*}\necho "
      << shellQuote(st.stage) << " \"$previous\"\n";
  return s.str();
}

std::vector<nlohmann::json> readSubmissions(const fs::path& dir) {
  std::vector<nlohmann::json> out;
  const fs::path file = dir / kSubmissions;
  std::error_code ec;
  if (!fs::exists(file, ec)) return out;
  std::istringstream lines(readTextFile(file, kMaxSubmissionBytes));
  int n = 0;
  for (std::string line; std::getline(lines, line);) {
    ++n;
    if (line.empty()) continue;
    out.push_back(interpretJson(concat(file.string(), ":", n), [&] {
      nlohmann::json j = parseJson(line, concat(file.string(), ":", n));
      (void)j.at("job_id").get<std::string>();
      (void)j.at("units").get<std::vector<std::string>>();
      return j;
    }));
  }
  return out;
}

void appendSubmission(const fs::path& dir, const nlohmann::json& record) {
  const fs::path file = dir / kSubmissions;
  std::string text;
  std::error_code ec;
  if (fs::exists(file, ec)) text = readTextFile(file, kMaxSubmissionBytes);
  writeFileAtomic(file, text + jsonText(record) + "\n");
}

// Slurm's state of each array task ("JOB_INDEX" → state, exit code, reason) for the given jobs.
struct TaskState {
  std::string state, exitCode, reason;
};
std::map<std::string, TaskState> slurmStates(const std::set<std::string>& jobs);

std::string runSbatch(const std::vector<std::string>& args) {
  ProcessSpec spec;
  spec.argv = {"sbatch", "--parsable"};
  spec.argv.insert(spec.argv.end(), args.begin(), args.end());
  spec.captureOutput = true;
  const ProcessResult p = runProcess(spec);
  std::string out = p.out.substr(0, p.out.find_first_of(";\n"));
  if (p.exitCode != 0 || out.empty())
    fail("sbatch ", args.back(), ": ",
         p.err.empty() ? "no job id" : p.err.substr(0, p.err.find_last_not_of('\n') + 1));
  return out;
}

void refuseActiveSubmissions(const fs::path& dir) {
  std::set<std::string> jobs;
  for (const auto& s : readSubmissions(dir)) jobs.insert(s["job_id"].get<std::string>());
  if (jobs.empty()) return;
  for (const auto& [task, st] : slurmStates(jobs))
    if (st.state == "PENDING" || st.state == "RUNNING" || st.state == "CONFIGURING" ||
        st.state == "COMPLETING" || st.state == "SUSPENDED" || st.state == "REQUEUED")
      fail("job ", task, " of an earlier submission of this plan is ", st.state,
           ": wait for it or cancel it (scancel) before submitting again");
}

}  // namespace

fs::path defaultScriptsDir(const fs::path& planPath) {
  fs::path p = planPath;
  if (p.extension() == ".json") p.replace_extension();
  return p.string() + ".slurm";
}

void SlurmOptions::check() const {
  if (planPath.empty()) fail("batch slurm: no plan file");
  if (cpus < 1 || cpus > 1024) fail("--cpus: ", cpus, " is not from 1 to 1024");
  auto plain = [](const std::string& v, const char* what) {
    for (char c : v)
      if (!std::isalnum(static_cast<unsigned char>(c)) && c != ':' && c != '-' && c != '_' &&
          c != ',' && c != '.')
        fail(what, ": '", v, "' has a character sbatch does not take here");
  };
  plain(partition, "--partition");
  plain(time, "--time");
  plain(mem, "--mem");
}

nlohmann::json SlurmResult::toJson() const {
  nlohmann::json s = nlohmann::json::array();
  for (const auto& st : stages)
    s.push_back(
        {{"stage", st.stage},
         {"script", st.script.string()},
         {"units", st.units.size()},
         {"time", st.time},
         {"mem", st.mem},
         {"estimate", st.estimateSource},
         {"job_id", st.jobId.empty() ? nlohmann::json(nullptr) : nlohmann::json(st.jobId)}});
  return {{"scripts", scriptsDir.string()},
          {"submit_script", submitScript.string()},
          {"done", done},
          {"stages", s}};
}

SlurmResult writeSlurm(const Plan& plan, const SlurmOptions& o) {
  o.check();
  SlurmResult r;
  r.scriptsDir = o.scriptsDir.empty() ? defaultScriptsDir(o.planPath) : o.scriptsDir;
  const fs::path planPath = fs::absolute(o.planPath);
  const fs::path exe = o.executable.empty() ? thisExecutable() : fs::absolute(o.executable);
  for (const auto& stage : plan.stages) {
    SlurmStage st{stage, r.scriptsDir / (stage + ".sbatch"), {}, o.time, o.mem, {}, {}};
    for (const auto& u : plan.units)
      if (u.stage == stage) {
        if (unitDiskState(plan, u).state == UnitState::Done)
          ++r.done;
        else
          st.units.push_back(u.id);
      }
    if (st.units.empty()) continue;
    estimate(plan, st, o.cpus);
    r.stages.push_back(std::move(st));
  }
  fs::create_directories(r.scriptsDir / "logs");
  for (const auto& st : r.stages)
    writeFileAtomic(st.script, stageScript(st, o, exe, planPath, fs::absolute(r.scriptsDir)));
  r.submitScript = r.scriptsDir / "submit.sh";
  writeFileAtomic(r.submitScript, submitScript(r.stages));
  if (!o.submit) return r;
  refuseActiveSubmissions(r.scriptsDir);
  std::string previous;
  for (auto& st : r.stages) {
    std::vector<std::string> args;
    if (!previous.empty()) args.push_back("--dependency=afterok:" + previous);
    args.push_back(st.script.string());
    st.jobId = runSbatch(args);
    previous = st.jobId;
    appendSubmission(r.scriptsDir, {{"time", capture::utcNow()},
                                    {"stage", st.stage},
                                    {"job_id", st.jobId},
                                    {"units", st.units}});
  }
  return r;
}

}  // namespace skin::batch

namespace skin::batch {

namespace {

ProcessResult query(std::vector<std::string> argv) {
  ProcessSpec spec;
  spec.argv = std::move(argv);
  spec.captureOutput = true;
  return runProcess(spec);
}

std::vector<std::string> words(const std::string& line) {
  std::vector<std::string> out;
  std::istringstream in(line);
  for (std::string w; in >> w;) out.push_back(w);
  return out;
}

// squeue's exit_code is the raw wait status; shown as sacct does, "exit:signal" (empty when
// squeue printed something else).
std::string exitCodeOf(const std::string& status) {
  double value = 0;
  try {
    value = parseNumber(status, "squeue exit_code");
  } catch (const Error&) {
    return {};
  }
  if (value < 0 || value > 65535 || value != std::floor(value)) return {};
  const int s = static_cast<int>(value);
  return concat((s >> 8) & 0xff, ":", s & 0x7f);
}

// Tasks the controller has forgotten (MinJobAge passed) from accounting, where the cluster keeps
// it (slurmdbd); without it sacct fails and only the disk knows.
void accountedStates(const std::set<std::string>& jobs, std::map<std::string, TaskState>& out) {
  std::string list;
  for (const auto& j : jobs) list += (list.empty() ? "" : ",") + j;
  const ProcessResult acct =
      query({"sacct", "-n", "-P", "-X", "-j", list, "-o", "JobID,State,ExitCode"});
  if (acct.exitCode != 0) return;
  std::istringstream lines(acct.out);
  for (std::string line; std::getline(lines, line);) {
    std::vector<std::string> f;
    std::istringstream fields(line);
    for (std::string x; std::getline(fields, x, '|');) f.push_back(x);
    if (f.size() < 3 || f[0].find('[') != std::string::npos) continue;  // a pending range
    out.emplace(f[0], TaskState{f[1].substr(0, f[1].find(' ')), f[2], ""});
  }
}

// Slurm's state of every array task of `jobs`: squeue for what the controller still holds
// (queued, running, and finished within MinJobAge: -t all), then accounting for the rest.
std::map<std::string, TaskState> slurmStates(const std::set<std::string>& jobs) {
  std::map<std::string, TaskState> out;
  const ProcessResult q = query(
      {"squeue", "-h", "-r", "-t", "all", "-O", "JobArrayID:48,State:24,Reason:64,exit_code:16"});
  if (q.exitCode != 0)
    fail("squeue: ", q.err.empty() ? "failed" : q.err.substr(0, q.err.find('\n')),
         " (is this a Slurm submit host?)");
  std::istringstream lines(q.out);
  bool missing = false;
  for (std::string line; std::getline(lines, line);) {
    const std::vector<std::string> f = words(line);
    if (f.size() < 3 || !jobs.count(f[0].substr(0, f[0].find('_')))) continue;
    out[f[0]] = {f[1], f.size() > 3 ? exitCodeOf(f[3]) : "", f[2] == "None" ? "" : f[2]};
  }
  for (const auto& j : jobs) {
    const bool known = std::any_of(out.begin(), out.end(), [&](const auto& kv) {
      return kv.first.substr(0, kv.first.find('_')) == j;
    });
    missing = missing || !known;
  }
  if (missing) accountedStates(jobs, out);  // emplace: what squeue said wins
  return out;
}

// The state a user reads: the disk's when the unit is done or Slurm knows nothing of it (or
// says it completed); otherwise Slurm's, in lower case: pending, running, failed, cancelled,
// timeout, out-of-memory, node-fail, ...
std::string combinedState(const UnitDiskState& d, const TaskState* s) {
  if (d.state == UnitState::Done || s == nullptr || s->state == "COMPLETED")
    return unitStateName(d.state);
  std::string st = s->state;
  for (char& c : st)
    c = c == '_' ? '-' : static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return st;
}

}  // namespace

nlohmann::json batchStatus(const Plan& plan, const fs::path& planPath, const fs::path& scripts) {
  const fs::path dir = scripts.empty() ? defaultScriptsDir(planPath) : scripts;
  // The latest submission of each unit: its job and array index.
  std::map<std::string, std::pair<std::string, std::size_t>> submitted;
  std::set<std::string> jobs;
  for (const auto& s : readSubmissions(dir)) {
    const auto units = s["units"].get<std::vector<std::string>>();
    for (std::size_t i = 0; i < units.size(); ++i) submitted[units[i]] = {s["job_id"], i};
    jobs.insert(s["job_id"].get<std::string>());
  }
  const std::map<std::string, TaskState> slurm =
      jobs.empty() ? std::map<std::string, TaskState>{} : slurmStates(jobs);
  std::map<std::string, UnitState> disk;
  nlohmann::json units = nlohmann::json::array();
  std::map<std::string, int> counts;
  for (const auto& u : plan.units) {
    UnitDiskState d = unitDiskState(plan, u);
    if (d.state == UnitState::Ready)
      for (const auto& dep : u.after)
        if (disk.at(dep) != UnitState::Done) d.state = UnitState::Waiting;
    disk[u.id] = d.state;
    nlohmann::json row = {{"unit", u.id}, {"stage", u.stage}, {"disk", unitStateName(d.state)}};
    if (!d.why.empty()) row["why"] = d.why;
    if (d.attempts > 0) row["failed_attempts"] = d.attempts;
    const TaskState* task = nullptr;
    if (const auto it = submitted.find(u.id); it != submitted.end()) {
      const std::string id = it->second.first + "_" + std::to_string(it->second.second);
      row["slurm"] = {{"task", id}};
      if (const auto found = slurm.find(id); found != slurm.end()) {
        task = &found->second;
        row["slurm"]["state"] = task->state;
        if (!task->exitCode.empty()) row["slurm"]["exit_code"] = task->exitCode;
        if (!task->reason.empty()) row["slurm"]["reason"] = task->reason;
      }
    }
    const std::string state = combinedState(d, task);
    row["state"] = state;
    ++counts[state];
    units.push_back(row);
  }
  return {{"plan", planPath.string()},
          {"units", units},
          {"counts", counts},
          {"total", plan.units.size()}};
}

}  // namespace skin::batch
