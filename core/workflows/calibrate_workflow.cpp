#include "core/workflows/calibrate_workflow.h"

#include <chrono>
#include <cmath>
#include <sstream>

#include "core/calib/calibration.h"
#include "core/color/colorimetry.h"
#include "core/util/atomic_file.h"
#include "core/util/error.h"
#include "core/util/sha256.h"
#include "core/workflows/inputs.h"

namespace skin::workflows {
nlohmann::json provenanceInputs(const std::vector<std::string>& paths) {
  const nlohmann::json hashes =
      hashedInputs(std::vector<std::optional<std::string>>(paths.begin(), paths.end()));
  nlohmann::json files = nlohmann::json::array();
  for (const auto& p : paths)
    if (!p.empty()) files.push_back({{"file", p}, {"sha256", hashes.at(p)}});
  return files;
}

namespace {

std::vector<std::string> withRigFile(std::vector<std::string> paths,
                                     const std::optional<std::string>& rigFile) {
  if (rigFile) paths.push_back(*rigFile);
  return paths;
}

}  // namespace

ChartSample sampleChartPhoto(const std::filesystem::path& photo,
                             const std::optional<std::array<double, 8>>& corners,
                             const ChartOptions& options, Image* image) {
  Image read = readImage(photo);
  ChartSample sample = corners ? sampleChart(read, *corners, options, photo.string())
                               : detectChart(read, options, photo.string());
  if (image) *image = std::move(read);
  return sample;
}

// --- response ------------------------------------------------------------------------------------

void CalibrateResponseOptions::check() const {
  if (shots.empty()) fail("calibrate response: no chart series (shots) given");
  chart.check();
  // fullScale comes from the chart's saturation level.
  ResponseOptions r = response;
  r.fullScale = chart.saturationLevel;
  r.check();
}

CalibrateResponseResult calibrateResponse(const RigProfile& rig, const CalibrateResponseOptions& o,
                                          const JobContext& ctx) {
  o.check();
  if (ctx.cancelled()) throw Cancelled();
  ResponseOptions ro = o.response;
  ro.fullScale = o.chart.saturationLevel;
  std::vector<std::filesystem::path> read;
  const auto shots = readChartSeries(o.shots, o.corners, o.chart, &read);
  std::vector<std::string> inputs;
  for (const auto& p : read) inputs.push_back(p.string());
  const nlohmann::json files = provenanceInputs(withRigFile(inputs, o.rigFile));

  CalibrateResponseResult out;
  out.fit = fitResponse(shots, rig, ro);
  const ResponseFit& fit = out.fit;
  out.rig = rig;
  out.rig.gamma = fit.gamma;
  double scale = 1;
  if (fit.reference != "W57") {
    const auto known = rig.ledIntensities.find(fit.reference);
    if (known == rig.ledIntensities.end())
      fail(o.shots, ": the series has no W57 shots and the rig profile no intensity for ",
           fit.reference, " to relate its LEDs to W57; include W57 in the series");
    scale = known->second;
  }
  for (const auto& [led, alpha] : fit.alpha) out.rig.ledIntensities[led] = alpha * scale;
  out.rig.provenance.push_back(provenanceEntry("response", files,
                                               {{"black_level", ro.blackLevel},
                                                {"signal_range", {ro.minSignal, ro.maxSignal}},
                                                {"reference", fit.reference}},
                                               fit.toJson(), fit.warnings));
  out.output = o.output;
  if (!o.output.empty()) out.rig.save(o.output);
  return out;
}

nlohmann::json CalibrateResponseResult::toJson() const {
  nlohmann::json out = fit.toJson();
  out["output"] = output;
  out["rig_sha256"] = rig.hash();
  return out;
}

// --- metamer -------------------------------------------------------------------------------------

void CalibrateMetamerOptions::check() const {
  metamer.check();
}

CalibrateMetamerResult calibrateMetamer(const RigProfile& rig, const CalibrateMetamerOptions& o,
                                        const JobContext& ctx) {
  o.check();  // LEDs listed twice, weights out of range: before any fit
  if (ctx.cancelled()) throw Cancelled();
  CalibrateMetamerResult out;
  out.metamer = fitMetamer(rig, o.metamer);
  if (o.rankSubsets) {
    if (ctx.cancelled()) throw Cancelled();
    out.ranking = rankMetamerSubsets(rig, o.metamer);
  }
  const MetamerResult& m = out.metamer;
  out.rig = rig;
  out.rig.metamerWeights = m.weights;
  out.rig.broadband = "d65-metamer";
  out.rig.blueMixDelta = m.recommendedDelta;
  const nlohmann::json residuals = {{"delta_e00_mean", m.meanDeltaE00},
                                    {"delta_e00_max", m.maxDeltaE00},
                                    {"camera_rms", m.cameraRms},
                                    {"objective", m.objective}};
  out.rig.provenance.push_back(
      provenanceEntry("metamer", provenanceInputs(withRigFile({}, o.rigFile)),
                      {{"leds", o.metamer.leds},
                       {"weights", {o.metamer.cameraWeight, o.metamer.perceptualWeight}},
                       {"starts", o.metamer.starts},
                       {"seed", o.metamer.seed}},
                      residuals, m.warnings));
  out.output = o.output;
  if (!o.output.empty()) out.rig.save(o.output);
  return out;
}

nlohmann::json CalibrateMetamerResult::toJson() const {
  nlohmann::json out = metamer.toJson();
  nlohmann::json list = nlohmann::json::array();
  for (const auto& r : ranking)
    list.push_back({{"leds", r.leds},
                    {"delta_e00_mean", r.meanDeltaE00},
                    {"delta_e00_max", r.maxDeltaE00},
                    {"camera_rms", r.cameraRms}});
  out["ranking"] = list;
  out["output"] = output;
  out["rig_sha256"] = rig.hash();
  return out;
}

// --- illuminant ----------------------------------------------------------------------------------

void CalibrateIlluminantOptions::check() const {
  if (chart.empty() && !sample) fail("calibrate illuminant: no chart given");
  chartOptions.check();
  if (camera.empty()) fail("calibrate illuminant: camera is empty (luther, rig, a name or a file)");
  if (gamma)
    for (int c = 0; c < 3; ++c)
      if (!((*gamma)[c] > 0) || !std::isfinite((*gamma)[c]))
        fail("calibrate illuminant: gamma = ", (*gamma)[c], ": expected a finite positive value");
  if (writeRig && output.empty())
    fail("calibrate illuminant: writeRig needs the spectrum's output file");
  IlluminantOptions i = illuminant;
  if (gamma) i.gamma = *gamma;
  i.check();
}

namespace {

ChartSample chartPatches(const CalibrateIlluminantOptions& o) {
  if (o.sample) return *o.sample;
  const std::filesystem::path chart = o.chart;
  return chart.extension() == ".csv" ? readChartCsv(chart)
                                     : sampleChartPhoto(chart, o.corners, o.chartOptions);
}

std::string spectrumCsv(const Spectrum& s) {
  std::ostringstream csv;
  csv.precision(9);
  csv << "wavelength_nm,recovered\n";
  for (std::size_t i = 0; i < s.values.size(); ++i)
    csv << s.grid.at(i) << "," << s.values[i] << "\n";
  return csv.str();
}

}  // namespace

CalibrateIlluminantResult calibrateIlluminant(const RigProfile& rig,
                                              const CalibrateIlluminantOptions& o,
                                              const JobContext& ctx) {
  o.check();
  CalibrateIlluminantResult out;
  out.chartFile = o.chart;
  out.chart = chartPatches(o);
  if (out.chart.saturatedCount() > 0)
    fail(o.chart, ": ", out.chart.saturatedCount(),
         " chart patches are saturated; recovery needs an unclipped chart (lower the exposure)");
  // Hashed as read, for the rig profile's record.
  const nlohmann::json files =
      o.writeRig ? provenanceInputs(withRigFile({o.chart}, o.rigFile)) : nlohmann::json();

  // Luther unless told: the Antera's camera is colorimetric and its sensitivities unknown.
  IlluminantOptions io = o.illuminant;
  io.camera = o.camera == "rig" ? rig.camera : o.camera;
  io.gamma = o.gamma ? *o.gamma : o.camera == "rig" ? rig.gamma : Vec3(1, 1, 1);
  const auto t0 = std::chrono::steady_clock::now();
  out.result = recoverIlluminant(out.chart.rgb(), io, ctx);
  out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const IlluminantResult& r = out.result;

  out.output = o.output;
  if (!o.output.empty()) writeFileAtomic(o.output, spectrumCsv(r.spectrum));
  if (o.truth) {
    out.truth = *o.truth;
    const Spectrum known = *o.truth == "broadband"
                               ? rig.broadbandSpectrum(r.spectrum.grid)
                               : loadIlluminant(*o.truth, r.spectrum.grid, OutsideRange::Zero);
    out.score = scoreIlluminant(r.spectrum, known);
  }
  if (o.writeRig) {
    RigProfile updated = rig;
    updated.anteraIlluminant = std::filesystem::absolute(o.output).string();
    updated.provenance.push_back(
        provenanceEntry("illuminant", files,
                        {{"method", io.method},
                         {"camera", io.camera},
                         {"seed", io.seed},
                         {"output", o.output},
                         {"output_sha256", sha256File(o.output)}},
                        {{"rms_residual", r.rmsResidual},
                         {"determinable_at_1_percent", r.determinableAt1Percent},
                         {"negative_values_clamped", r.negativeValuesClamped}},
                        r.warnings));
    updated.save(*o.writeRig);
    out.writeRig = *o.writeRig;
    out.rig = std::move(updated);
  }
  return out;
}

nlohmann::json CalibrateIlluminantResult::toJson() const {
  nlohmann::json out = result.toJson();
  out["seconds"] = seconds;
  out["chart"] = chartFile;
  out["chart_sample"] = {{"method", chart.method}, {"corners", chart.corners}};
  out["output"] = output;
  if (score)
    out["score"] = {{"truth", truth},
                    {"spectral_rmse", score->spectralRmse},
                    {"xy_error", score->chromaticityError},
                    {"chart_delta_e00_mean", score->meanDeltaE00},
                    {"chart_delta_e00_max", score->maxDeltaE00}};
  if (rig) {
    out["rig"] = writeRig;
    out["rig_sha256"] = rig->hash();
  }
  return out;
}

}  // namespace skin::workflows
