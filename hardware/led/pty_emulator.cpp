#include "hardware/led/pty_emulator.h"

#include <fcntl.h>
#include <poll.h>
#include <pty.h>
#include <termios.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <deque>
#include <thread>

#include "core/util/parse.h"

namespace skin::led {

FaultSpec FaultSpec::parse(std::string_view text) {
  FaultSpec f;
  std::size_t start = 0;
  while (start < text.size()) {
    const std::size_t comma = std::min(text.find(',', start), text.size());
    const std::string_view item = text.substr(start, comma - start);
    start = comma + 1;
    if (item.empty()) continue;
    const std::size_t eq = item.find('=');
    if (eq == std::string_view::npos) fail("--faults: '", item, "' is not KEY=VALUE");
    const std::string_view key = item.substr(0, eq);
    std::string_view value = item.substr(eq + 1);
    auto withUnit = [&](std::string_view unit, double scale) {
      if (value.size() > unit.size() && value.substr(value.size() - unit.size()) == unit)
        return parseNumber(value.substr(0, value.size() - unit.size()), key) * scale;
      fail("--faults: ", key, "='", value, "' needs the unit ", unit);
    };
    // A whole number in [lo, hi]: casting a double outside its type's range is undefined.
    auto whole = [&](double lo, double hi) {
      const double n = parseNumber(value, key);
      if (!(n >= lo && n <= hi && n == std::floor(n)))
        fail("--faults: ", key, "=", value, " is not a whole number in ", lo, "..", hi);
      return n;
    };
    auto probability = [&] {
      const double p = parseNumber(value, key);
      if (p < 0 || p > 1) fail("--faults: ", key, "=", value, " is not a probability in 0..1");
      return p;
    };
    if (key == "drop") {
      f.dropReplies = probability();
    } else if (key == "garbage") {
      f.garbage = probability();
    } else if (key == "delay") {
      const double us = withUnit("ms", 1000.0);
      if (!(us >= 0 && us <= 3.6e9)) fail("--faults: delay=", value, " is not in 0..3600000ms");
      f.delayUs = static_cast<Micros>(us);
    } else if (key == "disconnect-after") {
      f.disconnectAfter = static_cast<int>(whole(1, 1e9));
    } else if (key == "overtemp-after") {
      f.overTemperatureAfterS = withUnit("s", 1.0);
    } else if (key == "seed") {
      f.seed = static_cast<unsigned>(whole(0, 4294967295.0));
    } else {
      fail("--faults: unknown fault '", key,
           "' (drop, garbage, delay, disconnect-after, overtemp-after, seed)");
    }
  }
  f.check();
  return f;
}

void FaultSpec::check() const {
  if (!(dropReplies >= 0 && dropReplies <= 1))
    fail("LED faults: dropReplies = ", dropReplies, " is not a probability in 0..1");
  if (!(garbage >= 0 && garbage <= 1))
    fail("LED faults: garbage = ", garbage, " is not a probability in 0..1");
  if (delayUs < 0 || delayUs > Micros{3600000000})
    fail("LED faults: delayUs = ", delayUs, " is not in 0..3600 s");
  if (disconnectAfter < 0) fail("LED faults: disconnectAfter = ", disconnectAfter, " is negative");
  if (!(overTemperatureAfterS >= 0 && overTemperatureAfterS < 1e9))
    fail("LED faults: overTemperatureAfterS = ", overTemperatureAfterS, " is not in 0..1e9 s");
}

PtyEmulator::PtyEmulator(FirmwareOptions firmware, FaultSpec faults, std::filesystem::path link)
    : options_((firmware.check(), std::move(firmware))),
      firmware_(options_),
      faults_(faults),
      link_(std::move(link)),
      rng_(faults.seed) {
  openPty();
}

PtyEmulator::~PtyEmulator() {
  closePty();
  if (!link_.empty()) {
    std::error_code ec;
    std::filesystem::remove(link_, ec);
  }
}

void PtyEmulator::openPty() {
  char name[256] = {};
  if (openpty(&master_, &slave_, name, nullptr, nullptr) != 0)
    fail("led emulate: cannot open a pseudo-terminal: ", std::strerror(errno));
  // Raw bytes both ways: no echo, no line editing, no CR/LF translation, as a CDC device.
  termios tio{};
  tcgetattr(slave_, &tio);
  cfmakeraw(&tio);
  tcsetattr(slave_, TCSANOW, &tio);
  fcntl(master_, F_SETFL, fcntl(master_, F_GETFL) | O_NONBLOCK);
  fcntl(master_, F_SETFD, FD_CLOEXEC);  // not inherited by processes the emulator starts
  fcntl(slave_, F_SETFD, FD_CLOEXEC);
  slavePath_ = name;
  if (!link_.empty()) {
    // Replace the link atomically: a host reopening it never sees it missing or half-made.
    const std::filesystem::path temporary = link_.string() + ".new";
    std::error_code ec;
    std::filesystem::remove(temporary, ec);
    try {
      std::filesystem::create_symlink(slavePath_, temporary);
      std::filesystem::rename(temporary, link_);
    } catch (const std::filesystem::filesystem_error& e) {
      closePty();
      fail("led emulate: cannot make the link ", link_.string(), ": ", e.code().message());
    }
  }
}

void PtyEmulator::closePty() {
  // The slave is held open by the emulator too, so a host closing its end never hangs the
  // master up; closing both is the unplug.
  if (slave_ >= 0) ::close(slave_);
  if (master_ >= 0) ::close(master_);
  master_ = slave_ = -1;
}

std::array<std::uint32_t, kChannelCount> PtyEmulator::levels() const {
  std::array<std::uint32_t, kChannelCount> out{};
  for (int c = 0; c < kChannelCount; ++c)
    out[static_cast<std::size_t>(c)] = lit_[static_cast<std::size_t>(c)].load();
  return out;
}

void PtyEmulator::serve(const std::atomic<bool>& stop,
                        const std::function<void(const std::string&)>& log) {
  using Clock = std::chrono::steady_clock;
  auto start = Clock::now();  // the firmware's clock: restarts on a replug
  const auto began = std::chrono::steady_clock::now();  // fault injection's clock: never
  auto now = [&] {
    return std::chrono::duration_cast<std::chrono::microseconds>(Clock::now() - start).count();
  };
  auto note = [&](const std::string& s) {
    if (log) log(s);
  };
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  std::deque<std::pair<Micros, std::string>> outbox;  // due time, line with LF
  std::string input;
  bool discarding = false;  // inside an over-long line
  int requests = 0;
  bool heated = false;

  auto send = [&](const std::string& line, bool reply) {
    if (reply && uniform(rng_) < faults_.dropReplies) {
      note("fault: dropped reply '" + line + "'");
      return;
    }
    if (reply && uniform(rng_) < faults_.garbage) {
      std::string junk = "\x01\xfe garbage";
      for (int i = 0; i < 8; ++i) junk += static_cast<char>('A' + rng_() % 26);
      outbox.emplace_back(now() + faults_.delayUs, junk + "\n");
      note("fault: garbage line");
    }
    outbox.emplace_back(now() + faults_.delayUs, line + "\n");
  };

  while (!stop.load()) {
    pollfd p{master_, POLLIN, 0};
    ::poll(&p, 1, 2);
    char buffer[512];
    for (;;) {
      const ssize_t n = ::read(master_, buffer, sizeof buffer);
      if (n <= 0) break;  // EAGAIN, or EIO while no host has the slave open
      for (ssize_t i = 0; i < n; ++i) {
        const char c = buffer[i];
        if (c == '\n') {
          if (!input.empty() && input.back() == '\r') input.pop_back();
          if (discarding) {
            send(concat("0 ERR overflow line longer than ", kMaxLineBytes - 1, " bytes"), true);
          } else if (!input.empty()) {
            ++requests;
            const LedFirmware::Response response = firmware_.handle(input, now());
            for (const std::string& e : response.due) send(e, false);
            send(response.reply, true);
            for (const std::string& e : response.caused) send(e, false);
          }
          input.clear();
          discarding = false;
        } else if (!discarding) {
          input += c;
          if (input.size() >= kMaxLineBytes) {
            discarding = true;
            input.clear();
          }
        }
      }
    }
    if (faults_.overTemperatureAfterS > 0 && !heated &&
        std::chrono::duration<double>(Clock::now() - began).count() >
            faults_.overTemperatureAfterS) {
      heated = true;
      firmware_.setAmbient(95.0);
      note("fault: ambient temperature raised to 95 C");
    }
    for (const std::string& e : firmware_.advance(now())) send(e, false);
    for (int c = 0; c < kChannelCount; ++c)
      lit_[static_cast<std::size_t>(c)].store(firmware_.levels()[static_cast<std::size_t>(c)]);
    while (!outbox.empty() && outbox.front().first <= now()) {
      const std::string& line = outbox.front().second;
      // A host that is not reading must not stall the emulator: drop what the pty cannot take.
      // Whole lines only: a host that stops reading loses lines, never half of one.
      std::size_t sent = 0;
      for (int tries = 0; sent < line.size() && tries < 100; ++tries) {
        const ssize_t w = ::write(master_, line.data() + sent, line.size() - sent);
        if (w > 0) {
          sent += static_cast<std::size_t>(w);
        } else if (errno == EAGAIN) {
          pollfd out{master_, POLLOUT, 0};
          ::poll(&out, 1, 1);
        } else {
          break;
        }
      }
      outbox.pop_front();
    }
    if (faults_.disconnectAfter > 0 && requests >= faults_.disconnectAfter) {
      requests = 0;
      note("fault: unplugged " + slavePath_);
      closePty();
      outbox.clear();
      input.clear();
      std::this_thread::sleep_for(std::chrono::milliseconds(300));
      firmware_ = LedFirmware(options_);  // a power cycle: state lost, the clock restarts
      start = Clock::now();
      if (heated) firmware_.setAmbient(95.0);  // the fault outlives the replug
      openPty();
      note("replugged as " + slavePath_);
    }
  }
}

}  // namespace skin::led
