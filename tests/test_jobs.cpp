// The one parallel-loop mechanism: deterministic, cancellable, propagates errors, reports progress;
// and the large buffers the parallel passes fill (core/util/memory.h).
#include <QFile>
#include <QtTest>
#include <algorithm>
#include <atomic>
#include <cstdint>
#include <numeric>
#include <vector>

#include "core/jobs/job.h"
#include "core/util/memory.h"

namespace {

// The VmFlags of the mapping holding `address`, from /proc/self/smaps ("" if not found).
QByteArray mappingFlags(const void* address) {
  QFile smaps("/proc/self/smaps");
  if (!smaps.open(QIODevice::ReadOnly)) return {};
  const auto at = reinterpret_cast<quintptr>(address);
  bool inside = false;
  for (const QByteArray& line : smaps.readAll().split('\n')) {
    const qsizetype dash = line.indexOf('-'), space = line.indexOf(' ');
    if (dash > 0 && space > dash && !line.startsWith("VmFlags")) {
      bool ok1 = false, ok2 = false;
      const quintptr lo = line.left(dash).toULongLong(&ok1, 16);
      const quintptr hi = line.mid(dash + 1, space - dash - 1).toULongLong(&ok2, 16);
      if (ok1 && ok2) inside = lo <= at && at < hi;
    } else if (inside && line.startsWith("VmFlags:")) {
      return line.mid(8).trimmed();
    }
  }
  return {};
}

}  // namespace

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

  void subRangesMapIntoTheirSpanOfTheBar() {
    std::vector<std::pair<double, std::string>> seen;
    skin::JobContext ctx;
    ctx.stage = "whole";
    ctx.progress = [&](double f, const std::string& stage) { seen.emplace_back(f, stage); };
    const skin::JobContext decode = ctx.sub(0.2, 0.6, "decode");
    decode.report(0.0);
    decode.report(0.5);
    decode.report(1.0);
    const skin::JobContext nested = decode.sub(0.5, 1.0);  // keeps the stage name
    nested.report(0.5);
    QCOMPARE(seen.size(), std::size_t(4));
    QCOMPARE(seen[0].first, 0.2);
    QCOMPARE(seen[1].first, 0.4);
    QCOMPARE(seen[2].first, 0.6);
    QCOMPARE(seen[3].first, 0.5);
    QCOMPARE(QString::fromStdString(seen[3].second), QString("decode"));
    QVERIFY_THROWS_EXCEPTION(skin::Error, ctx.sub(0.6, 0.2));
    QVERIFY_THROWS_EXCEPTION(skin::Error, ctx.sub(-0.1, 0.5));
    skin::JobContext silent;  // no sink: the stage still has none, and reports do nothing
    silent.sub(0, 1, "x").report(0.5);
  }

  void largeBuffersKeepTheirContents() {
    // Below the threshold the helpers are plain resize/assign/reserve.
    std::vector<int> small = {1, 2, 3};
    skin::resizeLarge(small, 5);
    QCOMPARE(small, (std::vector<int>{1, 2, 3, 0, 0}));
    skin::assignLarge(small, 2, 7);
    QCOMPARE(small, (std::vector<int>{7, 7}));
    // Above it, a new buffer: the old contents move over, new elements are value-initialised.
    const std::size_t n = skin::kHugePageBufferBytes / sizeof(double) * 2;
    std::vector<double> big = {4.5, -1.0};
    skin::resizeLarge(big, n);
    QCOMPARE(big.size(), n);
    QCOMPARE(big[0], 4.5);
    QCOMPARE(big[1], -1.0);
    QVERIFY(std::all_of(big.begin() + 2, big.end(), [](double v) { return v == 0.0; }));
    std::vector<float> filled;
    skin::assignLarge(filled, n, 0.25f);
    QVERIFY(filled.size() == n && filled.front() == 0.25f && filled.back() == 0.25f);
    std::vector<std::uint32_t> reserved = {9};
    skin::reserveLarge(reserved, n);
    QVERIFY(reserved.capacity() >= n);
    QCOMPARE(reserved, (std::vector<std::uint32_t>{9}));
    QCOMPARE(skin::largeVector<std::uint8_t>(n).size(), n);
  }

  void largeBuffersAskForHugePages() {
    if (!QFile::exists("/sys/kernel/mm/transparent_hugepage/enabled"))
      QSKIP("this kernel has no transparent huge pages");
    // The advice shows as the "hg" flag of the buffer's mapping (proc(5)), whatever the system's
    // policy; a 64 MiB buffer is mmapped by malloc, so it has a mapping of its own.
    std::vector<double> big = skin::largeVector<double>((std::size_t{64} << 20) / sizeof(double));
    const QByteArray flags = mappingFlags(big.data() + big.size() / 2);
    QVERIFY2(!flags.isEmpty(), "the buffer's mapping is not in /proc/self/smaps");
    QVERIFY2(flags.split(' ').contains("hg"), flags.constData());
    // A small buffer is left alone.
    std::vector<double> heap = skin::largeVector<double>(1000);
    QVERIFY(!mappingFlags(heap.data()).split(' ').contains("hg"));
  }
};

QTEST_APPLESS_MAIN(JobsTest)
#include "test_jobs.moc"
