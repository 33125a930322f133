// skinstudio gui: the desktop application, and its headless use for documentation and tests.
#include <QApplication>
#include <QDir>
#include <QFileInfo>
#include <QIcon>
#include <QScreen>
#include <QTimer>
#include <cstdlib>

#include "app/cli/command.h"
#include "core/util/error.h"
#include "core/util/parse.h"
#include "ui/calibration_workspace.h"
#include "ui/capture_workspace.h"
#include "ui/compare_workspace.h"
#include "ui/fit_workspace.h"
#include "ui/main_window.h"
#include "ui/render_workspace.h"

namespace skin::cli {

namespace {

bool haveDisplay() {
  return std::getenv("DISPLAY") || std::getenv("WAYLAND_DISPLAY") || std::getenv("QT_QPA_PLATFORM");
}

// Waits (processing events) until every queued job is done; a failed job is an error.
void settle(ui::MainWindow& w, int timeoutMs) {
  if (!w.jobs().waitForIdle(timeoutMs))
    fail("background work did not finish within ", timeoutMs / 1000, " s");
  for (const auto& j : w.jobs().jobs())
    if (j.state == ui::JobQueue::State::Failed)
      fail(j.title.toStdString(), ": ", j.error.toStdString());
}

// One side of --size WxH: a whole number of pixels (a usage error naming the option otherwise).
double sizePart(const std::string& text, const std::string& size) {
  double v = 0;
  try {
    v = parseNumber(text, "--size '" + size + "'");
  } catch (const Error& e) {
    throw UsageError(e.what());
  }
  return requireWholeNumber(v, 1, 65536, "--size '" + size + "'");
}

// --timeout S: seconds, as milliseconds in an int.
double timeoutOf(const Args& a) {
  const double s = a.number("timeout");
  if (!(s > 0 && s <= 2e6)) throw UsageError("--timeout: expected seconds in (0, 2000000]");
  return s;
}

nlohmann::json runGui(const Args& a) {
  // The command line first: a wrong one is a usage error, with or without a display.
  const int timeout = static_cast<int>(timeoutOf(a) * 1000);
  std::optional<std::pair<int, int>> size;
  if (auto text = a.get("size")) {
    const auto x = text->find('x');
    if (x == std::string::npos) throw UsageError("--size '" + *text + "': expected WxH");
    size.emplace(static_cast<int>(sizePart(text->substr(0, x), *text)),
                 static_cast<int>(sizePart(text->substr(x + 1), *text)));
  }
  if (!haveDisplay())
    fail(
        "no display: set DISPLAY (or QT_QPA_PLATFORM=offscreen for --screenshot); the command "
        "line tools are listed by 'skinstudio --help'");
  static int argc = 1;
  static char name[] = "skinstudio";
  static char* argv[] = {name, nullptr};
  QApplication app(argc, argv);
  QApplication::setOrganizationName("skinstudio");
  QApplication::setApplicationName("skinstudio");
  // The installed desktop entry's name (packaging/): Wayland compositors and docks match the
  // window to the entry, and its icon, by this id.
  QApplication::setDesktopFileName("org.skinstudio.skinstudio");
  QApplication::setWindowIcon(QIcon::fromTheme("org.skinstudio.skinstudio"));
  ui::MainWindow w;
  if (size) w.resize(size->first, size->second);
  w.show();
  if (a.has("demo")) {
    w.openDemo();
    settle(w, timeout);
  }
  // A file or folder given as the argument (how the desktop entry opens files) or with --open.
  std::optional<std::string> open = a.get("open");
  if (!a.positional().empty()) {
    if (open) throw UsageError("give the path to open once: as the argument or with --open");
    open = a.positional()[0];
  }
  if (open) {
    const QString error = w.openPath(QString::fromStdString(*open));
    if (!error.isEmpty()) fail(error.toStdString());
  }
  if (auto dir = a.get("sessions")) w.capture()->setSessionsFolder(QString::fromStdString(*dir));
  const bool captureView = a.get("view") && *a.get("view") == "capture";
  if (a.has("capture") || captureView) {
    w.capture()->connectRig();
    settle(w, timeout);
    if (!w.capture()->connected()) fail("--capture: no rig");
  }
  if (a.has("capture")) {
    if (auto subject = a.get("subject")) w.capture()->setSubject(QString::fromStdString(*subject));
    w.capture()->setLiveLight("d65m-blue");
    w.capture()->grabFrames();  // the tiles show the last light's preview
    w.capture()->captureSession();
    settle(w, timeout);
    if (w.capture()->lastState() != "complete")
      fail("--capture: ", w.capture()->statusText().toStdString());
    if (auto preset = a.get("fit-views")) {
      w.fit()->setPreset(QString::fromStdString(*preset));
      w.fit()->setMeasureOnFirstUse(false);
      if (!w.capture()->fitAllViews())
        fail("--fit-views: ", w.capture()->statusText().toStdString());
      settle(w, timeout);
    }
  } else if (captureView) {
    w.capture()->grabFrames();
  }
  if (auto preset = a.get("fit")) {
    w.fit()->setPreset(QString::fromStdString(*preset));
    if (!w.fit()->startFit()) fail("--fit: nothing to fit (open a capture or use --demo)");
    settle(w, timeout);
  }
  if (a.has("calibrate")) {
    w.jobs().waitForIdle(timeout);  // the chart's detection
    w.calibration()->fitMetamer();
    w.calibration()->recoverIlluminant();
    settle(w, timeout);
  }
  if (auto view = a.get("view")) {
    if (!w.showWorkspace(QString::fromStdString(*view)))
      throw UsageError("--view '" + *view +
                       "': expected fit, inspect, compare, antera, calibration or capture");
    if (*view == "compare") w.compare()->setIlluminant(QString::fromStdString(a.value("light")));
    if (*view == "render") {
      w.render()->setIlluminant(QString::fromStdString(a.value("light")));
      if (auto q = a.get("quality")) w.render()->setQuality(QString::fromStdString(*q));
    }
  }
  if (a.has("render") || a.has("led-row")) {
    w.jobs().waitForIdle(timeout);  // the maps and photograph being opened
    if (a.has("led-row")) w.render()->renderLedRow();
    if (a.has("render")) w.render()->render();
    settle(w, timeout);
  }
  if (auto shot = a.get("screenshot")) {
    settle(w, timeout);
    QApplication::processEvents();
    const QString path = QString::fromStdString(*shot);
    const QString temporary = path + ".part.png";
    if (!w.grab().save(temporary, "PNG")) fail(*shot, ": cannot write the screenshot");
    QFile::remove(path);
    if (!QFile::rename(temporary, path)) fail(*shot, ": cannot move the screenshot into place");
    return {{"screenshot", *shot},
            {"view", w.currentWorkspace().toStdString()},
            {"maps", w.session().mapsPath().toStdString()},
            {"session", w.capture()->lastSession().toStdString()}};
  }
  return {{"exit_code", QApplication::exec()}};
}

}  // namespace

std::vector<Command> guiCommands() {
  return {{{"gui"},
           "start the desktop application (also: skinstudio with no command)",
           "[PATH]",
           "Opens the main window. For documentation and tests it can also build a view and save "
           "it: --demo simulates a capture pair and opens it, --fit PRESET fits the opened "
           "capture, --calibrate runs the calibrations on its chart shot, --capture captures a "
           "session on the rig and --fit-views fits its views, --render and --led-row render the "
           "opened maps, --view picks the "
           "workspace and --screenshot FILE.png waits for the "
           "background work, saves the window and exits.",
           {{"open", "PATH", "a session folder, a map bundle or a shot", ""},
            {"view", "NAME", "fit, inspect, compare, antera, calibration, capture or render", ""},
            {"sessions", "DIR", "the Capture workspace's sessions folder", ""},
            {"capture", "",
             "connect the rig (the built-in emulated one without cameras) and "
             "capture a session",
             ""},
            {"subject", "ID", "--capture: the subject's id", ""},
            {"fit-views", "PRESET",
             "--capture: then fit every camera's pair (Draft, Standard, Best)", ""},
            {"demo", "", "simulate a demo capture and open it", ""},
            {"fit", "PRESET", "fit the opened capture: Draft, Standard or Best", ""},
            {"calibrate", "", "fit the D65 metamer and recover the chart photo's light", ""},
            {"light", "NAME", "the Compare and Render workspaces' light", "d65-metamer"},
            {"render", "", "render the opened maps in the Render workspace", ""},
            {"led-row", "", "render them under the six LEDs (paper Fig. 1)", ""},
            {"quality", "draft|standard|fine", "the Render workspace's profile quality", ""},
            {"screenshot", "FILE", "save the window as PNG when the work is done, then exit", ""},
            {"size", "WxH", "window size", ""},
            {"timeout", "S", "longest wait for background work", "600"}},
           0,
           1,
           runGui,
           [](const nlohmann::json& r) {
             return r.contains("screenshot") ? r["screenshot"].get<std::string>() + "\n"
                                             : std::string();
           }}};
}

}  // namespace skin::cli
