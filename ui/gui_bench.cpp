#include "ui/gui_bench.h"

#include <QApplication>
#include <QElapsedTimer>
#include <QTemporaryDir>
#include <QTimer>
#include <algorithm>
#include <memory>

#include "core/fit/accuracy.h"
#include "core/sim/capture.h"
#include "ui/fit_workspace.h"
#include "ui/main_window.h"

namespace skin::ui {

namespace {

// The bench runs from the command line: a QApplication for the case's duration (on the offscreen
// platform when there is no display) unless one exists.
std::unique_ptr<QApplication> ensureApplication() {
  if (QCoreApplication::instance()) return nullptr;
  if (qEnvironmentVariableIsEmpty("DISPLAY") && qEnvironmentVariableIsEmpty("WAYLAND_DISPLAY"))
    qputenv("QT_QPA_PLATFORM", "offscreen");
  static int argc = 1;
  static char name[] = "skinstudio-bench";
  static char* argv[] = {name, nullptr};
  return std::make_unique<QApplication>(argc, argv);
}

// The worst and 99th-percentile delay of a 5 ms timer on the UI thread while a fit of a w × w
// capture pair runs through the main window, and the fit's time.
std::vector<bench::Result> eventLoop(const bench::Options& opt) {
  const auto app = ensureApplication();
  std::vector<bench::Result> out;
  for (int w : opt.quick ? std::vector<int>{256} : std::vector<int>{512, 1024, 2048}) {
    QTemporaryDir dir;
    const SkinModel model;
    const RigProfile rig;
    const MapBundle truth = syntheticFitSubject(w);
    const CapturePair pair = renderCapturePair(model, rig, truth, 0.7);
    writeImage(dir.filePath("broadband.exr").toStdString(), pair.broadband);
    writeImage(dir.filePath("blue-mix.exr").toStdString(), pair.blueMix);
    MainWindow window;
    window.show();
    window.session().setFolder(dir.path());
    window.session().setPhotographs({dir.filePath("broadband.exr"),
                                     dir.filePath("blue-mix.exr"),
                                     {},
                                     InputEncoding::Linear,
                                     0.7});
    auto fitOnce = [&] {
      window.fit()->setPreset("Standard");
      const int id = window.fit()->startFit();
      std::vector<double> delays;
      QElapsedTimer clock;
      clock.start();
      qint64 last = clock.nsecsElapsed();
      QTimer timer;
      QObject::connect(&timer, &QTimer::timeout, [&] {
        const qint64 now = clock.nsecsElapsed();
        delays.push_back(std::max(0.0, (now - last) / 1e6 - 5.0));
        last = now;
      });
      timer.start(5);
      window.jobs().waitForIdle(3600 * 1000);
      timer.stop();
      return std::pair{window.jobs().info(id), delays};
    };
    if (opt.log) opt.log("gui.event-loop: " + std::to_string(w) + "² (a first fit loads the LUT)");
    fitOnce();
    const auto [info, delays] = fitOnce();
    std::vector<double> sorted = delays;
    std::sort(sorted.begin(), sorted.end());
    const double worst = sorted.empty() ? 0 : sorted.back();
    const double p99 = sorted.empty() ? 0 : sorted[sorted.size() * 99 / 100];
    out.push_back({"gui.event-loop",
                   {{"image", {w, w}}, {"preset", "Standard"}, {"timer_ms", 5}},
                   {{"worst_delay_ms", worst},
                    {"p99_delay_ms", p99},
                    {"ticks", delays.size()},
                    {"fit_ok", info.state == JobQueue::State::Done}},
                   info.seconds,
                   {{"target_worst_delay_ms", 100}}});
  }
  return out;
}

}  // namespace

std::vector<bench::Case> benchCases() {
  return {{"gui.event-loop",
           "worst UI-thread delay while a joint fit runs in the main window's job queue",
           eventLoop}};
}

}  // namespace skin::ui
