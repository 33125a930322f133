#include "core/workflows/render_workflow.h"

#include <cmath>
#include <optional>

#include "core/util/error.h"
#include "core/workflows/inputs.h"

namespace skin::workflows {

namespace {

std::vector<float> heightMapFrom(const std::string& path) {
  const Image h = readImage(path);
  std::vector<float> out(h.pixelCount());
  for (std::size_t p = 0; p < h.pixelCount(); ++p) out[p] = h.at(p, 0);
  if (h.pixelCount() == 0) fail(path, ": the height map is empty");
  return out;
}

}  // namespace

void RenderWorkflowOptions::check() const {
  if (!maps && mapsPath.empty()) fail("render: no maps (mapsPath or maps)");
  if (illuminants.empty()) fail("render: illuminants is empty; give a light");
  if (!heightPath.empty() && !meshPath.empty())
    fail("render: heightPath '", heightPath, "' and meshPath '", meshPath,
         "' are two geometries: give one");
  if (!(meshUnitMm > 0) || !std::isfinite(meshUnitMm))
    fail("render: meshUnitMm must be a positive number, got ", meshUnitMm);
  if (!std::isfinite(viewYawDeg) || !std::isfinite(viewPitchDeg))
    fail("render: the view angles must be finite, got ", viewYawDeg, " and ", viewPitchDeg);
  if (viewWidth < 16 || viewWidth > 8192 || viewHeight < 16 || viewHeight > 8192)
    fail("render: the view size ", viewWidth, "x", viewHeight, " is outside 16..8192 a side");
  const std::size_t lights =
      illuminants.size() == 1 && illuminants[0] == "leds" ? kLedNames.size() : illuminants.size();
  if (!reuseDiffuse.empty() && reuseDiffuse.size() != lights)
    fail("render: reuseDiffuse has ", reuseDiffuse.size(), " entries for ", lights,
         " illuminants; give one per illuminant or none");
  // Each light has its own diffuse: one layer for several would relight them all alike.
  if (render.reuseDiffuse && (lights > 1 || !reuseDiffuse.empty()))
    fail("render: render.reuseDiffuse is one layer for ", lights,
         " illuminants; give one per illuminant in reuseDiffuse");
  render.check();
}

nlohmann::json RenderWorkflowResult::rendersJson() const {
  nlohmann::json out = nlohmann::json::array();
  for (const auto& r : renders) out.push_back(r.info);
  return out;
}

// What a render file records of each light: its info without what depends on the run rather
// than on the inputs (times, where the profiles came from, how many nodes this process built),
// so that the same inputs give the same bytes on any machine, cache or not.
nlohmann::json RenderWorkflowResult::reproducibleRendersJson() const {
  nlohmann::json out = rendersJson();
  for (auto& r : out) {
    r.erase("seconds");
    r.erase("stage_seconds");
    if (r.contains("counters")) r["counters"].erase("profile_nodes");
    if (r.contains("profiles"))
      for (auto& p : r["profiles"])
        for (const char* key : {"source", "seconds", "build_seconds"}) p.erase(key);
  }
  return out;
}

Image montage(const std::vector<Image>& images, int gap) {
  Image out;
  out.channels = images.front().channels;
  out.channelNames = images.front().channelNames;
  out.height = images.front().height;
  for (const auto& img : images) out.width += img.width + (out.width > 0 ? gap : 0);
  out.pixels.assign(out.pixelCount() * static_cast<std::size_t>(out.channels), 0.0f);
  int x0 = 0;
  for (const auto& img : images) {
    for (int y = 0; y < img.height; ++y)
      for (int x = 0; x < img.width; ++x)
        for (int c = 0; c < out.channels; ++c)
          out.at(static_cast<std::size_t>(y) * static_cast<std::size_t>(out.width) +
                     static_cast<std::size_t>(x0 + x),
                 c) = img.at(static_cast<std::size_t>(y) * static_cast<std::size_t>(img.width) +
                                 static_cast<std::size_t>(x),
                             c);
    x0 += img.width + gap;
  }
  return out;
}

RenderWorkflowResult renderWorkflow(const RigProfile& rig, const RenderWorkflowOptions& o,
                                    const JobContext& ctx) {
  o.check();
  std::shared_ptr<const MapBundle> maps = o.maps;
  if (!maps) maps = std::make_shared<const MapBundle>(readMapBundle(o.mapsPath));
  std::optional<SkinModel> ownModel;
  if (!o.model)
    ownModel.emplace(maps->metadata.contains("model_config")
                         ? SkinModelConfig::fromJson(maps->metadata["model_config"],
                                                     o.mapsPath + " (model_config)")
                         : SkinModelConfig{});
  const SkinModel& model = o.model ? *o.model : *ownModel;
  RenderOptions ro = o.render;
  if (!o.heightPath.empty()) {
    ro.heightMm = heightMapFrom(o.heightPath);
    // The renderer checks the size too; here the error names the file.
    if (ro.heightMm->size() != maps->pixelCount())
      fail(o.heightPath, ": the height map is not the maps' size (", maps->width, "x", maps->height,
           ")");
  }
  if (!o.meshPath.empty()) {
    ro.mesh = std::make_shared<const Mesh>(loadObj(o.meshPath, o.meshUnitMm));
    ro.camera = frameMesh(*ro.mesh, o.viewYawDeg, o.viewPitchDeg, o.viewWidth, o.viewHeight);
  }
  const nlohmann::json inputs = hashedInputs({o.mapsPath, o.heightPath, o.meshPath});
  std::vector<std::string> illuminants = o.illuminants;
  if (illuminants.size() == 1 && illuminants[0] == "leds")
    illuminants.assign(kLedNames.begin(), kLedNames.end());

  RenderWorkflowResult out;
  const double span = 1.0 / static_cast<double>(illuminants.size());
  for (std::size_t i = 0; i < illuminants.size(); ++i) {
    ro.illuminant = illuminants[i];
    if (!o.reuseDiffuse.empty()) ro.reuseDiffuse = o.reuseDiffuse[i];
    JobContext c = ctx.sub(static_cast<double>(i) * span, static_cast<double>(i + 1) * span);
    if (c.progress)
      c.progress = [inner = c.progress, name = illuminants[i]](double f, const std::string& stage) {
        inner(f, name + ": " + stage);
      };
    RenderResult r = renderMaps(model, *maps, rig, ro, c);
    nlohmann::json info = r.info;
    info["counters"] = {{"effects_run", r.counters.effectsRun},
                        {"profile_nodes", r.counters.profileNodes},
                        {"gather_taps", r.counters.gatherTaps},
                        {"blurs", r.counters.blurs},
                        {"shadow_rays", r.counters.shadowRays},
                        {"effect_buffer_bytes", r.counters.effectBufferBytes}};
    out.seconds += info["seconds"].get<double>();
    out.renders.push_back(
        {illuminants[i], std::move(r.image), std::move(info), std::move(r.diffuseLayer)});
  }
  if (out.renders.size() == 1) {
    out.image = out.renders.front().image;
  } else {
    std::vector<Image> images;
    for (const auto& r : out.renders) images.push_back(r.image);
    out.image = montage(images);
  }
  out.metadata = {{"format", "skinstudio-render"},
                  {"version", 1},
                  {"inputs_sha256", inputs},
                  {"model_config", model.config().hash()},
                  {"rig", rig.hash()},
                  {"renders", out.reproducibleRendersJson()}};
  return out;
}

}  // namespace skin::workflows
