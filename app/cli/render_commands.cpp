// skinstudio render
#include <filesystem>

#include "app/cli/command.h"
#include "app/cli/progress.h"
#include "core/io/map_bundle.h"
#include "core/render/render.h"
#include "core/util/parse.h"
#include "core/util/sha256.h"

namespace skin::cli {

namespace {

// The paper's Fig. 1 row: the sphere's six LEDs one by one.
const std::vector<std::string> kSixLeds = {"W27", "W40", "W57", "Red", "Green", "Blue"};

// Renders side by side (a 4-pixel black gap), for a row of lights.
Image montage(const std::vector<Image>& images) {
  Image out;
  out.channels = images.front().channels;
  out.channelNames = images.front().channelNames;
  out.height = images.front().height;
  const int gap = 4;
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

std::vector<float> heightMapFrom(const std::string& path) {
  const Image h = readImage(path);
  std::vector<float> out(h.pixelCount());
  for (std::size_t p = 0; p < h.pixelCount(); ++p) out[p] = h.at(p, 0);
  if (h.pixelCount() == 0) fail(path, ": the height map is empty");
  // The size is checked against the maps by the renderer; keep the file's name in the error.
  return out;
}

nlohmann::json runRender(const Args& a) {
  a.requireSafeOutput({"rig", "config", "mesh", "height"});
  const std::string in = a.positional()[0];
  const std::filesystem::path out = a.value("output");
  const MapBundle maps = readMapBundle(in);
  const SkinModel model(bundleModelConfig(maps, in));
  const RigProfile rig = rigProfileOf(a);
  RenderOptions o;
  try {
    o.effects = parseRenderEffects(a.value("effects"));
    o.scattering = parseScatteringMethod(a.value("scattering"));
    o.lights.clear();
    const std::string lights = a.value("light");
    std::size_t start = 0;
    while (start <= lights.size()) {
      const std::size_t end = std::min(lights.find('+', start), lights.size());
      if (end > start) o.lights.push_back(parseRenderLight(lights.substr(start, end - start)));
      start = end + 1;
    }
    o.profiles.bins = LutAxes::parseBins(a.value("profile-bins"));
    o.specular.model = parseSpecularModel(a.value("specular-model"));
  } catch (const Error& e) {
    throw UsageError(e.what());
  }
  if (a.has("pitch")) o.pitchMm = a.number("pitch");
  o.specular.roughness = a.number("roughness");
  o.specular.intensity = a.number("specular-intensity");
  o.aoStrength = a.number("ao-strength");
  o.layers = a.has("layers");
  o.exposeForWhite = !a.has("fixed-exposure");
  nlohmann::json inputs = {{in, sha256File(in)}};
  if (a.has("height")) {
    if (a.has("mesh")) throw UsageError("--height and --mesh are two geometries: give one");
    const std::string h = a.value("height");
    o.heightMm = heightMapFrom(h);
    if (o.heightMm->size() != maps.pixelCount())
      fail(h, ": the height map is not the maps' size (", maps.width, "x", maps.height, ")");
    inputs[h] = sha256File(h);
  }
  if (a.has("mesh")) {
    const std::string m = a.value("mesh");
    o.mesh = std::make_shared<const Mesh>(loadObj(m, a.number("mesh-unit")));
    inputs[m] = sha256File(m);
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
    o.camera = frameMesh(*o.mesh, view[0], view[1],
                         static_cast<int>(requireWholeNumber(size[0], 16, 8192, "--size width")),
                         static_cast<int>(requireWholeNumber(size[1], 16, 8192, "--size height")));
  }
  std::vector<std::string> illuminants = splitList(a.value("illuminant"));
  if (illuminants.size() == 1 && illuminants[0] == "leds") illuminants = kSixLeds;
  if (illuminants.empty()) throw UsageError("--illuminant: give a light");
  TerminalProgress progress;
  std::vector<Image> images;
  nlohmann::json renders = nlohmann::json::array();
  for (std::size_t i = 0; i < illuminants.size(); ++i) {
    o.illuminant = illuminants[i];
    JobContext ctx;
    const double lo = static_cast<double>(i) / static_cast<double>(illuminants.size());
    const double span = 1.0 / static_cast<double>(illuminants.size());
    const auto bar = progress.callback();
    if (bar)
      ctx.progress = [&](double f, const std::string& stage) {
        bar(lo + span * f, illuminants[i] + ": " + stage);
      };
    RenderResult r = renderMaps(model, maps, rig, o, ctx);
    nlohmann::json info = r.info;
    info["counters"] = {{"effects_run", r.counters.effectsRun},
                        {"profile_nodes", r.counters.profileNodes},
                        {"gather_taps", r.counters.gatherTaps},
                        {"blurs", r.counters.blurs},
                        {"shadow_rays", r.counters.shadowRays},
                        {"effect_buffer_bytes", r.counters.effectBufferBytes}};
    renders.push_back(info);
    images.push_back(std::move(r.image));
  }
  const Image result = images.size() == 1 ? images.front() : montage(images);
  const std::string encoding = writeLinearOrDisplay(out, result,
                                                    {{"format", "skinstudio-render"},
                                                     {"version", 1},
                                                     {"inputs_sha256", inputs},
                                                     {"model_config", model.config().hash()},
                                                     {"rig", rig.hash()},
                                                     {"renders", renders}});
  double seconds = 0;
  for (const auto& r : renders) seconds += r["seconds"].get<double>();
  return {{"output", out.string()},  {"encoding", encoding}, {"width", result.width},
          {"height", result.height}, {"renders", renders},   {"seconds", seconds}};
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
       "--illuminant takes one light, a comma list, or 'leds' (W27,W40,W57,Red,Green,Blue): "
       "several render side by side. EXR output is linear sRGB; PNG/JPEG display sRGB; "
       "D65-referred.",
       {{"illuminant", "NAME|FILE|leds", "the lights' colour and the white balance", "d65-metamer"},
        {"light", "SPEC", "uniform[:SPD[:I]] | point:x,y,z[:SPD[:I]], joined by +", "uniform"},
        {"effects", "LIST", "sss, shading, shadows, specular, ao (or none)", "sss"},
        {"scattering", "METHOD", "exact | gaussians | homogeneous", "gaussians"},
        {"profile-bins", "N,N,N,N", "profile table nodes along Cm, betam, Ch, Che", "8,2,8,2"},
        {"pitch", "MM", "texel size (default: the maps' pixel_mm, else 0.1)", ""},
        {"height", "FILE", "height map (mm, first channel, the maps' size)", ""},
        {"mesh", "FILE", "OBJ mesh with UVs over the maps", ""},
        {"mesh-unit", "MM", "the mesh file's unit in mm", "1"},
        {"view", "YAW,PITCH", "mesh camera angles in degrees", "0,0"},
        {"size", "WxH", "mesh render size", "1024x1024"},
        {"specular-model", "ggx|blinn-phong", "specular lobe", "ggx"},
        {"roughness", "R", "specular roughness (a 'roughness' channel overrides)", "0.35"},
        {"specular-intensity", "S", "x the Fresnel reflectance (a 'specular' channel scales)", "1"},
        {"ao-strength", "S", "ambient occlusion strength 0..1", "0.5"},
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
