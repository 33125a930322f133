#include "core/rig/rig_profile.h"

#include <Eigen/QR>
#include <algorithm>
#include <cmath>

#include "core/color/camera.h"
#include "core/color/cct.h"
#include "core/color/colorimetry.h"
#include "core/spectral/registry.h"
#include "core/spectral/table_io.h"
#include "core/util/atomic_file.h"
#include "core/util/error.h"
#include "core/util/json_io.h"
#include "core/util/parse.h"
#include "core/util/sha256.h"

namespace skin {
namespace {

constexpr int kRigVersion = 1;

double number(std::string_view s, std::string_view what) {
  return parseNumber(s, what);
}

Spectrum normalisedPeak(Spectrum s) {
  const double peak = *std::max_element(s.values.begin(), s.values.end());
  if (!(peak > 0)) fail(s.name, ": the LED spectrum has no power on the grid");
  for (double& v : s.values) v /= peak;
  return s;
}

Spectrum mix(const Spectrum& a, const Spectrum& b, double wa) {
  Spectrum out = a;
  for (std::size_t i = 0; i < out.values.size(); ++i)
    out.values[i] = wa * a.values[i] + (1 - wa) * b.values[i];
  return out;
}

// "cct-blend:A,B:KELVIN": bisection on the share of A (CCT is monotone along the blend).
Spectrum cctBlend(std::string_view spec, const WavelengthGrid& grid) {
  const auto c1 = spec.find(':'), comma = spec.find(','), c2 = spec.rfind(':');
  if (comma == std::string_view::npos || c2 <= comma)
    fail("LED source '", spec, "': expected cct-blend:A,B:KELVIN");
  const Spectrum a = loadIlluminant(spec.substr(c1 + 1, comma - c1 - 1), grid);
  const Spectrum b = loadIlluminant(spec.substr(comma + 1, c2 - comma - 1), grid);
  const double target = number(spec.substr(c2 + 1), "LED source CCT");
  const PlanckianLocus locus(loadObserver("2", grid));
  const Spectrum na = normalisedPeak(a), nb = normalisedPeak(b);
  const double ta = locus.cctOfEmitter(na).cctKelvin, tb = locus.cctOfEmitter(nb).cctKelvin;
  if ((target - ta) * (target - tb) > 0)
    fail("LED source '", spec, "': ", target, " K is not between ", ta, " K and ", tb, " K");
  double lo = 0, hi = 1;  // share of a
  for (int it = 0; it < 60; ++it) {
    const double mid = 0.5 * (lo + hi);
    const double t = locus.cctOfEmitter(mix(na, nb, mid)).cctKelvin;
    if ((t > target) == (ta < tb))
      lo = mid;
    else
      hi = mid;
  }
  Spectrum out = mix(na, nb, 0.5 * (lo + hi));
  out.name = std::string(spec);
  return out;
}

}  // namespace

Spectrum ohnoLed(double peakNm, double fwhmNm, const WavelengthGrid& grid) {
  requireFinite(peakNm, "LED peak");
  requireFinite(fwhmNm, "LED FWHM");
  if (!(fwhmNm > 0)) fail("LED FWHM must be positive, got ", fwhmNm, " nm");
  const double w = 1.0848068 * fwhmNm;
  Spectrum s{concat("ohno:", peakNm, ":", fwhmNm), grid, std::vector<double>(grid.size())};
  for (std::size_t i = 0; i < grid.size(); ++i) {
    const double g = std::exp(-std::pow((grid.at(i) - peakNm) / w, 2.0));
    s.values[i] = (g + 2.0 * std::pow(g, 5.0)) / 3.0;
  }
  return s;
}

std::vector<double> nonNegativeLeastSquares(const Eigen::MatrixXd& A, const Eigen::VectorXd& b) {
  const int n = static_cast<int>(A.cols());
  if (n > 16) fail("subset NNLS is meant for few columns, got ", n);
  std::vector<double> best(static_cast<std::size_t>(n), 0.0);
  double bestResidual = b.squaredNorm();
  for (unsigned mask = 1; mask < (1u << n); ++mask) {
    std::vector<int> cols;
    for (int c = 0; c < n; ++c)
      if (mask & (1u << c)) cols.push_back(c);
    Eigen::MatrixXd sub(A.rows(), static_cast<Eigen::Index>(cols.size()));
    for (std::size_t k = 0; k < cols.size(); ++k)
      sub.col(static_cast<Eigen::Index>(k)) = A.col(cols[k]);
    const Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(sub);
    if (qr.rank() < static_cast<Eigen::Index>(cols.size())) continue;
    const Eigen::VectorXd x = qr.solve(b);
    if (x.minCoeff() < 0) continue;
    const double r = (sub * x - b).squaredNorm();
    if (r < bestResidual) {
      bestResidual = r;
      std::fill(best.begin(), best.end(), 0.0);
      for (std::size_t k = 0; k < cols.size(); ++k)
        best[static_cast<std::size_t>(cols[k])] = x[static_cast<Eigen::Index>(k)];
    }
  }
  return best;
}

std::vector<double> nonNegativeLeastSquaresActiveSet(const Eigen::MatrixXd& a,
                                                     const Eigen::VectorXd& b) {
  const Eigen::Index n = a.cols();
  Eigen::VectorXd x = Eigen::VectorXd::Zero(n);
  std::vector<bool> passive(static_cast<std::size_t>(n), false);
  const double tol = 1e-12 * std::max(1.0, a.cwiseAbs().maxCoeff()) * std::max(1.0, b.norm());
  for (int outer = 0; outer < 3 * static_cast<int>(n) + 10; ++outer) {
    // The most promising variable held at zero joins the passive set.
    const Eigen::VectorXd w = a.transpose() * (b - a * x);
    Eigen::Index best = -1;
    for (Eigen::Index j = 0; j < n; ++j)
      if (!passive[static_cast<std::size_t>(j)] && w[j] > tol && (best < 0 || w[j] > w[best]))
        best = j;
    if (best < 0) break;
    passive[static_cast<std::size_t>(best)] = true;
    for (int inner = 0; inner < 3 * static_cast<int>(n) + 10; ++inner) {
      std::vector<Eigen::Index> idx;
      for (Eigen::Index j = 0; j < n; ++j)
        if (passive[static_cast<std::size_t>(j)]) idx.push_back(j);
      Eigen::MatrixXd ap(a.rows(), static_cast<Eigen::Index>(idx.size()));
      for (std::size_t k = 0; k < idx.size(); ++k)
        ap.col(static_cast<Eigen::Index>(k)) = a.col(idx[k]);
      const Eigen::VectorXd zp = ap.colPivHouseholderQr().solve(b);
      bool feasible = true;
      for (std::size_t k = 0; k < idx.size(); ++k)
        feasible = feasible && zp[static_cast<Eigen::Index>(k)] > 0;
      if (feasible) {
        x.setZero();
        for (std::size_t k = 0; k < idx.size(); ++k) x[idx[k]] = zp[static_cast<Eigen::Index>(k)];
        break;
      }
      // Step towards the unconstrained solution until a variable reaches zero; it leaves.
      double alpha = 1;
      for (std::size_t k = 0; k < idx.size(); ++k) {
        const double z = zp[static_cast<Eigen::Index>(k)], xi = x[idx[k]];
        if (z <= 0) alpha = std::min(alpha, xi / (xi - z));
      }
      for (std::size_t k = 0; k < idx.size(); ++k)
        x[idx[k]] += alpha * (zp[static_cast<Eigen::Index>(k)] - x[idx[k]]);
      for (Eigen::Index j : idx)
        if (x[j] <= tol) {
          x[j] = 0;
          passive[static_cast<std::size_t>(j)] = false;
        }
    }
  }
  return std::vector<double>(x.data(), x.data() + n);
}

Spectrum RigProfile::ledSpectrum(const std::string& led, const WavelengthGrid& grid) const {
  const auto it = leds.find(led);
  if (it == leds.end()) fail("rig profile '", name, "': no LED named '", led, "'");
  const std::string& src = it->second;
  Spectrum s;
  if (src.rfind("ohno:", 0) == 0) {
    const auto c2 = src.find(':', 5);
    if (c2 == std::string::npos) fail("LED source '", src, "': expected ohno:PEAK_NM:FWHM_NM");
    s = ohnoLed(number(std::string_view(src).substr(5, c2 - 5), "LED peak"),
                number(std::string_view(src).substr(c2 + 1), "LED FWHM"), grid);
  } else if (src.rfind("cct-blend:", 0) == 0) {
    s = cctBlend(src, grid);
  } else {
    s = loadIlluminant(src, grid);
  }
  s = normalisedPeak(s);
  s.name = led + " (" + src + ")";
  return s;
}

std::map<std::string, double> RigProfile::broadbandWeights(const WavelengthGrid& grid) const {
  if (broadband == "W57") return {{"W57", 1.0}};
  // Relative amplitudes, the largest 1: the scale is set by the exposure, not by the weights.
  auto normalised = [](std::map<std::string, double> w) {
    double top = 0;
    for (const auto& [led, v] : w) top = std::max(top, v);
    if (top > 0)
      for (auto& [led, v] : w) v /= top;
    return w;
  };
  if (!metamerWeights.empty()) return normalised(metamerWeights);
  // Until the rig is calibrated (camera and ΔE terms, Appendix A), the metamer is the
  // non-negative least-squares fit of the six LEDs to the D65 spectrum, with three heavily
  // weighted rows that make its XYZ (2° observer) match D65's: a metamer first, a spectral match
  // second.
  const Spectrum d65 = loadIlluminant("D65", grid);
  const Observer obs = loadObserver("2", grid);
  const auto n = static_cast<Eigen::Index>(grid.size());
  Eigen::MatrixXd A(n + 3, 6);
  Eigen::VectorXd b(n + 3);
  Eigen::MatrixXd cmf(3, n);
  for (Eigen::Index i = 0; i < n; ++i) {
    const auto k = static_cast<std::size_t>(i);
    cmf.col(i) << obs.x[k], obs.y[k], obs.z[k];
    b[i] = d65.values[k];
  }
  for (int k = 0; k < 6; ++k) {
    const Spectrum s = ledSpectrum(kLedNames[static_cast<std::size_t>(k)], grid);
    for (Eigen::Index i = 0; i < n; ++i) A(i, k) = s.values[static_cast<std::size_t>(i)];
  }
  const double colourWeight = 1e3;
  A.bottomRows(3) = colourWeight * cmf * A.topRows(n);
  b.tail(3) = colourWeight * cmf * b.head(n);
  const auto w = nonNegativeLeastSquares(A, b);
  std::map<std::string, double> out;
  for (int k = 0; k < 6; ++k)
    out[kLedNames[static_cast<std::size_t>(k)]] = w[static_cast<std::size_t>(k)];
  return normalised(out);
}

Spectrum RigProfile::mixSpectrum(const std::map<std::string, double>& weights,
                                 const WavelengthGrid& grid) const {
  if (weights.empty()) fail("an LED mix needs at least one LED weight");
  Spectrum out{"", grid, std::vector<double>(grid.size(), 0.0)};
  for (const auto& [led, w] : weights) {
    if (!std::isfinite(w) || w < 0)
      fail("LED weight for ", led, " must be finite and >= 0, got ", w);
    const Spectrum s = ledSpectrum(led, grid);
    for (std::size_t i = 0; i < grid.size(); ++i) out.values[i] += w * s.values[i];
    out.name += (out.name.empty() ? "" : "+") + concat(led, "*", w);
  }
  return out;
}

Spectrum RigProfile::broadbandSpectrum(const WavelengthGrid& grid) const {
  Spectrum out = mixSpectrum(broadbandWeights(grid), grid);
  out.name = broadband == "W57" ? "W57" : "D65 metamer";
  return out;
}

RigColorimetry rigColorimetry(const RigProfile& rig, const WavelengthGrid& grid) {
  RigColorimetry rc;
  rc.broadband = rig.broadbandSpectrum(grid);
  const CameraModel camera = CameraModel::load(rig.camera, grid);
  const Spectrum blue = rig.blueSpectrum(grid);
  const auto n = static_cast<Eigen::Index>(grid.size());
  double green = 0, blueB = 0;
  for (std::size_t i = 0; i < grid.size(); ++i) {
    green += camera.css[1][i] * rc.broadband.values[i];
    blueB += camera.css[2][i] * blue.values[i];
  }
  if (!(green > 0) || !(blueB > 0))
    fail(rig.camera, ": the camera sees nothing of the rig's lights");
  rc.camera.resize(3, n);
  rc.blue.resize(grid.size());
  for (std::size_t i = 0; i < grid.size(); ++i) {
    for (int c = 0; c < 3; ++c)
      rc.camera(c, static_cast<Eigen::Index>(i)) =
          camera.css[c][i] * rc.broadband.values[i] / green;
    rc.blue[i] = camera.css[2][i] * blue.values[i] / blueB;
  }
  rc.blueWhite = blueB / green;
  const Colorimeter colorimeter(loadObserver("2", grid), rc.broadband);
  std::vector<Vec3> rgb, xyz;
  for (const auto& patch : resampleAll(loadBuiltin("colorchecker-ohta"), grid)) {
    rgb.push_back(rc.camera * Eigen::Map<const Eigen::VectorXd>(patch.values.data(), n));
    xyz.push_back(colorimeter.xyz(patch.values));
  }
  rc.cameraToXyz = fitRgbToXyzMatrix(rgb, xyz);
  rc.white = rc.cameraToXyz * rc.camera.rowwise().sum();
  return rc;
}

Vec3 RigColorimetry::lab(std::span<const double> r) const {
  const Vec3 rgb =
      camera * Eigen::Map<const Eigen::VectorXd>(r.data(), static_cast<Eigen::Index>(r.size()));
  return xyzToLab(cameraToXyz * rgb, white);
}

double RigColorimetry::blueAlbedo(std::span<const double> r) const {
  double b = 0;
  for (std::size_t i = 0; i < r.size(); ++i) b += blue[i] * r[i];
  return b;
}

std::map<std::string, double> parseLedWeights(std::string_view text) {
  std::map<std::string, double> out;
  std::size_t pos = 0;
  while (pos <= text.size()) {
    const std::size_t comma = std::min(text.find(',', pos), text.size());
    const std::string_view item = text.substr(pos, comma - pos);
    const std::size_t eq = item.find('=');
    if (eq == std::string_view::npos || eq == 0)
      fail("LED weights '", text, "': expected NAME=WEIGHT[,NAME=WEIGHT...], got '", item, "'");
    const double w = number(item.substr(eq + 1), concat("LED weight for ", item.substr(0, eq)));
    if (w < 0) fail("LED weight for ", item.substr(0, eq), " must be >= 0, got ", w);
    out[std::string(item.substr(0, eq))] = w;
    pos = comma + 1;
  }
  return out;
}

nlohmann::json RigProfile::toJson() const {
  nlohmann::json j = {{"format", "skinstudio-rig-profile"},
                      {"version", kRigVersion},
                      {"name", name},
                      {"camera", camera},
                      {"leds", leds},
                      {"gamma", {gamma[0], gamma[1], gamma[2]}},
                      {"broadband", broadband},
                      {"blue_mix_delta", blueMixDelta},
                      {"cat", cat},
                      {"antera_illuminant", anteraIlluminant}};
  j["metamer_weights"] = metamerWeights;
  if (!ledIntensities.empty()) j["led_intensities"] = ledIntensities;
  if (!provenance.empty()) j["provenance"] = provenance;
  return j;
}

RigProfile RigProfile::fromJson(const nlohmann::json& j, const std::string& source) {
  if (!j.is_object()) fail(source, ": a rig profile must be a JSON object");
  if (j.value("format", "") != "skinstudio-rig-profile")
    fail(source, ": key 'format' must be \"skinstudio-rig-profile\"");
  if (!j.contains("version") || j["version"] != kRigVersion)
    fail(source, ": key 'version' must be ", kRigVersion);
  RigProfile r;
  static const char* known[] = {
      "format",          "version",         "name",           "camera", "leds",
      "gamma",           "broadband",       "blue_mix_delta", "cat",    "antera_illuminant",
      "metamer_weights", "led_intensities", "provenance"};
  for (const auto& [key, value] : j.items()) {
    (void)value;
    // std::find, not a lambda: clang 14 cannot capture structured bindings.
    if (std::find(std::begin(known), std::end(known), key) == std::end(known))
      fail(source, ": unknown key '", key, "'");
  }
  auto str = [&](const char* key, std::string& out) {
    if (!j.contains(key)) return;
    if (!j[key].is_string()) fail(source, ": key '", key, "' must be a string");
    out = j[key].get<std::string>();
  };
  str("name", r.name);
  str("camera", r.camera);
  str("broadband", r.broadband);
  str("cat", r.cat);
  str("antera_illuminant", r.anteraIlluminant);
  if (r.broadband != "d65-metamer" && r.broadband != "W57")
    fail(source, ": key 'broadband' must be \"d65-metamer\" or \"W57\"");
  if (j.contains("leds")) {
    if (!j["leds"].is_object()) fail(source, ": key 'leds' must be an object");
    for (const auto& [k, v] : j["leds"].items()) {
      if (std::find(kLedNames.begin(), kLedNames.end(), k) == kLedNames.end())
        fail(source, ": key 'leds.", k, "' is not one of W27, W40, W57, Red, Green, Blue");
      if (!v.is_string()) fail(source, ": key 'leds.", k, "' must be a string");
      r.leds[k] = v.get<std::string>();
    }
  }
  if (j.contains("gamma")) {
    const auto& g = j["gamma"];
    if (!g.is_array() || g.size() != 3)
      fail(source, ": key 'gamma' must be an array of three numbers");
    for (int c = 0; c < 3; ++c) {
      if (!g[static_cast<std::size_t>(c)].is_number() ||
          !(g[static_cast<std::size_t>(c)].get<double>() > 0))
        fail(source, ": key 'gamma' must hold positive numbers");
      r.gamma[c] = g[static_cast<std::size_t>(c)].get<double>();
    }
  }
  if (j.contains("blue_mix_delta")) {
    if (!j["blue_mix_delta"].is_number() || !(j["blue_mix_delta"].get<double>() > 0))
      fail(source, ": key 'blue_mix_delta' must be a positive number");
    r.blueMixDelta = j["blue_mix_delta"].get<double>();
  }
  if (j.contains("metamer_weights")) {
    if (!j["metamer_weights"].is_object())
      fail(source, ": key 'metamer_weights' must be an object");
    for (const auto& [k, v] : j["metamer_weights"].items()) {
      if (!r.leds.count(k)) fail(source, ": key 'metamer_weights.", k, "' names no LED");
      if (!v.is_number() || v.get<double>() < 0)
        fail(source, ": key 'metamer_weights.", k, "' must be a number >= 0");
      r.metamerWeights[k] = v.get<double>();
    }
  }
  if (j.contains("led_intensities")) {
    if (!j["led_intensities"].is_object())
      fail(source, ": key 'led_intensities' must be an object");
    for (const auto& [k, v] : j["led_intensities"].items()) {
      if (!r.leds.count(k)) fail(source, ": key 'led_intensities.", k, "' names no LED");
      if (!v.is_number() || !(v.get<double>() > 0))
        fail(source, ": key 'led_intensities.", k, "' must be a positive number");
      r.ledIntensities[k] = v.get<double>();
    }
  }
  if (j.contains("provenance")) {
    if (!j["provenance"].is_array()) fail(source, ": key 'provenance' must be an array");
    for (const auto& e : j["provenance"])
      if (!e.is_object() || !e.contains("kind"))
        fail(source, ": key 'provenance' must hold objects with a 'kind'");
    r.provenance = j["provenance"];
  }
  return r;
}

RigProfile RigProfile::load(const std::filesystem::path& path) {
  const nlohmann::json j = readJsonFile(path);
  return interpretJson(path.string(), [&] { return fromJson(j, path.string()); });
}

void RigProfile::save(const std::filesystem::path& path) const {
  writeFileAtomic(path, jsonText(toJson(), 2) + "\n");
}

std::string RigProfile::hash() const {
  return sha256Hex(jsonText(toJson()));
}

}  // namespace skin
