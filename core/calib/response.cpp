#include "core/calib/response.h"

#include <Eigen/QR>
#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

#include "core/calib/calibration.h"
#include "core/spectral/table_io.h"
#include "core/util/error.h"
#include "core/util/json_io.h"
#include "core/util/sha256.h"

namespace skin {
namespace {

struct Point {
  int channel, led;
  double logDrive, logSignal, logValue;
};

const char* kChannel[3] = {"R", "G", "B"};

}  // namespace

nlohmann::json ResponseFit::toJson() const {
  nlohmann::json byLed = nlohmann::json::object();
  for (const auto& [led, v] : rmsByLed) {
    nlohmann::json row = nlohmann::json::array();
    for (int c = 0; c < 3; ++c) row.push_back(std::isfinite(v[c]) ? nlohmann::json(v[c]) : nullptr);
    byLed[led] = row;
  }
  return {{"gamma", {gamma[0], gamma[1], gamma[2]}},
          {"gain", {gain[0], gain[1], gain[2]}},
          {"alpha", alpha},
          {"reference", reference},
          {"points_used", pointsUsed},
          {"left_out_saturated", leftOutSaturated},
          {"left_out_range", leftOutRange},
          {"rms_log_residual", rmsLogResidual},
          {"max_log_residual", maxLogResidual},
          {"rms_log_residual_by_led", byLed},
          {"iterations", iterations},
          {"converged", converged},
          {"warnings", warnings}};
}

void ResponseOptions::check() const {
  if (!std::isfinite(blackLevel) || !std::isfinite(fullScale))
    fail("response calibration: blackLevel = ", blackLevel, ", fullScale = ", fullScale,
         ": expected finite levels");
  if (!(fullScale > blackLevel))
    fail("response calibration: full scale (fullScale) ", fullScale,
         " must exceed the black level (blackLevel) ", blackLevel);
  if (!(minSignal > 0 && minSignal < maxSignal) || !std::isfinite(maxSignal))
    fail("response calibration: the usable signal range [minSignal, maxSignal] = [", minSignal,
         ", ", maxSignal, "] is empty");
  if (reference.empty()) fail("response calibration: the reference LED (reference) is empty");
}

namespace {

// The LEDs in the order first seen, the reference first if present; each shot checked.
std::vector<std::string> seriesLeds(const std::vector<ResponseShot>& shots, const RigProfile& rig,
                                    const ResponseOptions& o) {
  std::vector<std::string> leds;
  auto known = [&](const std::string& name) {
    return std::find(leds.begin(), leds.end(), name) != leds.end();
  };
  for (const auto& s : shots)
    if (s.led == o.reference && !known(s.led)) leds.push_back(s.led);
  for (const auto& s : shots) {
    const std::string shot = s.file.empty() ? concat("a shot of ", s.led) : s.file.string();
    if (!rig.leds.count(s.led))
      fail("response calibration: ", shot, ": the rig has no LED named '", s.led, "'");
    if (!(s.intensity > 0) || !std::isfinite(s.intensity))
      fail("response calibration: ", shot, ": drive level ", s.intensity, " is not positive");
    if (s.rgb.size() != 24)
      fail("response calibration: ", shot, " has ", s.rgb.size(), " patches, not 24");
    if (!known(s.led)) leds.push_back(s.led);
  }
  return leds;
}

int indexOf(const std::vector<std::string>& leds, const std::string& name) {
  for (std::size_t k = 0; k < leds.size(); ++k)
    if (leds[k] == name) return static_cast<int>(k);
  return -1;
}

// Patch signals s_j,ch,k in units of the reference LED's perfect-white green.
std::vector<Eigen::Matrix<double, 3, Eigen::Dynamic>> patchSignals(
    const std::vector<std::string>& leds, const RigProfile& rig, double& unit) {
  const WavelengthGrid grid;
  const auto C = cameraSensitivities(CameraModel::load(rig.camera, grid));
  const Eigen::MatrixXd R = chartReflectances(grid);
  std::vector<Eigen::Matrix<double, 3, Eigen::Dynamic>> signal;
  unit = 0;
  for (const auto& led : leds) {
    const Spectrum S = rig.ledSpectrum(led, grid);
    const Eigen::Map<const Eigen::VectorXd> sv(S.values.data(),
                                               static_cast<Eigen::Index>(S.values.size()));
    const Eigen::Matrix<double, 3, Eigen::Dynamic> weighted = C * sv.asDiagonal();
    if (signal.empty()) unit = weighted.row(1).sum();
    signal.push_back(weighted * R.transpose());
  }
  return signal;
}

// The usable chart values, in logs; saturated and out-of-range values counted in `fit`.
std::vector<Point> usablePoints(const std::vector<ResponseShot>& shots,
                                const std::vector<std::string>& leds,
                                const std::vector<Eigen::Matrix<double, 3, Eigen::Dynamic>>& signal,
                                double unit, const ResponseOptions& o, ResponseFit& fit) {
  std::vector<Point> points;
  for (const auto& s : shots) {
    const int k = indexOf(leds, s.led);
    for (int j = 0; j < 24; ++j)
      for (int c = 0; c < 3; ++c) {
        if (!s.saturated.empty() && s.saturated[static_cast<std::size_t>(j)]) {
          ++fit.leftOutSaturated;
          continue;
        }
        // Relative to the range between black and full scale; strictly above zero so the log
        // is finite.
        const double v =
            (s.rgb[static_cast<std::size_t>(j)][c] - o.blackLevel) / (o.fullScale - o.blackLevel);
        const double sig = signal[static_cast<std::size_t>(k)](c, j) / unit;
        if (!std::isfinite(v) || !(v > 0) || v < o.minSignal || v > o.maxSignal || !(sig > 0)) {
          ++fit.leftOutRange;
          continue;
        }
        points.push_back({c, k, std::log(s.intensity), std::log(sig), std::log(v)});
      }
  }
  const int K = static_cast<int>(leds.size());
  for (int k = 0; k < K; ++k)
    if (std::none_of(points.begin(), points.end(), [&](const Point& p) { return p.led == k; }))
      fail("response calibration: no usable chart value for LED ",
           leds[static_cast<std::size_t>(k)], " (every patch saturated or outside [", o.minSignal,
           ", ", o.maxSignal, "])");
  return points;
}

// Linear start, per channel: log DG = γ (log t + log s) + c_k (docs/calibration.md, step 2); then
// c_k,ch = γ_ch log α_k + log g_ch with log α_reference = 0, jointly over channels (step 3).
// Returns (γ, log g, log α of the LEDs after the reference).
Eigen::VectorXd linearStart(const std::vector<Point>& points, int K) {
  Vec3 gamma;
  Eigen::MatrixXd intercept = Eigen::MatrixXd::Constant(K, 3, std::nan(""));
  for (int c = 0; c < 3; ++c) {
    std::vector<const Point*> ps;
    for (const auto& p : points)
      if (p.channel == c) ps.push_back(&p);
    Eigen::MatrixXd A = Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(ps.size()), 1 + K);
    Eigen::VectorXd b(static_cast<Eigen::Index>(ps.size()));
    for (std::size_t i = 0; i < ps.size(); ++i) {
      A(static_cast<Eigen::Index>(i), 0) = ps[i]->logDrive + ps[i]->logSignal;
      A(static_cast<Eigen::Index>(i), 1 + ps[i]->led) = 1;
      b[static_cast<Eigen::Index>(i)] = ps[i]->logValue;
    }
    // LEDs without points in this channel: drop their columns.
    std::vector<int> present;
    for (int k = 0; k < K; ++k)
      if (A.col(1 + k).sum() > 0) present.push_back(k);
    Eigen::MatrixXd sub(A.rows(), 1 + static_cast<Eigen::Index>(present.size()));
    sub.col(0) = A.col(0);
    for (std::size_t q = 0; q < present.size(); ++q)
      sub.col(1 + static_cast<Eigen::Index>(q)) = A.col(1 + present[q]);
    const Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(sub);
    if (ps.empty() || qr.rank() < sub.cols())
      fail("response calibration: channel ", kChannel[c],
           " has too few distinct chart values to fit its response (", ps.size(), " usable)");
    const Eigen::VectorXd x = qr.solve(b);
    gamma[c] = x[0];
    for (std::size_t q = 0; q < present.size(); ++q)
      intercept(present[q], c) = x[1 + static_cast<Eigen::Index>(q)];
  }
  std::vector<std::pair<int, int>> rows;
  for (int k = 0; k < K; ++k)
    for (int c = 0; c < 3; ++c)
      if (std::isfinite(intercept(k, c))) rows.emplace_back(k, c);
  Eigen::MatrixXd A2 = Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(rows.size()), 3 + K - 1);
  Eigen::VectorXd b2(static_cast<Eigen::Index>(rows.size()));
  for (std::size_t i = 0; i < rows.size(); ++i) {
    const auto [k, c] = rows[i];
    A2(static_cast<Eigen::Index>(i), c) = 1;
    if (k > 0) A2(static_cast<Eigen::Index>(i), 3 + k - 1) = gamma[c];
    b2[static_cast<Eigen::Index>(i)] = intercept(k, c);
  }
  const Eigen::VectorXd start2 = A2.colPivHouseholderQr().solve(b2);
  Eigen::VectorXd x(6 + K - 1);
  x << gamma, start2;
  return x;
}

constexpr double kLogFloor = -1e6;  // log g, log α: the bound only keeps the steps finite

// Step 3: all parameters together (bounded LM; γ ≥ kMinResponseGamma).
LmResult jointFit(const std::vector<Point>& points, const Eigen::VectorXd& x) {
  Eigen::VectorXd lower = Eigen::VectorXd::Constant(x.size(), kLogFloor);
  lower.head(3).setConstant(kMinResponseGamma);
  auto residuals = [&](const Eigen::VectorXd& p) {
    Eigen::VectorXd r(static_cast<Eigen::Index>(points.size()));
    for (std::size_t i = 0; i < points.size(); ++i) {
      const Point& q = points[i];
      const double la = q.led == 0 ? 0.0 : p[6 + q.led - 1];
      // In the linear domain, where the noise is (shot and read noise are not relative).
      r[static_cast<Eigen::Index>(i)] =
          std::exp(p[q.channel] * (q.logDrive + la + q.logSignal) + p[3 + q.channel]) -
          std::exp(q.logValue);
    }
    return r;
  };
  return boundedLevenbergMarquardt(residuals, x, lower, 100);
}

// The fit's values and its log residuals; refuses non-finite values and parameters held at a
// bound (the data do not determine them).
void reportFit(const std::vector<Point>& points, const std::vector<std::string>& leds,
               const LmResult& lm, ResponseFit& fit) {
  const int K = static_cast<int>(leds.size());
  Eigen::VectorXd r(static_cast<Eigen::Index>(points.size()));  // log residuals, for the report
  for (std::size_t i = 0; i < points.size(); ++i) {
    const Point& q = points[i];
    const double la = q.led == 0 ? 0.0 : lm.x[6 + q.led - 1];
    r[static_cast<Eigen::Index>(i)] =
        lm.x[q.channel] * (q.logDrive + la + q.logSignal) + lm.x[3 + q.channel] - q.logValue;
  }
  fit.iterations = lm.iterations;
  fit.converged = lm.converged;
  if (!lm.x.allFinite() || !r.allFinite())
    fail("response calibration: the fit did not reach finite values (", points.size(),
         " chart values used); check the drive levels and the black level");
  for (int c = 0; c < 3; ++c)
    if (lm.x[c] <= kMinResponseGamma * (1 + 1e-6))
      fail("response calibration: channel ", kChannel[c], ": gamma = ", lm.x[c],
           " is at its lower bound ", kMinResponseGamma,
           ": its values do not grow with the drive level and the patch (a uniform or constant ",
           "series?), so the response cannot be determined from these shots");
  for (Eigen::Index i = 3; i < lm.x.size(); ++i)
    if (lm.x[i] <= kLogFloor * (1 - 1e-6))
      fail("response calibration: ",
           i < 6 ? concat("the gain of channel ", kChannel[i - 3])
                 : concat("the intensity of LED ", leds[static_cast<std::size_t>(i - 6 + 1)]),
           " is at its lower bound (no light)");
  if (!lm.converged)
    fit.warnings.push_back(concat("the fit did not converge in ", lm.iterations,
                                  " iterations; the values are the last iterate's"));
  for (int c = 0; c < 3; ++c) {
    fit.gamma[c] = lm.x[c];
    fit.gain[c] = std::exp(lm.x[3 + c]);
  }
  for (int k = 0; k < K; ++k)
    fit.alpha[leds[static_cast<std::size_t>(k)]] = k == 0 ? 1.0 : std::exp(lm.x[6 + k - 1]);
  fit.pointsUsed = points.size();
  fit.rmsLogResidual = std::sqrt(r.squaredNorm() / static_cast<double>(r.size()));
  fit.maxLogResidual = r.cwiseAbs().maxCoeff();
  for (int k = 0; k < K; ++k) {
    Vec3 sum = Vec3::Zero(), count = Vec3::Zero();
    for (std::size_t i = 0; i < points.size(); ++i)
      if (points[i].led == k) {
        sum[points[i].channel] += r[static_cast<Eigen::Index>(i)] * r[static_cast<Eigen::Index>(i)];
        count[points[i].channel] += 1;
      }
    Vec3 rms;
    for (int c = 0; c < 3; ++c)
      rms[c] =
          count[c] > 0 ? std::sqrt(sum[c] / count[c]) : std::numeric_limits<double>::quiet_NaN();
    fit.rmsByLed[leds[static_cast<std::size_t>(k)]] = rms;
  }
}

}  // namespace

ResponseFit fitResponse(const std::vector<ResponseShot>& shots, const RigProfile& rig,
                        const ResponseOptions& o) {
  o.check();
  if (shots.empty()) fail("response calibration: no chart shots");
  const std::vector<std::string> leds = seriesLeds(shots, rig, o);
  ResponseFit fit;
  fit.reference = leds.front();
  double unit = 0;
  const auto signal = patchSignals(leds, rig, unit);
  if (!(unit > 0)) fail("response calibration: the camera sees nothing of ", fit.reference);
  const std::vector<Point> points = usablePoints(shots, leds, signal, unit, o, fit);
  const LmResult lm = jointFit(points, linearStart(points, static_cast<int>(leds.size())));
  reportFit(points, leds, lm, fit);
  return fit;
}

std::vector<ResponseShot> readChartSeries(const std::filesystem::path& path,
                                          const std::optional<std::array<double, 8>>& corners,
                                          const ChartOptions& chart,
                                          std::vector<std::filesystem::path>* inputs) {
  const std::filesystem::path manifestPath =
      std::filesystem::is_directory(path) ? path / "manifest.json" : path;
  const std::filesystem::path dir = manifestPath.parent_path();
  const nlohmann::json m = readJsonFile(manifestPath);
  const std::string where = manifestPath.string();
  if (!m.is_object() || !m.contains("format") || m["format"] != "skinstudio-chart-series")
    fail(where, ": key 'format' must be \"skinstudio-chart-series\"");
  if (!m.contains("version") || m["version"] != 1) fail(where, ": key 'version' must be 1");
  if (!m.contains("shots") || !m["shots"].is_array() || m["shots"].empty())
    fail(where, ": key 'shots' must be a non-empty array");
  std::vector<ResponseShot> out;
  for (std::size_t i = 0; i < m["shots"].size(); ++i) {
    const auto& s = m["shots"][i];
    const std::string key = concat(where, ": shots[", i, "]");
    if (!s.is_object() || !s.contains("file") || !s["file"].is_string() || !s.contains("led") ||
        !s["led"].is_string() || !s.contains("intensity") || !s["intensity"].is_number())
      fail(key, " needs 'file' (string), 'led' (string) and 'intensity' (number)");
    if (s.contains("sha256") && !s["sha256"].is_string())
      fail(key, ": key 'sha256' must be a string");
    ResponseShot shot;
    shot.file = dir / s["file"].get<std::string>();
    shot.led = s["led"].get<std::string>();
    shot.intensity = s["intensity"].get<double>();
    if (s.contains("sha256") && sha256File(shot.file) != s["sha256"].get<std::string>())
      fail(shot.file.string(), ": its SHA-256 differs from the manifest's (the file changed)");
    out.push_back(std::move(shot));
    if (inputs) inputs->push_back(out.back().file);
  }
  if (inputs) inputs->insert(inputs->begin(), manifestPath);
  // The chart and camera do not move within a series: find the chart once and sample every shot
  // at that placement. It is looked for in the shots most likely to show it well first (white
  // LEDs, then the highest drive level: narrow-band shots are the hardest to read). Images are
  // read one at a time, so a series of large shots never sits in memory at once.
  std::optional<std::array<double, 8>> placement = corners;
  if (!placement) {
    std::vector<std::size_t> order(out.size());
    for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
    auto white = [](const std::string& led) { return led.size() == 3 && led[0] == 'W'; };
    std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
      if (white(out[a].led) != white(out[b].led)) return white(out[a].led);
      return out[a].intensity > out[b].intensity;
    });
    std::string lastError;
    for (std::size_t i : order) {
      try {
        placement = detectChart(readImage(out[i].file), chart, out[i].file.string()).corners;
        break;
      } catch (const Error& e) {
        lastError = e.what();
      }
    }
    if (!placement)
      fail(where,
           ": no ColorChecker found in any shot of the series (give --corners); last: ", lastError);
  }
  for (auto& shot : out) {
    const ChartSample s = sampleChart(readImage(shot.file), *placement, chart, shot.file.string());
    shot.rgb = s.rgb();
    for (const auto& p : s.patches) shot.saturated.push_back(p.saturated);
  }
  return out;
}

std::vector<ResponseShot> renderResponseShots(const RigProfile& rig, const Vec3& gamma,
                                              const std::map<std::string, double>& alpha,
                                              double noise, std::uint64_t seed,
                                              const std::vector<double>& intensities) {
  const WavelengthGrid grid;
  const auto C = cameraSensitivities(CameraModel::load(rig.camera, grid));
  const Eigen::MatrixXd R = chartReflectances(grid);
  const auto n = static_cast<Eigen::Index>(grid.size());
  const double unit = C.row(1).dot(
      Eigen::Map<const Eigen::VectorXd>(rig.ledSpectrum("W57", grid).values.data(), n));
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> gauss(0, 1);
  std::vector<ResponseShot> shots;
  for (const auto& [led, a] : alpha) {
    const Spectrum S = rig.ledSpectrum(led, grid);
    const Eigen::Map<const Eigen::VectorXd> sv(S.values.data(), n);
    for (double t : intensities) {
      ResponseShot shot{led, t, {}, {}, {}};
      for (int j = 0; j < 24; ++j) {
        const Vec3 lin = 0.7 * t * a * (C * sv.cwiseProduct(R.row(j).transpose())) / unit;
        Vec3 v;
        for (int c = 0; c < 3; ++c)
          v[c] = std::clamp(std::pow(lin[c], gamma[c]) + noise * gauss(rng), 0.0, 1.0);
        shot.rgb.push_back(v);
        shot.saturated.push_back(v.maxCoeff() >= 0.999);
      }
      shots.push_back(std::move(shot));
    }
  }
  return shots;
}

}  // namespace skin
