#include "core/jobs/job.h"

#include <sched.h>

#include <algorithm>
#include <cstdlib>
#include <exception>
#include <mutex>
#include <thread>
#include <vector>

namespace skin {

JobContext JobContext::sub(double lo, double hi, const std::string& name) const {
  if (!(lo >= 0 && lo <= hi && hi <= 1))
    fail("JobContext::sub: range [", lo, ", ", hi, "] is not inside [0, 1]");
  JobContext c = *this;
  if (!name.empty()) c.stage = name;
  if (progress) {
    c.progress = [outer = progress, lo, hi](double f, const std::string& stageName) {
      outer(lo + (hi - lo) * f, stageName);
    };
  }
  return c;
}

namespace {

int threadsOfThisMachine() {
  // The CPUs this process may run on (taskset, a cgroup's cpuset, a scheduler's binding), not
  // all the machine has.
  cpu_set_t set;
  CPU_ZERO(&set);
  if (::sched_getaffinity(0, sizeof set, &set) == 0 && CPU_COUNT(&set) > 0) return CPU_COUNT(&set);
  const unsigned n = std::thread::hardware_concurrency();
  return n == 0 ? 1 : static_cast<int>(n);
}

}  // namespace

int hardwareThreads() {
  static const int threads = [] {
    const char* env = std::getenv("SKINSTUDIO_THREADS");
    if (env == nullptr || *env == '\0') return threadsOfThisMachine();
    char* end = nullptr;
    const long n = std::strtol(env, &end, 10);
    if (*end != '\0' || n < 1 || n > 1024)
      fail("SKINSTUDIO_THREADS: '", env, "' is not a whole number from 1 to 1024");
    return static_cast<int>(n);
  }();
  return threads;
}

void parallelFor(std::size_t count, const std::function<void(std::size_t, std::size_t)>& body,
                 const JobContext& ctx, std::size_t grain) {
  if (count == 0) return;
  const int threads = std::max(1, ctx.threads > 0 ? ctx.threads : hardwareThreads());
  if (grain == 0)
    grain = std::max<std::size_t>(1, count / (static_cast<std::size_t>(threads) * 16));
  const std::size_t chunks = (count + grain - 1) / grain;

  std::atomic<std::size_t> nextChunk{0};
  std::size_t doneChunks = 0;  // guarded by progressMutex
  std::atomic<bool> stop{false};
  std::exception_ptr firstError;
  std::mutex errorMutex, progressMutex;

  auto worker = [&] {
    for (;;) {
      if (stop.load(std::memory_order_relaxed)) return;
      if (ctx.cancelled()) {
        stop = true;
        return;
      }
      const std::size_t chunk = nextChunk.fetch_add(1);
      if (chunk >= chunks) return;
      const std::size_t begin = chunk * grain;
      const std::size_t end = std::min(count, begin + grain);
      try {
        body(begin, end);
      } catch (...) {
        std::lock_guard lock(errorMutex);
        if (!firstError) firstError = std::current_exception();
        stop = true;
        return;
      }
      if (ctx.progress) {
        // Counted under the lock so that reports are monotone.
        std::lock_guard lock(progressMutex);
        ctx.report(static_cast<double>(++doneChunks) / static_cast<double>(chunks));
      }
    }
  };

  const std::size_t spawn = std::min<std::size_t>(static_cast<std::size_t>(threads), chunks);
  std::vector<std::thread> pool;
  pool.reserve(spawn - 1);
  for (std::size_t t = 1; t < spawn; ++t) pool.emplace_back(worker);
  worker();
  for (auto& t : pool) t.join();
  if (firstError) std::rethrow_exception(firstError);
  if (ctx.cancelled()) throw Cancelled();
}

}  // namespace skin
