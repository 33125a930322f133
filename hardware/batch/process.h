#pragma once
// Running another program and waiting for it: the batch units' `skinstudio` commands and Slurm's
// sbatch, squeue and sacct. Plain POSIX (posix_spawn), so that the wait can be stopped
// from a signal handler's flag and the child's peak memory is known.
#include <filesystem>
#include <functional>
#include <string>
#include <utility>
#include <vector>

namespace skin::batch {

struct ProcessSpec {
  std::vector<std::string> argv;  // argv[0] is looked up in PATH when it has no '/'
  std::filesystem::path cwd;      // empty: this process's
  std::vector<std::pair<std::string, std::string>> env;  // set on top of this environment
  bool captureOutput = false;  // stdout and stderr into the result; otherwise inherited
  // Polled about ten times a second: true sends the child SIGTERM, and SIGKILL 5 s later.
  std::function<bool()> stop;
};

struct ProcessResult {
  int exitCode = -1;     // the exit status, or 128 + the signal that ended it
  bool stopped = false;  // ended because `stop` said so
  std::string out, err;  // with captureOutput
  double seconds = 0;
  long maxRssKiB = 0;  // the child's peak resident memory
};

// Throws skin::Error naming the program when it cannot be started.
ProcessResult runProcess(const ProcessSpec& spec);

// The last non-empty line of a program's output (its error line), without the newline and
// without skinstudio's "skinstudio: error: " or "skinstudio: " prefix.
std::string lastLineOf(const std::string& text);

// The executable of this process (/proc/self/exe).
std::filesystem::path thisExecutable();

}  // namespace skin::batch
