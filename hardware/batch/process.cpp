#include "hardware/batch/process.h"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstring>
#include <map>

#include "core/util/error.h"

extern char** environ;

namespace skin::batch {

namespace {

std::vector<std::string> environmentWith(const ProcessSpec& spec) {
  std::map<std::string, std::string> env;
  for (char** e = environ; *e != nullptr; ++e) {
    const std::string kv = *e;
    const auto eq = kv.find('=');
    if (eq != std::string::npos) env[kv.substr(0, eq)] = kv.substr(eq + 1);
  }
  for (const auto& [k, v] : spec.env) env[k] = v;
  std::vector<std::string> out;
  for (const auto& [k, v] : env) out.push_back(k + "=" + v);
  return out;
}

std::vector<char*> pointers(std::vector<std::string>& strings) {
  std::vector<char*> out;
  for (auto& s : strings) out.push_back(s.data());
  out.push_back(nullptr);
  return out;
}

// Reads what is available on `fd` into `into`; false at end of file.
bool drain(int fd, std::string& into) {
  char buffer[65536];
  const ssize_t n = ::read(fd, buffer, sizeof buffer);
  if (n > 0) into.append(buffer, static_cast<std::size_t>(n));
  return n > 0 || (n < 0 && (errno == EINTR || errno == EAGAIN));
}

}  // namespace

std::string lastLineOf(const std::string& text) {
  const std::size_t end = text.find_last_not_of("\n ");
  if (end == std::string::npos) return {};
  const std::size_t newline = text.rfind('\n', end);
  const std::size_t begin = newline == std::string::npos ? 0 : newline + 1;
  std::string line = text.substr(begin, end - begin + 1);
  for (const char* prefix : {"skinstudio: error: ", "skinstudio: "})
    if (line.rfind(prefix, 0) == 0) return line.substr(std::strlen(prefix));
  return line;
}

std::filesystem::path thisExecutable() {
  return std::filesystem::read_symlink("/proc/self/exe");
}

ProcessResult runProcess(const ProcessSpec& spec) {
  if (spec.argv.empty()) fail("runProcess: no program");
  const std::string program = spec.argv.front();
  int outPipe[2] = {-1, -1}, errPipe[2] = {-1, -1};
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  if (spec.captureOutput) {
    if (::pipe2(outPipe, O_CLOEXEC) != 0 || ::pipe2(errPipe, O_CLOEXEC) != 0)
      fail(program, ": cannot make a pipe (", std::strerror(errno), ")");
    posix_spawn_file_actions_adddup2(&actions, outPipe[1], 1);
    posix_spawn_file_actions_adddup2(&actions, errPipe[1], 2);
  }
  if (!spec.cwd.empty()) posix_spawn_file_actions_addchdir_np(&actions, spec.cwd.c_str());
  std::vector<std::string> args = spec.argv, env = environmentWith(spec);
  auto argp = pointers(args), envp = pointers(env);
  const auto start = std::chrono::steady_clock::now();
  pid_t pid = 0;
  const int rc = ::posix_spawnp(&pid, program.c_str(), &actions, nullptr, argp.data(), envp.data());
  posix_spawn_file_actions_destroy(&actions);
  if (spec.captureOutput) {
    ::close(outPipe[1]);
    ::close(errPipe[1]);
  }
  if (rc != 0) {
    if (spec.captureOutput) {
      ::close(outPipe[0]);
      ::close(errPipe[0]);
    }
    fail(program, ": cannot run (", std::strerror(rc), ")");
  }
  ProcessResult r;
  bool outOpen = spec.captureOutput, errOpen = spec.captureOutput;
  auto killAt = std::chrono::steady_clock::time_point::max();
  int status = 0;
  rusage usage{};
  for (;;) {
    if (outOpen || errOpen) {
      pollfd fds[2] = {{outOpen ? outPipe[0] : -1, POLLIN, 0},
                       {errOpen ? errPipe[0] : -1, POLLIN, 0}};
      if (::poll(fds, 2, 100) > 0) {
        if (fds[0].revents != 0) outOpen = drain(outPipe[0], r.out);
        if (fds[1].revents != 0) errOpen = drain(errPipe[0], r.err);
      }
    } else {
      ::usleep(100000);
    }
    const pid_t done = ::wait4(pid, &status, WNOHANG, &usage);
    if (done == pid && !outOpen && !errOpen) break;
    if (done == pid) {  // exited: read what is left in the pipes
      while (outOpen) outOpen = drain(outPipe[0], r.out);
      while (errOpen) errOpen = drain(errPipe[0], r.err);
      break;
    }
    const auto now = std::chrono::steady_clock::now();
    if (!r.stopped && spec.stop && spec.stop()) {
      r.stopped = true;
      ::kill(pid, SIGTERM);
      killAt = now + std::chrono::seconds(5);
    }
    if (now >= killAt) {
      ::kill(pid, SIGKILL);
      killAt = std::chrono::steady_clock::time_point::max();
    }
  }
  if (spec.captureOutput) {
    ::close(outPipe[0]);
    ::close(errPipe[0]);
  }
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  r.maxRssKiB = usage.ru_maxrss;
  r.exitCode = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  return r;
}

}  // namespace skin::batch
