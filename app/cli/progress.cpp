#include "app/cli/progress.h"

#include <signal.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>

namespace skin::cli {

TerminalProgress::TerminalProgress()
    : enabled_(::isatty(STDERR_FILENO) == 1),
      start_(std::chrono::steady_clock::now()),
      lastDraw_(start_) {}

TerminalProgress::~TerminalProgress() {
  if (drawn_) std::fputs("\n", stderr);
}

std::function<void(double, const std::string&)> TerminalProgress::callback() {
  if (!enabled_) return {};
  return [this](double f, const std::string& stage) { draw(f, stage); };
}

void TerminalProgress::draw(double fraction, const std::string& stage) {
  const auto now = std::chrono::steady_clock::now();
  if (fraction < 1.0 && now - lastDraw_ < std::chrono::milliseconds(100)) return;
  lastDraw_ = now;
  const double elapsed = std::chrono::duration<double>(now - start_).count();
  const int width = 30;
  const int filled = static_cast<int>(std::lround(fraction * width));
  char eta[32] = "";
  if (fraction > 0.02 && fraction < 1.0)
    std::snprintf(eta, sizeof eta, " ETA %.0f s", elapsed * (1.0 - fraction) / fraction);
  std::fprintf(stderr, "\r%s [%s%s] %3.0f%% %.1f s%s   ", stage.c_str(),
               std::string(static_cast<std::size_t>(filled), '#').c_str(),
               std::string(static_cast<std::size_t>(width - filled), '.').c_str(), fraction * 100.0,
               elapsed, eta);
  std::fflush(stderr);
  drawn_ = true;
}

namespace {

CancelToken gInterrupted;
struct sigaction gOldInt {
}, gOldTerm{};

void onInterrupt(int) {
  gInterrupted.cancel();  // an atomic store: safe in a signal handler
}

}  // namespace

InterruptGuard::InterruptGuard() {
  struct sigaction a {};
  a.sa_handler = onInterrupt;
  sigaction(SIGINT, &a, &gOldInt);
  sigaction(SIGTERM, &a, &gOldTerm);
}

InterruptGuard::~InterruptGuard() {
  sigaction(SIGINT, &gOldInt, nullptr);
  sigaction(SIGTERM, &gOldTerm, nullptr);
}

const CancelToken& InterruptGuard::token() const {
  return gInterrupted;
}

}  // namespace skin::cli
