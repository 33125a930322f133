#include "core/workflows/simulate_workflow.h"

#include "core/util/error.h"

namespace skin::workflows {

namespace {

// Checked before the work, not after it: a simulation never replaces a folder.
void requireNewFolder(const std::string& dir, const char* what) {
  if (dir.empty()) fail(what, ": no output folder");
  std::error_code ec;
  if (std::filesystem::exists(dir, ec))
    fail(dir, ": already exists; ", what, " are written to a new folder");
}

}  // namespace

void SimulateOptions::check() const {
  requireNewFolder(output, "simulations");
  if (!scenePath) scene.check();
}

nlohmann::json SimulateResult::toJson() const {
  nlohmann::json out = manifest;
  out["output"] = output;
  return out;
}

SimulateResult simulateWorkflow(const SimulateOptions& o, const JobContext& ctx) {
  SimulateResult out;
  // One validator: a scene built from options goes through the scene-file reader.
  out.scene = o.scenePath ? Scene::load(*o.scenePath) : Scene::fromJson(o.scene.toJson(), o.source);
  o.check();
  const SkinModel model(o.model);
  out.result = simulate(out.scene, model, ctx);
  out.manifest = writeSimulation(o.output, out.scene, out.result);
  out.output = o.output;
  return out;
}

void ChartSeriesOptions::check() const {
  requireNewFolder(output, "chart series");
  spec.check();
}

nlohmann::json ChartSeriesResult::toJson() const {
  nlohmann::json out = manifest;
  out["output"] = output;
  return out;
}

ChartSeriesResult chartSeriesWorkflow(const ChartSeriesOptions& o, const JobContext& ctx) {
  ChartSeriesOptions checked = o;
  checked.spec.scene = Scene::fromJson(o.spec.scene.toJson(), "chart-series options");
  checked.check();
  ChartSeriesResult out;
  out.manifest = writeChartSeries(o.output, checked.spec, SkinModel(), ctx);
  out.output = o.output;
  return out;
}

}  // namespace skin::workflows
