#pragma once
// The one long-running-work primitive of skinstudio (docs/architecture.md): a JobContext carries
// a progress sink and a cancel token; parallelFor is the one parallel-loop mechanism. Results are
// deterministic because every index writes only its own output and chunking never changes what
// an index computes.
#include <atomic>
#include <cstddef>
#include <functional>
#include <string>

#include "core/util/error.h"

namespace skin {

// Thrown by work that notices its cancel token; front ends treat it as "stopped by the user".
class Cancelled : public Error {
 public:
  Cancelled() : Error("cancelled") {}
};

class CancelToken {
 public:
  void cancel() { cancelled_.store(true, std::memory_order_relaxed); }
  bool cancelled() const { return cancelled_.load(std::memory_order_relaxed); }
  void throwIfCancelled() const {
    if (cancelled()) throw Cancelled();
  }

 private:
  std::atomic<bool> cancelled_{false};
};

struct JobContext {
  // Called with the fraction done in [0, 1] and the current stage; may be called from any thread
  // but never concurrently (parallelFor serialises its calls).
  std::function<void(double fraction, const std::string& stage)> progress;
  const CancelToken* cancel = nullptr;
  int threads = 0;  // 0: all hardware threads
  std::string stage;

  bool cancelled() const { return cancel != nullptr && cancel->cancelled(); }
  void report(double fraction) const {
    if (progress) progress(fraction, stage);
  }
  // A stage of this job: its fractions [0, 1] fill [lo, hi] of this job's bar (so the bar and
  // its ETA move forward across stages), under `name` unless that is empty; same cancel token
  // and threads.
  JobContext sub(double lo, double hi, const std::string& name = {}) const;
};

// The threads parallel work uses by default: SKINSTUDIO_THREADS when set (a batch unit gets its
// share of a node: the Slurm task's CPUs, or the local runner's cores per unit), else the CPUs
// this process may run on. Throws skin::Error naming the variable when it is not 1 to 1024.
int hardwareThreads();

// Runs body(begin, end) over [0, count) in chunks of `grain` indices on ctx.threads threads.
// Rethrows the first exception a chunk threw; throws Cancelled when the token fires.
void parallelFor(std::size_t count, const std::function<void(std::size_t, std::size_t)>& body,
                 const JobContext& ctx = {}, std::size_t grain = 0);

}  // namespace skin
