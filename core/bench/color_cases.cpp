// Bench: spectrum → CIELAB at 1, 5 and 10 nm steps, accuracy against the 1 nm result.
#include <algorithm>
#include <atomic>
#include <random>

#include "core/bench/bench.h"
#include "core/color/colorimetry.h"
#include "core/jobs/job.h"
#include "core/spectral/registry.h"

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
         {{"spectra_per_second", 1.0 / single}, {"threads", 1}}});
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
          {"threads", hardwareThreads()}}});
  }
  return results;
}

}  // namespace

std::vector<Case> colorCases() {
  return {
      {"color.spectrum-to-lab",
       "reflectance spectrum -> CIELAB (D65, 2 deg) at 1/5/10 nm (5 and 10 nm by point sampling "
       "and by box averaging), one spectrum and a batch on all cores; accuracy = CIEDE2000 "
       "against the 1 nm result",
       runSpectrumToLab}};
}

}  // namespace skin::bench
