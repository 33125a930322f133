#pragma once
// Progress for long CLI work: a bar with percentage and ETA on stderr when it is a terminal,
// nothing otherwise (so logs and --json pipelines stay clean).
#include <chrono>
#include <functional>
#include <string>
#include <utility>

#include "core/jobs/job.h"

namespace skin::cli {

class TerminalProgress {
 public:
  TerminalProgress();
  ~TerminalProgress();  // ends the line if a bar was drawn
  // The callback for JobContext::progress.
  std::function<void(double, const std::string&)> callback();
  bool enabled() const { return enabled_; }

 private:
  void draw(double fraction, const std::string& stage);
  bool enabled_;
  bool drawn_ = false;
  std::chrono::steady_clock::time_point start_, lastDraw_;
};

// The set-up every long command shares: a bar on stderr (when it is a terminal) and a
// JobContext wired to it, named after the command's first stage. Keep it alive for the work.
class CliJob {
 public:
  explicit CliJob(std::string stage = {}) {
    ctx.progress = progress_.callback();
    ctx.stage = std::move(stage);
  }
  CliJob(const CliJob&) = delete;
  CliJob& operator=(const CliJob&) = delete;
  JobContext ctx;

 private:
  TerminalProgress progress_;
};

// Ctrl-C and SIGTERM as the cancel token of long work (a capture stops between camera calls,
// a batch stops its running units) while the guard lives; one guard at a time.
class InterruptGuard {
 public:
  InterruptGuard();
  ~InterruptGuard();
  InterruptGuard(const InterruptGuard&) = delete;
  InterruptGuard& operator=(const InterruptGuard&) = delete;
  const CancelToken& token() const;
};

}  // namespace skin::cli
