// Tests for core/bench/bench.h: the timing helpers every case uses, and that results record how
// many runs their time is the median of (docs/accuracy.md, "How a time is taken").
#include <QObject>
#include <QTest>

#include <set>
#include <string>
#include <tuple>
#include <vector>

#include "core/bench/bench.h"
#include "core/bench/frontier_plot.h"
#include "core/util/error.h"

namespace {

using skin::bench::Options;

// The cases of microseconds to a few seconds with --quick: the whole quick bench is CI's job.
const std::set<std::string> kCheapCases = {"color.spectrum-to-lab", "util.cbrt", "model.spectrum",
                                           "model.poles", "model.profile-quadrature"};

}  // namespace

class TestBench : public QObject {
  Q_OBJECT

 private slots:
  void timedRunsFollowQuick() {
    Options quick;
    quick.quick = true;
    QCOMPARE(skin::bench::timedRuns(quick), 1);
    QCOMPARE(skin::bench::timedRuns(quick, 7), 1);
    const Options full;
    QCOMPARE(skin::bench::timedRuns(full), 3);
    QCOMPARE(skin::bench::timedRuns(full, 1), 3);  // never fewer than three
    QCOMPARE(skin::bench::timedRuns(full, 5), 5);
  }

  void medianSecondsTimesEveryRun() {
    int calls = 0;
    std::vector<double> times;
    skin::bench::medianSeconds(
        3, [&] { ++calls; }, true, &times);
    QCOMPARE(calls, 4);  // one untimed warm-up
    QCOMPARE(times.size(), std::size_t(3));
    calls = 0;
    skin::bench::medianSeconds(
        3, [&] { ++calls; }, false, &times);
    QCOMPARE(calls, 3);
    calls = 0;
    skin::bench::medianSeconds(
        0, [&] { ++calls; }, false, &times);
    QCOMPARE(calls, 1);  // at least one run
    Options quick;
    quick.quick = true;
    calls = 0;
    skin::bench::medianSeconds(
        quick, [&] { ++calls; }, false, &times);
    QCOMPARE(calls, 1);
    QCOMPARE(skin::bench::median({3.0, 1.0, 2.0}), 2.0);
    QCOMPARE(skin::bench::median({5.0}), 5.0);
    QCOMPARE(skin::bench::median({}), 0.0);
  }

  // Every result of the cheap cases says how many timed runs its seconds is the median of.
  void resultsRecordTheirRuns() {
    Options quick;
    quick.quick = true;
    int ran = 0;
    for (const auto& c : skin::bench::allCases()) {
      QVERIFY2(!c.description.empty(), c.name.c_str());
      if (!kCheapCases.count(c.name)) continue;
      ++ran;
      const auto results = c.run(quick);
      QVERIFY2(!results.empty(), c.name.c_str());
      for (const auto& r : results) {
        const std::string what = r.name + " " + r.params.dump();
        QVERIFY2(r.extra.is_object() && r.extra.contains("runs"), what.c_str());
        QVERIFY2(r.extra["runs"].is_number_integer(), what.c_str());
        const int runs = r.extra["runs"].get<int>();
        // --quick: one run, or three for the cases of microseconds.
        QVERIFY2(runs >= 1 && runs <= 3, what.c_str());
        QVERIFY2(r.seconds > 0, what.c_str());
      }
    }
    QCOMPARE(ran, static_cast<int>(kCheapCases.size()));
  }

  // The frontier plot draws what it is given and refuses results without a frontier.
  void frontierPlotDrawsTheResults() {
    nlohmann::json bench = {{"machine", {{"lab_ns_per_call", 39.0}, {"threads", 2}}},
                            {"cases", nlohmann::json::array()}};
    for (const auto& [setting, seconds, de, pareto] :
         std::vector<std::tuple<std::string, double, double, bool>>{
             {"lut", 2.0, 0.21, true}, {"interp 5 it", 3.0, 0.01, true}, {"slow", 9.0, 0.3, false}})
      bench["cases"].push_back({{"name", "fit.frontier"},
                                {"params", {{"setting", setting}, {"input_noise", "none"}}},
                                {"accuracy", {{"reconstruction_w27_delta_e00", {{"median", de}}}}},
                                {"seconds", seconds},
                                {"extra", {{"pareto", pareto}}}});
    const skin::Image img = skin::bench::plotFrontier(bench, 600, 300);
    QCOMPARE(img.width, 600);
    QCOMPARE(img.height, 300);
    QCOMPARE(img.channels, 3);
    std::size_t inked = 0;
    for (float v : img.pixels) inked += v < 0.5f;
    QVERIFY(inked > 100);  // axes, labels and points
    nlohmann::json none = {{"cases", nlohmann::json::array()}};
    bool refused = false;
    try {
      skin::bench::plotFrontier(none);
    } catch (const skin::Error& e) {
      refused = std::string(e.what()).find("fit.frontier") != std::string::npos;
    }
    QVERIFY(refused);
  }
};

QTEST_APPLESS_MAIN(TestBench)
#include "test_bench.moc"
