// Tests for core/bench/bench.h: the timing helpers every case uses, and that results record how
// many runs their time is the median of (docs/accuracy.md, "How a time is taken").
#include <QObject>
#include <QTest>

#include <set>
#include <string>
#include <vector>

#include "core/bench/bench.h"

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
};

QTEST_APPLESS_MAIN(TestBench)
#include "test_bench.moc"
