#include "hardware/led/led_bench.h"

#include <algorithm>
#include <chrono>
#include <thread>

#include "hardware/led/led_controller.h"
#include "hardware/led/pty_emulator.h"
#include "hardware/runtime_info.h"

namespace skin::led {

namespace {

// Timeout × loss → the fraction of requests answered, the resends per request, and the latency a
// caller sees (the bench's seconds: the mean per request). A link that answers in 20 ms shows
// the trade-off: a timeout shorter than the link resends every request (the late reply to the
// first attempt is still accepted), a long one waits out every lost reply.
std::vector<bench::Result> timeouts(const bench::Options& opt) {
  hardware::ensureQtApplication();
  const int requests = opt.quick ? 40 : 200;
  std::vector<bench::Result> out;
  for (const double drop : {0.0, 0.1}) {
    for (const int timeoutMs : {15, 40, 200}) {
      FaultSpec faults;
      faults.delayUs = 20000;
      faults.dropReplies = drop;
      faults.seed = 17;
      std::atomic<bool> stop{false};
      PtyEmulator emulator({}, faults);
      std::thread server([&] { emulator.serve(stop); });
      struct Join {  // the server stops and joins on every way out, exceptions included
        std::atomic<bool>& stop;
        std::thread& thread;
        ~Join() {
          stop = true;
          if (thread.joinable()) thread.join();
        }
      } join{stop, server};
      LedController::Options o;
      o.timeoutMs = timeoutMs;
      o.retries = 3;
      o.backoffMs = 10;
      LedController::Options opening = o;
      opening.timeoutMs = 500;  // opening is not what is measured
      LedController c(opening);
      c.open(emulator.devicePath());
      c.setOptions(o);
      int answered = 0;
      std::vector<double> latency;
      const int attemptsBefore = c.attempts();
      for (int i = 0; i < requests; ++i) {
        const auto t0 = std::chrono::steady_clock::now();
        try {
          c.request("PING");
          ++answered;
        } catch (const Error&) {
        }
        latency.push_back(
            std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
      }
      const int attempts = c.attempts() - attemptsBefore;
      std::sort(latency.begin(), latency.end());
      double mean = 0;
      for (double l : latency) mean += l;
      mean /= static_cast<double>(latency.size());
      if (opt.log)
        opt.log("led.timeout: drop " + std::to_string(drop) + ", timeout " +
                std::to_string(timeoutMs) + " ms");
      out.push_back({"led.timeout",
                     {{"timeout_ms", timeoutMs},
                      {"retries", o.retries},
                      {"link_delay_ms", 20},
                      {"drop", drop},
                      {"requests", requests}},
                     {{"answered_fraction", static_cast<double>(answered) / requests},
                      {"attempts_per_request", static_cast<double>(attempts) / requests}},
                     mean,
                     {{"latency_p95_seconds",
                       latency[static_cast<std::size_t>(0.95 * (latency.size() - 1))]}}});
    }
  }
  return out;
}

}  // namespace

std::vector<bench::Case> benchCases() {
  return {{"led.timeout",
           "LED controller reply timeout x lost replies -> answered fraction, resends and "
           "latency, against the emulator on a pty with a 20 ms link",
           timeouts}};
}

}  // namespace skin::led
