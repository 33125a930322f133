// The shared pieces of the hard-case table: the scratch folder and the outcome helpers.
#include <unistd.h>

#include <QProcess>
#include <QStringList>

#include <cmath>
#include <cstdio>
#include <cstdlib>

#include "core/util/error.h"
#include "tests/hard_cases/hard_cases.h"

namespace skin::hard {

const std::filesystem::path& scratchDir() {
  static const std::filesystem::path dir = [] {
    std::string templ = (std::filesystem::temp_directory_path() / "skin-hard-XXXXXX").string();
    if (!::mkdtemp(templ.data())) fail("cannot create a scratch folder from ", templ);
    return std::filesystem::path(templ);
  }();
  return dir;
}

namespace {

std::string scrubbed(std::string text) {
  const std::string dir = scratchDir().string();
  for (std::size_t at; (at = text.find(dir)) != std::string::npos;)
    text.replace(at, dir.size(), "DIR");
  return text;
}

}  // namespace

std::string formatNumber(double value, int digits) {
  char buffer[64];
  std::snprintf(buffer, sizeof buffer, "%.*g", digits, value);
  return buffer;
}

Outcome errorContaining(const std::function<void()>& action,
                        std::initializer_list<std::string_view> needles) {
  try {
    action();
  } catch (const Error& e) {
    const std::string message = scrubbed(e.what());
    bool all = true;
    for (std::string_view n : needles) all = all && message.find(n) != std::string::npos;
    return {all, "error: " + message};
  } catch (const std::exception& e) {
    return {false, "unexpected exception: " + scrubbed(e.what())};
  }
  return {false, "no error"};
}

Outcome runCli(const QStringList& args, int code, std::string_view needle) {
  QProcess p;
  p.start(QStringLiteral(SKINSTUDIO_BIN), args);
  if (!p.waitForFinished(120000)) {
    p.kill();
    p.waitForFinished();
    return {false, "timed out"};
  }
  std::string err = p.readAllStandardError().toStdString();
  err = scrubbed(err.substr(0, err.find('\n')));
  const int exit = p.exitStatus() == QProcess::NormalExit ? p.exitCode() : -1;
  return {exit == code && err.find(needle) != std::string::npos,
          "exit " + std::to_string(exit) + ": " + err};
}

Outcome within(double value, double lo, double hi, int digits) {
  return {std::isfinite(value) && value >= lo && value <= hi, formatNumber(value, digits)};
}

Outcome succeeds(const std::function<std::string()>& action) {
  try {
    return {true, scrubbed(action())};
  } catch (const std::exception& e) {
    return {false, "error: " + scrubbed(e.what())};
  }
}

}  // namespace skin::hard
