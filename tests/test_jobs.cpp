// The one parallel-loop mechanism: deterministic, cancellable, propagates errors, reports progress.
#include <QtTest>
#include <atomic>
#include <numeric>
#include <vector>

#include "core/jobs/job.h"

class JobsTest : public QObject {
  Q_OBJECT
 private slots:
  void coversEveryIndexOnce() {
    for (std::size_t n : {std::size_t{0}, std::size_t{1}, std::size_t{7}, std::size_t{10007}}) {
      std::vector<int> hits(n, 0);
      skin::parallelFor(n, [&](std::size_t b, std::size_t e) {
        for (std::size_t i = b; i < e; ++i) ++hits[i];
      });
      for (std::size_t i = 0; i < n; ++i) QCOMPARE(hits[i], 1);
    }
  }

  void deterministicAcrossThreadCounts() {
    auto run = [](int threads) {
      std::vector<double> out(5000);
      skin::JobContext ctx;
      ctx.threads = threads;
      skin::parallelFor(
          out.size(),
          [&](std::size_t b, std::size_t e) {
            for (std::size_t i = b; i < e; ++i) out[i] = std::sin(double(i)) * 1e3;
          },
          ctx, 37);
      return out;
    };
    QVERIFY(run(1) == run(2));
    QVERIFY(run(1) == run(8));
  }

  void rethrowsTheFirstError() {
    bool caught = false;
    try {
      skin::parallelFor(
          1000,
          [](std::size_t b, std::size_t) {
            if (b >= 500) throw skin::Error("chunk failed");
          },
          {}, 10);
    } catch (const skin::Error& e) {
      caught = QString(e.what()) == "chunk failed";
    }
    QVERIFY(caught);
  }

  void cancelStopsEarly() {
    skin::CancelToken token;
    skin::JobContext ctx;
    ctx.cancel = &token;
    ctx.threads = 2;
    std::atomic<std::size_t> processed{0};
    bool cancelled = false;
    try {
      skin::parallelFor(
          100000,
          [&](std::size_t b, std::size_t e) {
            processed += e - b;
            if (processed > 1000) token.cancel();
          },
          ctx, 100);
    } catch (const skin::Cancelled&) {
      cancelled = true;
    }
    QVERIFY(cancelled);
    QVERIFY2(processed < 100000, "cancellation did not stop the loop");
  }

  void progressIsMonotoneAndEndsAtOne() {
    std::vector<double> seen;
    skin::JobContext ctx;
    ctx.stage = "test";
    ctx.progress = [&](double f, const std::string& stage) {
      QCOMPARE(QString::fromStdString(stage), QString("test"));
      seen.push_back(f);
    };
    skin::parallelFor(
        1000, [](std::size_t, std::size_t) {}, ctx, 10);
    QVERIFY(!seen.empty());
    for (std::size_t i = 1; i < seen.size(); ++i) QVERIFY(seen[i] >= seen[i - 1]);
    QCOMPARE(seen.back(), 1.0);
  }
};

QTEST_APPLESS_MAIN(JobsTest)
#include "test_jobs.moc"
