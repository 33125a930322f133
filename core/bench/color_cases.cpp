// Bench: spectrum → CIELAB at 1, 5 and 10 nm steps, accuracy against the 1 nm result; the cube
// root CIELAB takes and the XYZ → CIELAB conversion against std::cbrt, exactness beside time.
#include <algorithm>
#include <atomic>
#include <bit>
#include <cmath>
#include <cstdint>
#include <limits>
#include <random>

#include "core/bench/bench.h"
#include "core/color/colorimetry.h"
#include "core/color/fast_lab.h"
#include "core/jobs/job.h"
#include "core/spectral/registry.h"
#include "core/util/fast_cbrt.h"

namespace skin::bench {
namespace {

// A pool of plausible reflectances: random convex mixtures of the 24 ColorChecker spectra
// (seeded), so that every step sees the same smooth test functions.
std::vector<std::vector<double>> reflectancePool(const WavelengthGrid& fine, std::size_t count) {
  const auto chart = resampleAll(loadBuiltin("colorchecker-ohta"), fine, ResampleMethod::Linear);
  std::mt19937_64 rng(20201);
  std::gamma_distribution<double> weight(0.3, 1.0);
  std::vector<std::vector<double>> pool(count, std::vector<double>(fine.size(), 0.0));
  for (std::size_t p = 0; p < count; ++p) {
    if (p < chart.size()) {
      pool[p] = chart[p].values;
      continue;
    }
    std::vector<double> w(chart.size());
    double total = 0;
    for (auto& x : w) total += x = weight(rng);
    for (std::size_t c = 0; c < chart.size(); ++c)
      for (std::size_t i = 0; i < fine.size(); ++i) pool[p][i] += w[c] / total * chart[c].values[i];
  }
  return pool;
}

std::vector<Result> runSpectrumToLab(const Options& opt) {
  const WavelengthGrid fine{380, 780, 1};
  const std::size_t poolSize = opt.quick ? 1024 : 4096;
  const std::size_t batch = opt.quick ? 100000 : 1000000;
  const int runs = opt.quick ? 3 : 5;
  const auto pool = reflectancePool(fine, poolSize);

  // Observer, illuminant and reflectances all resampled with `method` (the 1 nm reference
  // interpolates the 5 nm CIE tables linearly).
  auto labsAt = [&](const WavelengthGrid& grid, ResampleMethod method,
                    std::vector<std::vector<double>>& resampled) {
    const Observer obs = loadObserver("2", grid, method);
    const Colorimeter colorimeter(obs, loadIlluminant("D65", grid, OutsideRange::Error, method));
    resampled.clear();
    std::vector<Vec3> labs;
    const auto fineWl = fine.wavelengths();
    for (const auto& r : pool) {
      if (grid == fine)
        resampled.push_back(r);
      else if (method == ResampleMethod::Box)
        resampled.push_back(resampleBox(fineWl, r, grid, OutsideRange::Clamp, "pool"));
      else
        resampled.push_back(resampleLinear(fineWl, r, grid, OutsideRange::Clamp, "pool"));
      labs.push_back(xyzToLab(colorimeter.xyz(resampled.back()), colorimeter.white()));
    }
    return std::pair{colorimeter, labs};
  };
  std::vector<std::vector<double>> fineSpectra;
  const auto reference = labsAt(fine, ResampleMethod::Linear, fineSpectra).second;

  std::vector<Result> results;
  struct Variant {
    double step;
    ResampleMethod method;
  };
  for (const Variant v : {Variant{1, ResampleMethod::Linear}, Variant{5, ResampleMethod::Linear},
                          Variant{5, ResampleMethod::Box}, Variant{10, ResampleMethod::Linear},
                          Variant{10, ResampleMethod::Box}}) {
    const double step = v.step;
    const std::string method(resampleMethodName(v.method));
    if (opt.log)
      opt.log("color.spectrum-to-lab: step " + std::to_string(int(step)) + " nm, " + method);
    const WavelengthGrid grid{380, 780, step};
    std::vector<std::vector<double>> spectra;
    // Named, not a structured binding: clang 14 cannot capture bindings in the lambdas below.
    const auto measured = labsAt(grid, v.method, spectra);
    const auto& colorimeter = measured.first;
    const auto& labs = measured.second;
    double maxDe = 0, sumDe = 0;
    for (std::size_t p = 0; p < labs.size(); ++p) {
      const double de = deltaE2000(labs[p], reference[p]);
      maxDe = std::max(maxDe, de);
      sumDe += de;
    }
    const nlohmann::json accuracy = {{"delta_e00_max", maxDe},
                                     {"delta_e00_mean", sumDe / static_cast<double>(labs.size())},
                                     {"reference", "1 nm, 380-780 nm"}};
    // One spectrum: time per conversion, measured over a loop so the clock resolution is moot.
    const int loop = 20000;
    std::atomic<double> sink{0};
    const double single =
        medianSeconds(
            runs,
            [&] {
              double acc = 0;
              for (int i = 0; i < loop; ++i) {
                const Vec3 lab =
                    xyzToLab(colorimeter.xyz(spectra[static_cast<std::size_t>(i) % spectra.size()]),
                             colorimeter.white());
                acc += lab[0];
              }
              sink = sink + acc;
            }) /
        loop;
    results.push_back(
        {"color.spectrum-to-lab",
         {{"step_nm", step}, {"resample", method}, {"samples", grid.size()}, {"batch", 1}},
         accuracy,
         single,
         {{"spectra_per_second", 1.0 / single}, {"threads", 1}, {"runs", runs}}});
    // A batch on all cores through the project's one parallel loop.
    std::vector<Vec3> out(batch);
    const double batchSeconds = medianSeconds(runs, [&] {
      parallelFor(batch, [&](std::size_t b, std::size_t e) {
        for (std::size_t i = b; i < e; ++i)
          out[i] = xyzToLab(colorimeter.xyz(spectra[i % spectra.size()]), colorimeter.white());
      });
    });
    results.push_back(
        {"color.spectrum-to-lab",
         {{"step_nm", step}, {"resample", method}, {"samples", grid.size()}, {"batch", batch}},
         accuracy,
         batchSeconds,
         {{"spectra_per_second", static_cast<double>(batch) / batchSeconds},
          {"threads", hardwareThreads()},
          {"runs", runs}}});
  }
  return results;
}

constexpr double kLabEpsilon = 216.0 / 24389.0;  // (6/29)³: f(t) takes the cube root above it

struct CbrtSweep {
  std::uint64_t values = 0, floatDiffers = 0, doubleDiffers = 0;
  std::int64_t maxUlps = 0;
};

// Every float bit pattern in [lo, hi] through fastCbrt and std::cbrt, on all cores.
CbrtSweep sweepFloats(std::uint32_t lo, std::uint32_t hi) {
  std::atomic<std::uint64_t> floatDiffers{0}, doubleDiffers{0};
  std::atomic<std::int64_t> maxUlps{0};
  const std::uint64_t count = std::uint64_t{hi} - lo + 1;
  parallelFor(
      count,
      [&](std::size_t b, std::size_t e) {
        std::uint64_t fd = 0, dd = 0;
        std::int64_t mu = 0;
        for (std::size_t i = b; i < e; ++i) {
          const double x = std::bit_cast<float>(static_cast<std::uint32_t>(lo + i));
          const double fast = fastCbrt(x), ref = std::cbrt(x);
          if (static_cast<float>(fast) != static_cast<float>(ref) &&
              !(std::isnan(fast) && std::isnan(ref)))
            ++fd;
          if (fast != ref && std::isfinite(ref)) {
            ++dd;
            const auto a = std::bit_cast<std::int64_t>(fast), r = std::bit_cast<std::int64_t>(ref);
            mu = std::max(mu, a > r ? a - r : r - a);
          }
        }
        floatDiffers += fd;
        doubleDiffers += dd;
        std::int64_t seen = maxUlps.load();
        while (mu > seen && !maxUlps.compare_exchange_weak(seen, mu)) {
        }
      },
      {}, 1 << 16);
  return {count, floatDiffers.load(), doubleDiffers.load(), maxUlps.load()};
}

// The cube root: exactness over every float in the range CIELAB gives it (with --quick) or over
// every positive float and +inf (full bench), and ns per call of fastCbrt and std::cbrt; then the
// whole XYZ → CIELAB conversion with each.
std::vector<Result> runCbrt(const Options& opt) {
  const float lo = std::nextafter(static_cast<float>(kLabEpsilon), 0.0f);
  const std::uint32_t loBits = opt.quick ? std::bit_cast<std::uint32_t>(lo) : 0u;
  const std::uint32_t hiBits =
      std::bit_cast<std::uint32_t>(opt.quick ? 4.0f : std::numeric_limits<float>::infinity());
  if (opt.log)
    opt.log(std::string("util.cbrt: every float in ") + (opt.quick ? "[(6/29)^3, 4]" : "[0, inf]") +
            " through fastCbrt and std::cbrt");
  const CbrtSweep sweep = sweepFloats(loBits, hiBits);
  const nlohmann::json exactness = {
      {"inputs", opt.quick ? "every float in [(6/29)^3, 4] (what CIELAB's f(t) takes the cube root "
                             "of, up to 4x the white)"
                           : "every float in [0, inf]"},
      {"values", sweep.values},
      {"float_results_differing_from_std_cbrt", sweep.floatDiffers},
      {"double_results_differing_from_std_cbrt", sweep.doubleDiffers},
      {"double_max_ulps_from_std_cbrt", sweep.maxUlps}};

  // Timing inputs: the cube-root range of a skin fit's t = X/Xn (0.01 to 1.2), in a fixed order;
  // 2^16 of them (the colours below fit in the cache), each timed run passes over them 16 times.
  constexpr std::size_t kInputs = std::size_t(1) << 16, kPasses = 16, kCalls = kInputs * kPasses;
  std::vector<double> ts(kInputs);
  std::mt19937_64 rng(29);
  std::uniform_real_distribution<double> u(0.01, 1.2);
  for (auto& t : ts) t = u(rng);
  const int runs = timedRuns(opt, 5);
  auto perCall = [&](auto&& fn) {
    double sink = 0;
    const double s = medianSeconds(runs, [&] {
      double acc = 0;
      for (std::size_t pass = 0; pass < kPasses; ++pass)
        for (const double t : ts) acc += fn(t);
      sink += acc;
    });
    volatile double keep = sink;
    (void)keep;
    return s * 1e9 / static_cast<double>(kCalls);
  };
  const double fastNs = perCall([](double t) { return fastCbrt(t); });
  const double stdNs = perCall([](double t) { return std::cbrt(t); });
  std::vector<Result> results;
  results.push_back({"util.cbrt",
                     {{"function", "fastCbrt"}, {"calls", kCalls}},
                     exactness,
                     fastNs * 1e-9,
                     {{"ns_per_call", fastNs},
                      {"std_cbrt_ns_per_call", stdNs},
                      {"speedup", stdNs / fastNs},
                      {"runs", runs}}});

  // The conversion: FastLab (fastCbrt, the white checked once) against xyzToLab (glibc's cbrt),
  // per colour and over a span, on skin-like colours under D65 (Y = 100 white), one thread.
  const Vec3 white(95.047, 100.0, 108.883);
  const FastLab fastLab(white);
  std::vector<Vec3> xyz(kInputs), out(kInputs);
  std::uniform_real_distribution<double> y(1.0, 95.0), chroma(0.7, 1.3);
  for (auto& v : xyz) {
    const double Y = y(rng);
    v = Vec3(0.95 * Y * chroma(rng), Y, 1.09 * Y * chroma(rng) * chroma(rng));
  }
  double maxDiff = 0;
  std::uint64_t floatDiffers = 0;
  for (const Vec3& v : xyz) {
    const Vec3 a = fastLab(v), b = xyzToLab(v, white);
    maxDiff = std::max(maxDiff, (a - b).cwiseAbs().maxCoeff());
    for (int c = 0; c < 3; ++c)
      floatDiffers += static_cast<float>(a[c]) != static_cast<float>(b[c]) ? 1 : 0;
  }
  auto convertNs = [&](auto&& fn) {
    double sink = 0;
    const double s = medianSeconds(runs, [&] {
      double acc = 0;
      for (std::size_t pass = 0; pass < kPasses; ++pass)
        for (const Vec3& v : xyz) acc += fn(v)[1];
      sink += acc;
    });
    volatile double keep = sink;
    (void)keep;
    return s * 1e9 / static_cast<double>(kCalls);
  };
  const double fastLabNs = convertNs([&](const Vec3& v) { return fastLab(v); });
  const double labNs = convertNs([&](const Vec3& v) { return xyzToLab(v, white); });
  // FastLab's loop with glibc's cbrt: how much of the gain is the cube root, how much the white
  // checked once and the inline call.
  const double inlineStdNs = convertNs([&](const Vec3& v) {
    auto f = [](double t) {
      return t > kLabEpsilon ? std::cbrt(t) : (24389.0 / 27.0 * t + 16.0) / 116.0;
    };
    const double fx = f(v[0] / white[0]), fy = f(v[1] / white[1]), fz = f(v[2] / white[2]);
    const Vec3 lab(116.0 * fy - 16.0, 500.0 * (fx - fy), 200.0 * (fy - fz));
    return std::isfinite(lab[0] + lab[1] + lab[2]) ? lab : xyzToLab(v, white);
  });
  const double spanNs = medianSeconds(runs,
                                      [&] {
                                        for (std::size_t pass = 0; pass < kPasses; ++pass)
                                          fastLab(xyz, out);
                                      }) *
                        1e9 / static_cast<double>(kCalls);
  volatile double keepOut = out[kInputs / 2][1];  // the span's results are used
  (void)keepOut;
  const nlohmann::json labAccuracy = {{"max_abs_lab_difference_from_xyzToLab", maxDiff},
                                      {"float_lab_components_differing", floatDiffers},
                                      {"components", 3 * kInputs}};
  for (const bool span : {false, true})
    results.push_back(
        {"util.cbrt",
         {{"function", span ? "FastLab over a span" : "FastLab per colour"}, {"calls", kCalls}},
         labAccuracy,
         (span ? spanNs : fastLabNs) * 1e-9,
         {{"ns_per_call", span ? spanNs : fastLabNs},
          {"xyzToLab_ns_per_call", labNs},
          {"inline_std_cbrt_ns_per_call", inlineStdNs},
          {"speedup", labNs / (span ? spanNs : fastLabNs)},
          {"runs", runs}}});
  return results;
}

}  // namespace

std::vector<Case> colorCases() {
  return {
      {"color.spectrum-to-lab",
       "reflectance spectrum -> CIELAB (D65, 2 deg) at 1/5/10 nm (5 and 10 nm by point sampling "
       "and by box averaging), one spectrum and a batch on all cores; accuracy = CIEDE2000 "
       "against the 1 nm result",
       runSpectrumToLab},
      {"util.cbrt",
       "the cube root CIELAB takes: fastCbrt against std::cbrt over every float in the range "
       "f(t) gives it ([(6/29)^3, 4]; every float with the full bench), then FastLab (fastCbrt) "
       "against xyzToLab (glibc's cbrt); accuracy = results differing from std::cbrt's and "
       "xyzToLab's (float cube roots: none allowed), time = ns per call, one thread",
       runCbrt}};
}

}  // namespace skin::bench
