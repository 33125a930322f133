// skinstudio render
#include <filesystem>

#include "app/cli/command.h"
#include "app/cli/progress.h"
#include "core/render/render.h"
#include "core/util/parse.h"
#include "core/workflows/render_workflow.h"

namespace skin::cli {

namespace {

// The options of `render`, gathered into the workflow's options: every value that is not a
// number or a name the renderer knows is a usage error naming the option.
workflows::RenderWorkflowOptions renderOptionsOf(const Args& a) {
  workflows::RenderWorkflowOptions o;
  o.mapsPath = a.positional()[0];
  RenderOptions& r = o.render;
  try {
    r.effects = parseRenderEffects(a.value("effects"));
    r.scattering = parseScatteringMethod(a.value("scattering"));
    r.lights.clear();
    const std::string lights = a.value("light");
    std::size_t start = 0;
    while (start <= lights.size()) {
      const std::size_t end = std::min(lights.find('+', start), lights.size());
      if (end > start) r.lights.push_back(parseRenderLight(lights.substr(start, end - start)));
      start = end + 1;
    }
    r.profiles.bins = LutAxes::parseBins(a.value("profile-bins"));
    r.specular.model = parseSpecularModel(a.value("specular-model"));
  } catch (const Error& e) {
    throw UsageError(e.what());
  }
  if (a.has("pitch")) r.pitchMm = a.number("pitch");
  r.specular.roughness = a.number("roughness");
  r.specular.intensity = a.number("specular-intensity");
  r.aoStrength = a.number("ao-strength");
  r.layers = a.has("layers");
  r.exposeForWhite = !a.has("fixed-exposure");
  if (a.has("height") && a.has("mesh"))
    throw UsageError("--height and --mesh are two geometries: give one");
  if (a.has("height")) o.heightPath = a.value("height");
  if (a.has("mesh")) {
    o.meshPath = a.value("mesh");
    o.meshUnitMm = a.number("mesh-unit");
    const std::vector<double> view = [&] {
      try {
        return parseNumberList(a.value("view"), ',', 2, "--view yaw,pitch");
      } catch (const Error& e) {
        throw UsageError(e.what());
      }
    }();
    const std::vector<double> size = [&] {
      try {
        return parseNumberList(a.value("size"), 'x', 2, "--size WxH");
      } catch (const Error& e) {
        throw UsageError(e.what());
      }
    }();
    o.viewYawDeg = view[0];
    o.viewPitchDeg = view[1];
    o.viewWidth = static_cast<int>(requireWholeNumber(size[0], 16, 8192, "--size width"));
    o.viewHeight = static_cast<int>(requireWholeNumber(size[1], 16, 8192, "--size height"));
  }
  o.illuminants = splitList(a.value("illuminant"));
  if (o.illuminants.empty()) throw UsageError("--illuminant: give a light");
  return o;
}

nlohmann::json runRender(const Args& a) {
  a.requireSafeOutput({"rig", "config", "mesh", "height"});
  const workflows::RenderWorkflowOptions o = renderOptionsOf(a);
  const RigProfile rig = rigProfileOf(a);
  CliJob job;
  const workflows::RenderWorkflowResult r = workflows::renderWorkflow(rig, o, job.ctx);
  const std::filesystem::path out = a.value("output");
  const std::string encoding = writeLinearOrDisplay(out, r.image, r.metadata);
  return {{"output", out.string()},   {"encoding", encoding},       {"width", r.image.width},
          {"height", r.image.height}, {"renders", r.rendersJson()}, {"seconds", r.seconds}};
}

std::string renderText(const nlohmann::json& r) {
  std::string s =
      "wrote " + r["output"].get<std::string>() + " (" + std::to_string(r["width"].get<int>()) +
      "x" + std::to_string(r["height"].get<int>()) + ", " + r["encoding"].get<std::string>() + ")";
  for (const auto& x : r["renders"]) {
    s += "\n  " + x["illuminant"].get<std::string>() + ": " + x["scattering"].get<std::string>() +
         ", effects";
    for (const auto& e : x["effects"]) s += " " + e.get<std::string>();
    if (x["effects"].empty()) s += " none";
    s += ", " + formatNumber(x["seconds"].get<double>(), 3) + " s";
  }
  return s + "\n";
}

}  // namespace

std::vector<Command> renderCommands() {
  // Defaults as the structs have them: one copy of each.
  const RenderOptions d;
  const workflows::RenderWorkflowOptions w;
  std::string leds;
  for (const char* led : kLedNames) leds += (leds.empty() ? "" : ",") + std::string(led);
  std::vector<Command> out;
  out.push_back(
      {{"render"},
       "relight parameter maps with subsurface scattering and a specular layer (paper 7.1)",
       "MAPS",
       "Heterogeneous subsurface scattering in texture space: every texel gathers the light "
       "around it with its own radial profile under the chosen light (docs/rendering.md). Only "
       "the listed effects are computed. Maps are seen from above (x right, y up, z out of the "
       "skin, mm from the map's centre); a mesh (OBJ with UVs over the maps) through a camera "
       "framing it. Lights: uniform[:SPD[:I]] or point:x,y,z[:SPD[:I]], several joined by '+'. "
       "--illuminant takes one light, a comma list, or 'leds' (" +
           leds +
           "): several render side by side. EXR output is linear sRGB; PNG/JPEG display sRGB; "
           "D65-referred.",
       {{"illuminant", "NAME|FILE|leds", "the lights' colour and the white balance", d.illuminant},
        {"light", "SPEC", "uniform[:SPD[:I]] | point:x,y,z[:SPD[:I]], joined by +", "uniform"},
        {"effects", "LIST", "sss, shading, shadows, specular, ao (or none)", "sss"},
        {"scattering", "METHOD", "exact | gaussians | homogeneous",
         std::string(scatteringMethodName(d.scattering))},
        {"profile-bins", "N,N,N,N", "profile table nodes along Cm, betam, Ch, Che",
         concat(d.profiles.bins[0], ",", d.profiles.bins[1], ",", d.profiles.bins[2], ",",
                d.profiles.bins[3])},
        {"pitch", "MM", "texel size (default: the maps' pixel_mm, else 0.1)", ""},
        {"height", "FILE", "height map (mm, first channel, the maps' size)", ""},
        {"mesh", "FILE", "OBJ mesh with UVs over the maps", ""},
        {"mesh-unit", "MM", "the mesh file's unit in mm", formatNumber(w.meshUnitMm)},
        {"view", "YAW,PITCH", "mesh camera angles in degrees",
         formatNumber(w.viewYawDeg) + "," + formatNumber(w.viewPitchDeg)},
        {"size", "WxH", "mesh render size", concat(w.viewWidth, "x", w.viewHeight)},
        {"specular-model", "ggx|blinn-phong", "specular lobe",
         std::string(specularModelName(d.specular.model))},
        {"roughness", "R", "specular roughness (a 'roughness' channel overrides)",
         formatNumber(d.specular.roughness)},
        {"specular-intensity", "S", "x the Fresnel reflectance (a 'specular' channel scales)",
         formatNumber(d.specular.intensity)},
        {"ao-strength", "S", "ambient occlusion strength 0..1", formatNumber(d.aoStrength)},
        {"layers", "", "also write the diffuse and specular layers (EXR channels)", ""},
        {"fixed-exposure", "",
         "keep each light's luminance (default: exposed so a white peaks at 1)", ""},
        kRig,
        {"output", "FILE", "file to write (.exr, .png, .jpg, .tif)", "", 'o'}},
       1,
       1,
       runRender,
       renderText});
  return out;
}

}  // namespace skin::cli
