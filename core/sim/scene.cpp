#include "core/sim/scene.h"

#include <fstream>

#include "core/util/error.h"
#include "core/util/json_io.h"

namespace skin {

namespace {

const std::pair<Effect, const char*> kEffectNames[] = {{Effect::Subsurface, "sss"},
                                                       {Effect::Specular, "specular"},
                                                       {Effect::Shading, "shading"},
                                                       {Effect::AmbientOcclusion, "ao"},
                                                       {Effect::ColorChecker, "colorchecker"},
                                                       {Effect::Defocus, "defocus"},
                                                       {Effect::Vignetting, "vignetting"},
                                                       {Effect::Noise, "noise"},
                                                       {Effect::Clipping, "clipping"},
                                                       {Effect::Response, "response"},
                                                       {Effect::Quantisation, "quantisation"}};

}  // namespace

Effect parseEffect(std::string_view name) {
  std::string all;
  for (const auto& [e, n] : kEffectNames) {
    if (name == n) return e;
    all += (all.empty() ? "" : ", ") + std::string(n);
  }
  fail("effect '", name, "': expected one of ", all);
}

std::string_view effectName(Effect e) {
  for (const auto& [x, n] : kEffectNames)
    if (x == e) return n;
  return "?";
}

const std::vector<Effect>& effectOrder() {
  static const std::vector<Effect> order = [] {
    std::vector<Effect> o;
    for (const auto& [e, n] : kEffectNames) o.push_back(e);
    return o;
  }();
  return order;
}

nlohmann::json Scene::toJson() const {
  nlohmann::json effectsJson = nlohmann::json::array();
  for (Effect e : effectOrder())
    if (has(e)) effectsJson.push_back(std::string(effectName(e)));
  return {
      {"version", 1},
      {"subject",
       {{"kind", subject.kind},
        {"size", {subject.width, subject.height}},
        {"skin_type", subject.skinType},
        {"seed", subject.seed},
        {"vein", subject.vein},
        {"tattoo", subject.tattoo}}},
      {"rig", rig.toJson()},
      {"lighting", lighting},
      {"camera",
       {{"css", camera.css},
        {"white_level", camera.whiteLevel},
        {"exposure_light", camera.exposureLight},
        {"full_well_electrons", camera.fullWellElectrons},
        {"read_noise_electrons", camera.readNoiseElectrons},
        {"gamma", {camera.gamma[0], camera.gamma[1], camera.gamma[2]}},
        {"white_balance", {camera.whiteBalance[0], camera.whiteBalance[1], camera.whiteBalance[2]}},
        {"bit_depth", camera.bitDepth},
        {"vignetting", camera.vignetting},
        {"defocus_sigma_px", camera.defocusSigmaPx},
        {"specular_leak", camera.specularLeak},
        {"ao_strength", camera.aoStrength},
        {"format", camera.format}}},
      {"effects", effectsJson},
      {"render", {{"method", renderMethod}, {"lut_bins", renderLutBins}}},
      {"noise_seed", noiseSeed},
      {"chart_shot", chartShot}};
}

Scene Scene::fromJson(const nlohmann::json& j, const std::string& source,
                      const std::filesystem::path& base) {
  Scene s;
  // Relative file names in a scene file are relative to the scene file's folder.
  auto resolve = [&](const std::string& name) {
    const std::filesystem::path p(name);
    return base.empty() || p.is_absolute() ? name : (base / p).string();
  };
  auto where = [&](const std::string& key) { return source + ": '" + key + "'"; };
  auto number = [&](const nlohmann::json& obj, const char* key, double lo, double hi,
                    double fallback, const std::string& path) {
    if (!obj.contains(key)) return fallback;
    const auto& v = obj.at(key);
    if (!v.is_number()) fail(where(path + key), " must be a number");
    const double x = v.get<double>();
    if (!(x >= lo && x <= hi)) fail(where(path + key), " = ", x, " is outside ", lo, "..", hi);
    return x;
  };
  auto text = [&](const nlohmann::json& obj, const char* key, const std::string& fallback,
                  const std::string& path) {
    if (!obj.contains(key)) return fallback;
    if (!obj.at(key).is_string()) fail(where(path + key), " must be a string");
    return obj.at(key).get<std::string>();
  };
  auto object = [&](const char* key, const std::set<std::string>& keys) {
    if (!j.contains(key)) return nlohmann::json::object();
    if (!j.at(key).is_object()) fail(where(key), " must be an object");
    for (const auto& [k, v] : j.at(key).items())
      if (!keys.count(k)) fail(where(std::string(key) + "." + k), " is not a ", key, " key");
    return j.at(key);
  };
  auto integer = [&](const nlohmann::json& obj, const char* key, long lo, long hi, long fallback,
                     const std::string& path) {
    if (!obj.contains(key)) return fallback;
    const auto& v = obj.at(key);
    if (!v.is_number_integer()) fail(where(path + key), " must be an integer");
    return static_cast<long>(jsonIntegerIn(v, where(path + key), lo, hi));
  };
  auto flag = [&](const nlohmann::json& obj, const char* key, const std::string& path) {
    if (!obj.contains(key)) return false;
    if (!obj.at(key).is_boolean()) fail(where(path + key), " must be true or false");
    return obj.at(key).get<bool>();
  };
  if (!j.is_object()) fail(source, ": a scene is a JSON object");
  static const std::set<std::string> known = {"version",  "subject",    "rig",
                                              "lighting", "camera",     "effects",
                                              "render",   "noise_seed", "chart_shot"};
  for (const auto& [k, v] : j.items())
    if (!known.count(k)) fail(where(k), " is not a scene key");
  if (j.contains("version") && j.at("version") != 1)
    fail(where("version"), " = ", j.at("version").dump(), ": this build reads version 1");
  const nlohmann::json subject =
      object("subject", {"kind", "size", "skin_type", "seed", "vein", "tattoo"});
  if (subject.contains("kind")) {
    s.subject = parseSubject(text(subject, "kind", "face", "subject."));
    if (s.subject.kind.rfind("maps:", 0) == 0)
      s.subject.kind = "maps:" + resolve(s.subject.kind.substr(5));
  }
  if (subject.contains("size")) {
    const auto& size = subject.at("size");
    if (!size.is_array() || size.size() != 2 || !size[0].is_number_integer() ||
        !size[1].is_number_integer())
      fail(where("subject.size"), " must be [width, height]");
    // jsonIntegerIn: get<int>() would wrap 4294967304 to 8.
    s.subject.width = static_cast<int>(jsonIntegerIn(size[0], where("subject.size[0]"), 1, 16384));
    s.subject.height = static_cast<int>(jsonIntegerIn(size[1], where("subject.size[1]"), 1, 16384));
  }
  s.subject.skinType = static_cast<int>(integer(subject, "skin_type", 1, 6, 2, "subject."));
  s.subject.seed = static_cast<std::uint64_t>(integer(subject, "seed", 0, 1L << 53, 1, "subject."));
  s.subject.vein = flag(subject, "vein", "subject.");
  s.subject.tattoo = flag(subject, "tattoo", "subject.");
  if (j.contains("rig")) {
    if (j.at("rig").is_string())
      s.rig = RigProfile::load(resolve(j.at("rig").get<std::string>()));
    else
      s.rig = RigProfile::fromJson(j.at("rig"), source + " rig");
  }
  s.lighting = text(j, "lighting", "capture-pair", "");
  if (s.lighting.find('=') == std::string::npos && std::filesystem::exists(resolve(s.lighting)) &&
      !std::filesystem::exists(s.lighting))
    s.lighting = resolve(s.lighting);  // a spectrum file beside the scene
  const nlohmann::json cam =
      object("camera", {"css", "white_level", "exposure_light", "full_well_electrons",
                        "read_noise_electrons", "gamma", "white_balance", "bit_depth", "vignetting",
                        "defocus_sigma_px", "specular_leak", "ao_strength", "format"});
  s.camera.css = text(cam, "css", "", "camera.");
  s.camera.whiteLevel = number(cam, "white_level", 0.01, 8, 0.8, "camera.");  // > 1: overexposed
  s.camera.exposureLight = text(cam, "exposure_light", "", "camera.");
  s.camera.fullWellElectrons = number(cam, "full_well_electrons", 10, 1e7, 20000, "camera.");
  s.camera.readNoiseElectrons = number(cam, "read_noise_electrons", 0, 1e4, 3, "camera.");
  auto triple = [&](const char* key, double lo, double hi, Vec3& into) {
    if (!cam.contains(key)) return;
    const auto& g = cam.at(key);
    if (!g.is_array() || g.size() != 3)
      fail(where(std::string("camera.") + key), " must be [r, g, b]");
    for (std::size_t c = 0; c < 3; ++c) {
      if (!g[c].is_number() || !(g[c].get<double>() >= lo && g[c].get<double>() <= hi))
        fail(where(std::string("camera.") + key), " entries must be numbers in ", lo, "..", hi);
      into[static_cast<int>(c)] = g[c].get<double>();
    }
  };
  // Gammas beyond 0.1..10 and gains beyond 1e-3..1e3 are no camera's; a gain of 1e300 would
  // write infinite pixels.
  triple("gamma", 0.1, 10, s.camera.gamma);
  triple("white_balance", 1e-3, 1e3, s.camera.whiteBalance);
  s.camera.bitDepth = static_cast<int>(integer(cam, "bit_depth", 8, 16, 16, "camera."));
  s.camera.vignetting = number(cam, "vignetting", 0, 10, 0.3, "camera.");
  s.camera.defocusSigmaPx = number(cam, "defocus_sigma_px", 0, 100, 1.5, "camera.");
  s.camera.specularLeak = number(cam, "specular_leak", 0, 1, 0.02, "camera.");
  s.camera.aoStrength = number(cam, "ao_strength", 0, 1, 0.5, "camera.");
  s.camera.format = text(cam, "format", "exr", "camera.");
  if (s.camera.format != "exr" && s.camera.format != "tiff" && s.camera.format != "png" &&
      s.camera.format != "jpg")
    fail(where("camera.format"), " = '", s.camera.format, "': expected exr, tiff, png or jpg");
  if (j.contains("effects")) {
    if (!j.at("effects").is_array()) fail(where("effects"), " must be an array of names");
    for (const auto& e : j.at("effects")) {
      if (!e.is_string()) fail(where("effects"), " must be an array of names");
      try {
        s.effects.insert(parseEffect(e.get<std::string>()));
      } catch (const Error& err) {
        fail(where("effects"), ": ", err.what());
      }
    }
  }
  const nlohmann::json render = object("render", {"method", "lut_bins"});
  s.renderMethod = text(render, "method", "lut", "render.");
  if (s.renderMethod != "lut" && s.renderMethod != "exact")
    fail(where("render.method"), " = '", s.renderMethod, "': expected lut or exact");
  if (render.contains("lut_bins")) {
    const auto& b = render.at("lut_bins");
    if (!b.is_array() || b.size() != 4) fail(where("render.lut_bins"), " must be 4 integers");
    for (std::size_t k = 0; k < 4; ++k) {
      if (!b[k].is_number_integer())
        fail(where("render.lut_bins"), " entries must be integers 2..512");
      s.renderLutBins[k] = static_cast<int>(jsonIntegerIn(b[k], where("render.lut_bins"), 2, 512));
    }
    double entries = 1;
    for (int bins : s.renderLutBins) entries *= bins;
    if (entries > 4e6) fail(where("render.lut_bins"), " = ", entries, " entries; at most 4e6");
  }
  s.noiseSeed = static_cast<std::uint64_t>(integer(j, "noise_seed", 0, 1L << 53, 1, ""));
  s.chartShot = flag(j, "chart_shot", "");
  if ((s.has(Effect::ColorChecker) || s.chartShot) && s.subject.kind.rfind("maps:", 0) != 0 &&
      (s.subject.width < 16 || s.subject.height < 16))
    fail(where("subject.size"), ": a ColorChecker needs at least 16 x 16 pixels");
  return s;
}

Scene Scene::load(const std::filesystem::path& path) {
  // The whole file must be one JSON value: text after it (a second object) is an error.
  const nlohmann::json j = readJsonFile(path);
  return interpretJson(path.string(),
                       [&] { return fromJson(j, path.string(), path.parent_path()); });
}

}  // namespace skin
