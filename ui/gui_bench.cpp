#include "ui/gui_bench.h"

#include <QApplication>
#include <QDir>
#include <QElapsedTimer>
#include <QTemporaryDir>
#include <QThread>
#include <QTimer>
#include <algorithm>
#include <cmath>
#include <memory>

#include "core/fit/accuracy.h"
#include "core/sim/capture.h"
#include "core/util/error.h"
#include "ui/fit_workspace.h"
#include "ui/main_window.h"
#include "ui/render_workspace.h"

namespace skin::ui {

std::unique_ptr<QApplication> ensureBenchApplication() {
  if (QCoreApplication::instance()) return nullptr;
  if (qEnvironmentVariableIsEmpty("DISPLAY") && qEnvironmentVariableIsEmpty("WAYLAND_DISPLAY"))
    qputenv("QT_QPA_PLATFORM", "offscreen");
  static int argc = 1;
  static char name[] = "skinstudio-bench";
  static char* argv[] = {name, nullptr};
  return std::make_unique<QApplication>(argc, argv);
}

namespace {

// A case run on its own (the tests) makes its application for its duration; one that finds a
// plain QCoreApplication cannot make widgets and says so.
std::unique_ptr<QApplication> ensureApplication() {
  auto app = ensureBenchApplication();
  if (!app && !qobject_cast<QApplication*>(QCoreApplication::instance()))
    fail(
        "the GUI bench cases need a QApplication, and this process made a QCoreApplication "
        "first");
  return app;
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

// An environment variable set for a scope: the relight case's own cache and data folders, so
// that its first light builds the profiles (an empty disk cache) and the demo leaves no folder.
class ScopedEnv {
 public:
  ScopedEnv(const char* name, const QString& value)
      : name_(name), had_(qEnvironmentVariableIsSet(name)), old_(qgetenv(name)) {
    qputenv(name, value.toUtf8());
  }
  ~ScopedEnv() { had_ ? qputenv(name_, old_) : qunsetenv(name_); }
  ScopedEnv(const ScopedEnv&) = delete;
  ScopedEnv& operator=(const ScopedEnv&) = delete;

 private:
  const char* name_;
  bool had_;
  QByteArray old_;
};

// Presses Render (or Six LEDs) through `press` and returns the wall time from the press to the
// finished image on screen.
double pressAndWait(MainWindow& w, const std::function<int()>& press) {
  if (!w.jobs().waitForIdle(3600 * 1000)) fail("ui.relight: the job queue never became idle");
  QElapsedTimer clock;
  clock.start();
  const int id = press();
  if (id == 0) fail("ui.relight: the workspace queued no render (kept already?)");
  w.jobs().waitForIdle(3600 * 1000);
  const JobQueue::Info info = w.jobs().info(id);
  if (info.state != JobQueue::State::Done)
    fail("ui.relight: the render ended ", jobStateName(info.state).toStdString(), " ",
         info.error.toStdString());
  return static_cast<double>(clock.nsecsElapsed()) / 1e9;
}

// What a render recomputed: its scattering work, where its profile tables came from, its time.
nlohmann::json workOf(const nlohmann::json& info) {
  if (!info.is_object()) return nullptr;  // no render
  const nlohmann::json c = info.value("counters", nlohmann::json::object());
  nlohmann::json sources = nlohmann::json::array();
  for (const auto& p : info.value("profiles", nlohmann::json::array()))
    sources.push_back(p.value("source", p.value("build_seconds", 0.0) > 0 ? "built" : "cached"));
  return {{"render_seconds", info.value("seconds", 0.0)},
          {"blurs", c.value("blurs", 0)},
          {"profile_nodes", c.value("profile_nodes", 0)},
          {"diffuse_recomputed", c.value("blurs", 0) + c.value("gather_taps", 0) > 0},
          {"profile_sources", sources},
          {"stage_seconds", info.value("stage_seconds", nlohmann::json::object())}};
}

double maxAbsDifference(const Image& a, const Image& b) {
  if (a.pixels.size() != b.pixels.size()) return INFINITY;
  double d = 0;
  for (std::size_t i = 0; i < a.pixels.size(); ++i)
    d = std::max(d, static_cast<double>(std::abs(a.pixels[i] - b.pixels[i])));
  return d;
}

// A main window with the demo subject's maps (what --demo simulates: its truth.exr) in the
// Render workspace at its default settings.
RenderWorkspace& openDemoMaps(MainWindow& w, const QString& truth = {}) {
  w.show();
  QString path = truth;
  if (path.isEmpty()) {
    w.openDemo();
    if (!w.jobs().waitForIdle(3600 * 1000)) fail("ui.relight: the demo never finished");
    path = QDir(w.session().folder()).filePath("truth.exr");
  }
  if (const QString e = w.openPath(path); !e.isEmpty()) fail("ui.relight: ", e.toStdString());
  w.jobs().waitForIdle(3600 * 1000);
  w.showWorkspace("render");
  return *w.render();
}

// The relight case: one window with the demo maps in the Render workspace, its default settings
// (standard profiles, Gaussian sss, specular, the uniform sphere).
class Relight {
 public:
  // runs: per figure (timedRuns: 3, or 1 with --quick; at most 3, the lights new to the process).
  explicit Relight(int runs)
      : runs_(std::clamp(runs, 1, 3)),
        r_(openDemoMaps(window_)),
        truth_(window_.session().mapsPath()) {
    const auto maps = window_.session().maps();
    params_ = {{"image", {maps->width, maps->height}},
               {"quality", "standard"},
               {"scattering", "gaussians"},
               {"effects", {"sss", "specular"}},
               {"cache", "disk empty at the start; this process's tables kept"},
               {"machine_cores", QThread::idealThreadCount()}};
  }

  // The first light builds the spectral profiles; three lights new to the process weight them.
  bench::Result newLight() {
    r_.setIlluminant("d65-metamer");
    // Once per process, so one run (labelled so): the later lights' median is the figure.
    const double firstSeconds = pressAndWait(window_, [&] { return r_.render(); });
    const nlohmann::json firstWork = workOf(r_.renderInfo());
    std::vector<std::function<int()>> presses;
    for (const char* light : first(std::vector<const char*>{"W27", "W40", "W57"}))
      presses.push_back([this, light] {
        r_.setIlluminant(light);
        return r_.render();
      });
    nlohmann::json runs = nlohmann::json::array();
    const double seconds = repeat(presses, runs, [this] { return current(); });
    double fitError = 0;
    for (const auto& p : r_.renderInfo().value("profiles", nlohmann::json::array()))
      fitError = std::max(fitError, p.value("gaussian_fit_error_max", 0.0));
    return {"ui.relight",
            params("new light"),
            {{"gaussian_fit_error_max", fitError}},
            seconds,
            {{"runs", runs},
             {"first_light_seconds_one_run", firstSeconds},
             {"first_light_one_run", firstWork},
             {"target_seconds", 1.0}}};
  }

  // Three roughness values over the last light's diffuse; the last against a full render in a
  // window that keeps nothing (one run: the accuracy reference, its time only beside).
  bench::Result roughness() {
    std::vector<std::function<int()>> presses;
    const std::vector<double> values = first(std::vector<double>{0.45, 0.55, 0.65});
    for (double roughness : values)
      presses.push_back([this, roughness] {
        r_.setRoughness(roughness);
        return r_.render();
      });
    nlohmann::json runs = nlohmann::json::array();
    const double seconds = repeat(presses, runs, [this] { return current(); });
    MainWindow fresh;
    RenderWorkspace& f = openDemoMaps(fresh, truth_);
    f.setIlluminant(r_.illuminant());
    f.setRoughness(values.back());
    const double full = pressAndWait(fresh, [&] { return f.render(); });
    return {"ui.relight",
            params("roughness change"),
            {{"max_abs_difference_vs_full_render",
              maxAbsDifference(*r_.linearRender(), *f.linearRender())}},
            seconds,
            {{"runs", runs},
             {"full_render_seconds_one_run", full},
             {"full_render_one_run", workOf(f.renderInfo())}}};
  }

  // The row from nothing kept in the workspace (the maps reopened before each run).
  bench::Result ledRow() {
    const auto maps = window_.session().maps();
    std::vector<std::function<int()>> presses(static_cast<std::size_t>(runs_),
                                              [this] { return r_.renderLedRow(); });
    nlohmann::json runs = nlohmann::json::array();
    const double seconds = repeat(
        presses, runs, [this] { return rowWork(); },
        [&] {
          window_.session().setMaps(maps, truth_);  // forgets the workspace's renders only
          window_.jobs().waitForIdle(3600 * 1000);
        });
    return {
        "ui.relight", params("six LEDs"), {}, seconds, {{"runs", runs}, {"target_seconds", 5.0}}};
  }

  // The row again after each of three roughness changes: six specular recompositions.
  bench::Result ledRowRoughness() {
    std::vector<std::function<int()>> presses;
    for (double roughness : first(std::vector<double>{0.3, 0.4, 0.5}))
      presses.push_back([this, roughness] {
        r_.setRoughness(roughness);
        return r_.renderLedRow();
      });
    nlohmann::json runs = nlohmann::json::array();
    const double seconds = repeat(presses, runs, [this] { return rowWork(); });
    return {"ui.relight", params("six LEDs, roughness change"), {}, seconds, {{"runs", runs}}};
  }

 private:
  template <class T>
  std::vector<T> first(std::vector<T> v) const {
    v.resize(static_cast<std::size_t>(runs_));
    return v;
  }
  nlohmann::json params(const char* what) const {
    nlohmann::json p = params_;
    p["what"] = what;
    return p;
  }
  // Each run's press-to-image time and what it recomputed; their median (medianSeconds would
  // also time what happens between runs: reading the counters, reopening the maps).
  double repeat(const std::vector<std::function<int()>>& presses, nlohmann::json& runs,
                const std::function<nlohmann::json()>& work,
                const std::function<void()>& before = {}) {
    std::vector<double> times;
    for (const auto& press : presses) {
      if (before) before();
      times.push_back(pressAndWait(window_, press));
      runs.push_back({{"seconds", times.back()}, {"renders", work()}});
    }
    return bench::median(times);
  }
  nlohmann::json current() const { return workOf(r_.renderInfo()); }
  // The row's six renders summed up: how many re-ran their diffuse, where the tables came from.
  nlohmann::json rowWork() const {
    int diffuse = 0;
    double seconds = 0;
    nlohmann::json sources = nlohmann::json::array(), stages = nlohmann::json::object();
    for (const char* led : kLedNames) {
      const nlohmann::json w = workOf(r_.renderInfo(led));
      if (w.is_null()) continue;
      diffuse += w["diffuse_recomputed"].get<bool>() ? 1 : 0;
      seconds += w["render_seconds"].get<double>();
      for (const auto& s : w["profile_sources"]) sources.push_back(s);
      for (const auto& [stage, t] : w["stage_seconds"].items())
        stages[stage] = stages.value(stage, 0.0) + t.get<double>();
    }
    return {{"diffuse_recomputed", diffuse},
            {"render_seconds", seconds},
            {"profile_sources", sources},
            {"stage_seconds", stages}};
  }

  int runs_;
  MainWindow window_;
  RenderWorkspace& r_;
  QString truth_;
  nlohmann::json params_;
};

// The Render workspace on the demo subject: a new light, the six-LED row and a specular change,
// each timed from the press to the image; the recomposed image against a full render.
std::vector<bench::Result> relight(const bench::Options& opt) {
  const auto app = ensureApplication();
  QTemporaryDir home;
  const ScopedEnv cache("XDG_CACHE_HOME", home.filePath("cache"));
  const ScopedEnv data("XDG_DATA_HOME", home.filePath("data"));
  auto log = [&](const std::string& s) {
    if (opt.log) opt.log("ui.relight: " + s);
  };
  log("simulating the demo subject");
  Relight bench(bench::timedRuns(opt));
  log("the first light (builds the spectral profiles), then three new lights");
  std::vector<bench::Result> out = {bench.newLight()};
  log("three roughness changes (the specular layer recomposed over the last light's diffuse)");
  out.push_back(bench.roughness());
  log("the six-LED row, three times (the maps reopened in between)");
  out.push_back(bench.ledRow());
  log("the six-LED row after each of three roughness changes");
  out.push_back(bench.ledRowRoughness());
  return out;
}

}  // namespace

std::vector<bench::Case> benchCases() {
  return {
      {"gui.event-loop",
       "worst UI-thread delay while a joint fit runs in the main window's job queue", eventLoop},
      {"ui.relight",
       "the Render workspace on the demo subject: a new light, the six-LED row and a "
       "roughness change (specular recomposed), from the press to the image",
       relight}};
}

}  // namespace skin::ui
