#include "hardware/batch/batch_run.h"

#include <chrono>
#include <condition_variable>
#include <deque>
#include <map>
#include <mutex>
#include <thread>

#include "hardware/batch/batch_unit.h"
#include "hardware/batch/process.h"

namespace skin::batch {

namespace {

enum class Step { Todo, Running, Done, Failed, NotRun };

struct Finished {
  std::size_t unit = 0;
  ProcessResult process;
  std::string error;  // when the process could not be started
};

// The scheduling state of one run: which units are where, and the threads that wait for the
// running units' processes.
class LocalRun {
 public:
  LocalRun(const Plan& plan, const LocalRunOptions& o, const JobContext& ctx)
      : plan_(plan),
        o_(o),
        ctx_(ctx),
        steps_(plan.units.size(), Step::Todo),
        attempts_(plan.units.size(), 0) {
    for (std::size_t i = 0; i < plan.units.size(); ++i) at_[plan.units[i].id] = i;
    exe_ = o.executable.empty() ? thisExecutable() : o.executable;
    unitThreads_ = std::max(1, hardwareThreads() / o.jobs);
  }

  LocalRunResult run() {
    const auto start = std::chrono::steady_clock::now();
    result_.units = plan_.units.size();
    for (std::size_t i = 0; i < plan_.units.size(); ++i)
      if (unitDiskState(plan_, plan_.units[i]).state == UnitState::Done) {
        steps_[i] = Step::Done;
        ++result_.skipped;
      }
    report();
    for (;;) {
      markNotRun();
      launchReady();
      markNotRun();  // after the units launchReady refused for their inputs
      if (running_ == 0) break;
      std::unique_lock lock(mutex_);
      finishedChanged_.wait(lock, [&] { return !finished_.empty(); });
      std::deque<Finished> done;
      done.swap(finished_);
      lock.unlock();
      for (auto& f : done) settle(f);
      report();
    }
    result_.seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    if (ctx_.cancelled()) throw Cancelled();
    return result_;
  }

 private:
  bool waitsFor(std::size_t i, Step s) const {
    for (const auto& dep : plan_.units[i].after)
      if (steps_[at_.at(dep)] == s) return true;
    return false;
  }
  bool ready(std::size_t i) const {
    for (const auto& dep : plan_.units[i].after)
      if (steps_[at_.at(dep)] != Step::Done) return false;
    return true;
  }

  // Units after a failed one will not run; repeated until nothing changes (the plan's order
  // puts every unit after what it waits for, so one pass suffices, but a pass is cheap).
  void markNotRun() {
    for (bool changed = true; changed;) {
      changed = false;
      for (std::size_t i = 0; i < steps_.size(); ++i)
        if (steps_[i] == Step::Todo && (waitsFor(i, Step::Failed) || waitsFor(i, Step::NotRun))) {
          steps_[i] = Step::NotRun;
          ++result_.notRun;
          changed = true;
        }
    }
  }

  void launchReady() {
    for (std::size_t i = 0; i < steps_.size() && running_ < o_.jobs && !ctx_.cancelled(); ++i) {
      if (steps_[i] != Step::Todo || !ready(i)) continue;
      const PlanUnit& u = plan_.units[i];
      try {
        checkUnitInputs(plan_, u);  // a stale input does not get better by trying again
      } catch (const Error& e) {
        steps_[i] = Step::Failed;
        recordUnitFailure(plan_, u, 1, e.what());
        result_.failures.push_back({u.id, ++attempts_[i], e.what()});
        continue;
      }
      steps_[i] = Step::Running;
      ++attempts_[i];
      ++running_;
      threads_[i] = std::thread([this, i] { runOne(i); });
    }
  }

  void runOne(std::size_t i) {
    ProcessSpec spec;
    spec.argv = {exe_.string(), "batch", "unit", o_.planPath.string(), "--unit", plan_.units[i].id};
    spec.env = {{"SKINSTUDIO_THREADS", std::to_string(unitThreads_)}};
    spec.captureOutput = true;
    spec.stop = [this] { return ctx_.cancelled(); };
    Finished f;
    f.unit = i;
    try {
      f.process = runProcess(spec);
    } catch (const Error& e) {
      f.error = e.what();
    }
    const std::lock_guard lock(mutex_);
    finished_.push_back(std::move(f));
    finishedChanged_.notify_one();
  }

  void settle(Finished& f) {
    threads_.at(f.unit).join();
    threads_.erase(f.unit);
    --running_;
    const std::size_t i = f.unit;
    if (f.error.empty() && f.process.exitCode == 0) {
      steps_[i] = Step::Done;
      ++result_.ran;
      result_.unitSeconds.push_back(f.process.seconds);
      return;
    }
    if (attempts_[i] <= o_.retries && !ctx_.cancelled()) {
      steps_[i] = Step::Todo;  // tried again at the next launch
      return;
    }
    steps_[i] = Step::Failed;
    std::string why = f.error.empty() ? lastLineOf(f.process.err) : f.error;
    if (why.empty()) why = "exit status " + std::to_string(f.process.exitCode);
    result_.failures.push_back({plan_.units[i].id, attempts_[i], why});
  }

  void report() const {
    std::size_t settled = 0;
    for (Step s : steps_) settled += s == Step::Done || s == Step::Failed || s == Step::NotRun;
    if (ctx_.progress)
      ctx_.progress(steps_.empty() ? 1.0 : static_cast<double>(settled) / steps_.size(),
                    concat(settled, " of ", steps_.size(), " units"));
  }

  const Plan& plan_;
  const LocalRunOptions& o_;
  const JobContext& ctx_;
  std::vector<Step> steps_;
  std::vector<int> attempts_;
  std::map<std::string, std::size_t> at_;
  std::filesystem::path exe_;
  int unitThreads_ = 1;
  int running_ = 0;
  std::map<std::size_t, std::thread> threads_;
  std::mutex mutex_;
  std::condition_variable finishedChanged_;
  std::deque<Finished> finished_;
  LocalRunResult result_;
};

}  // namespace

void LocalRunOptions::check() const {
  if (planPath.empty()) fail("batch run: no plan file");
  if (jobs < 1 || jobs > 256) fail("--jobs: ", jobs, " is not from 1 to 256");
  if (retries < 0 || retries > 10) fail("--retries: ", retries, " is not from 0 to 10");
}

nlohmann::json LocalRunResult::toJson() const {
  nlohmann::json f = nlohmann::json::array();
  for (const auto& x : failures)
    f.push_back({{"unit", x.id}, {"attempts", x.attempts}, {"error", x.error}});
  return {
      {"units", units},    {"skipped", skipped}, {"ran", ran},        {"failed", failures.size()},
      {"not_run", notRun}, {"failures", f},      {"seconds", seconds}};
}

LocalRunResult runLocal(const Plan& plan, const LocalRunOptions& o, const JobContext& ctx) {
  o.check();
  return LocalRun(plan, o, ctx).run();
}

}  // namespace skin::batch
