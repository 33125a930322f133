#include "core/sim/scene.h"

#include <fstream>
#include <set>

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

namespace {

// The scene's ranges, one copy for the reader and the checks (docs/formats.md "Scene file").
struct Range {
  double lo, hi;
  bool contains(double x) const { return x >= lo && x <= hi; }
};
constexpr Range kSize{1, 16384}, kSkinType{1, 6}, kSeed{0, 9007199254740992.0};  // 2^53
constexpr Range kWhiteLevel{0.01, 8};                                            // > 1: overexposed
constexpr Range kFullWell{10, 1e7}, kReadNoise{0, 1e4};
// Gammas beyond 0.1..10 and gains beyond 1e-3..1e3 are no camera's; a gain of 1e300 would write
// infinite pixels.
constexpr Range kGamma{0.1, 10}, kGain{1e-3, 1e3};
constexpr Range kBitDepth{8, 16}, kVignetting{0, 10}, kDefocus{0, 100}, kFraction{0, 1};
constexpr Range kLutBins{2, 512};
constexpr double kMaxLutEntries = 4e6;
const std::set<std::string> kFormats = {"exr", "tiff", "png", "jpg"};

template <class... Parts>
void checkRange(double x, Range r, const Parts&... field) {
  if (!r.contains(x)) fail(field..., " = ", x, " is outside ", r.lo, "..", r.hi);
}

// Reads typed values out of a scene's JSON; errors name `source` and the key.
class SceneReader {
 public:
  SceneReader(const nlohmann::json& j, const std::string& source, const std::filesystem::path& base)
      : j_(j), source_(source), base_(base) {}
  const nlohmann::json& root() const { return j_; }
  // Relative file names in a scene file are relative to the scene file's folder.
  std::string resolve(const std::string& name) const {
    const std::filesystem::path p(name);
    return base_.empty() || p.is_absolute() ? name : (base_ / p).string();
  }
  std::string where(const std::string& key) const { return source_ + ": '" + key + "'"; }
  const std::string& source() const { return source_; }
  double number(const nlohmann::json& obj, const char* key, Range r, double fallback,
                const std::string& path) const {
    if (!obj.contains(key)) return fallback;
    const auto& v = obj.at(key);
    if (!v.is_number()) fail(where(path + key), " must be a number");
    const double x = v.get<double>();
    if (!r.contains(x)) fail(where(path + key), " = ", x, " is outside ", r.lo, "..", r.hi);
    return x;
  }
  std::string text(const nlohmann::json& obj, const char* key, const std::string& fallback,
                   const std::string& path) const {
    if (!obj.contains(key)) return fallback;
    if (!obj.at(key).is_string()) fail(where(path + key), " must be a string");
    return obj.at(key).get<std::string>();
  }
  nlohmann::json object(const char* key, const std::set<std::string>& keys) const {
    if (!j_.contains(key)) return nlohmann::json::object();
    if (!j_.at(key).is_object()) fail(where(key), " must be an object");
    for (const auto& [k, v] : j_.at(key).items())
      if (!keys.count(k)) fail(where(std::string(key) + "." + k), " is not a ", key, " key");
    return j_.at(key);
  }
  long integer(const nlohmann::json& obj, const char* key, Range r, long fallback,
               const std::string& path) const {
    if (!obj.contains(key)) return fallback;
    const auto& v = obj.at(key);
    if (!v.is_number_integer()) fail(where(path + key), " must be an integer");
    return static_cast<long>(
        jsonIntegerIn(v, where(path + key), static_cast<long>(r.lo), static_cast<long>(r.hi)));
  }
  bool flag(const nlohmann::json& obj, const char* key, const std::string& path) const {
    if (!obj.contains(key)) return false;
    if (!obj.at(key).is_boolean()) fail(where(path + key), " must be true or false");
    return obj.at(key).get<bool>();
  }
  void triple(const nlohmann::json& obj, const char* key, Range r, Vec3& into) const {
    if (!obj.contains(key)) return;
    const auto& g = obj.at(key);
    if (!g.is_array() || g.size() != 3)
      fail(where(std::string("camera.") + key), " must be [r, g, b]");
    for (std::size_t c = 0; c < 3; ++c) {
      if (!g[c].is_number() || !r.contains(g[c].get<double>()))
        fail(where(std::string("camera.") + key), " entries must be numbers in ", r.lo, "..", r.hi);
      into[static_cast<int>(c)] = g[c].get<double>();
    }
  }

 private:
  const nlohmann::json& j_;
  const std::string& source_;
  const std::filesystem::path& base_;
};

void readSubject(const SceneReader& r, SubjectSpec& s) {
  const nlohmann::json subject =
      r.object("subject", {"kind", "size", "skin_type", "seed", "vein", "tattoo"});
  if (subject.contains("kind")) {
    s = parseSubject(r.text(subject, "kind", s.kind, "subject."));
    if (s.kind.rfind("maps:", 0) == 0) s.kind = "maps:" + r.resolve(s.kind.substr(5));
  }
  if (subject.contains("size")) {
    const auto& size = subject.at("size");
    if (!size.is_array() || size.size() != 2 || !size[0].is_number_integer() ||
        !size[1].is_number_integer())
      fail(r.where("subject.size"), " must be [width, height]");
    // jsonIntegerIn: get<int>() would wrap 4294967304 to 8.
    const auto lo = static_cast<long>(kSize.lo), hi = static_cast<long>(kSize.hi);
    s.width = static_cast<int>(jsonIntegerIn(size[0], r.where("subject.size[0]"), lo, hi));
    s.height = static_cast<int>(jsonIntegerIn(size[1], r.where("subject.size[1]"), lo, hi));
  }
  s.skinType = static_cast<int>(r.integer(subject, "skin_type", kSkinType, s.skinType, "subject."));
  s.seed = static_cast<std::uint64_t>(
      r.integer(subject, "seed", kSeed, static_cast<long>(s.seed), "subject."));
  s.vein = r.flag(subject, "vein", "subject.");
  s.tattoo = r.flag(subject, "tattoo", "subject.");
}

void readCamera(const SceneReader& r, SceneCamera& c) {
  const nlohmann::json cam = r.object(
      "camera", {"css", "white_level", "exposure_light", "full_well_electrons",
                 "read_noise_electrons", "gamma", "white_balance", "bit_depth", "vignetting",
                 "defocus_sigma_px", "specular_leak", "ao_strength", "format"});
  const std::string at = "camera.";
  c.css = r.text(cam, "css", c.css, at);
  c.whiteLevel = r.number(cam, "white_level", kWhiteLevel, c.whiteLevel, at);
  c.exposureLight = r.text(cam, "exposure_light", c.exposureLight, at);
  c.fullWellElectrons = r.number(cam, "full_well_electrons", kFullWell, c.fullWellElectrons, at);
  c.readNoiseElectrons =
      r.number(cam, "read_noise_electrons", kReadNoise, c.readNoiseElectrons, at);
  r.triple(cam, "gamma", kGamma, c.gamma);
  r.triple(cam, "white_balance", kGain, c.whiteBalance);
  c.bitDepth = static_cast<int>(r.integer(cam, "bit_depth", kBitDepth, c.bitDepth, at));
  c.vignetting = r.number(cam, "vignetting", kVignetting, c.vignetting, at);
  c.defocusSigmaPx = r.number(cam, "defocus_sigma_px", kDefocus, c.defocusSigmaPx, at);
  c.specularLeak = r.number(cam, "specular_leak", kFraction, c.specularLeak, at);
  c.aoStrength = r.number(cam, "ao_strength", kFraction, c.aoStrength, at);
  c.format = r.text(cam, "format", c.format, at);
  if (!kFormats.count(c.format))
    fail(r.where("camera.format"), " = '", c.format, "': expected exr, tiff, png or jpg");
}

void readEffects(const SceneReader& r, std::set<Effect>& effects) {
  const nlohmann::json& j = r.root();
  if (!j.contains("effects")) return;
  if (!j.at("effects").is_array()) fail(r.where("effects"), " must be an array of names");
  for (const auto& e : j.at("effects")) {
    if (!e.is_string()) fail(r.where("effects"), " must be an array of names");
    try {
      effects.insert(parseEffect(e.get<std::string>()));
    } catch (const Error& err) {
      fail(r.where("effects"), ": ", err.what());
    }
  }
}

void readRender(const SceneReader& r, Scene& s) {
  const nlohmann::json render = r.object("render", {"method", "lut_bins"});
  s.renderMethod = r.text(render, "method", s.renderMethod, "render.");
  if (s.renderMethod != "lut" && s.renderMethod != "exact")
    fail(r.where("render.method"), " = '", s.renderMethod, "': expected lut or exact");
  if (!render.contains("lut_bins")) return;
  const auto& b = render.at("lut_bins");
  if (!b.is_array() || b.size() != 4) fail(r.where("render.lut_bins"), " must be 4 integers");
  for (std::size_t k = 0; k < 4; ++k) {
    if (!b[k].is_number_integer())
      fail(r.where("render.lut_bins"), " entries must be integers 2..512");
    s.renderLutBins[k] = static_cast<int>(jsonIntegerIn(b[k], r.where("render.lut_bins"),
                                                        static_cast<long>(kLutBins.lo),
                                                        static_cast<long>(kLutBins.hi)));
  }
  double entries = 1;
  for (int bins : s.renderLutBins) entries *= bins;
  if (entries > kMaxLutEntries)
    fail(r.where("render.lut_bins"), " = ", entries, " entries; at most 4e6");
}

}  // namespace

void SubjectSpec::check() const {
  if (kind != "face" && kind != "patch" && kind.rfind("maps:", 0) != 0)
    fail("subject.kind = '", kind, "': expected face, patch or maps:FILE");
  checkRange(width, kSize, "subject.width");
  checkRange(height, kSize, "subject.height");
  checkRange(skinType, kSkinType, "subject.skin_type");
  checkRange(static_cast<double>(seed), kSeed, "subject.seed");
}

void SceneCamera::check() const {
  checkRange(whiteLevel, kWhiteLevel, "camera.white_level");
  checkRange(fullWellElectrons, kFullWell, "camera.full_well_electrons");
  checkRange(readNoiseElectrons, kReadNoise, "camera.read_noise_electrons");
  for (int c = 0; c < 3; ++c) {
    checkRange(gamma[c], kGamma, "camera.gamma[", c, "]");
    checkRange(whiteBalance[c], kGain, "camera.white_balance[", c, "]");
  }
  checkRange(bitDepth, kBitDepth, "camera.bit_depth");
  checkRange(vignetting, kVignetting, "camera.vignetting");
  checkRange(defocusSigmaPx, kDefocus, "camera.defocus_sigma_px");
  checkRange(specularLeak, kFraction, "camera.specular_leak");
  checkRange(aoStrength, kFraction, "camera.ao_strength");
  if (!kFormats.count(format))
    fail("camera.format = '", format, "': expected exr, tiff, png or jpg");
}

void Scene::check() const {
  subject.check();
  camera.check();
  if (renderMethod != "lut" && renderMethod != "exact")
    fail("render.method = '", renderMethod, "': expected lut or exact");
  double entries = 1;
  for (int bins : renderLutBins) {
    checkRange(bins, kLutBins, "render.lut_bins");
    entries *= bins;
  }
  if (entries > kMaxLutEntries) fail("render.lut_bins = ", entries, " entries; at most 4e6");
  checkRange(static_cast<double>(noiseSeed), kSeed, "noise_seed");
  if ((has(Effect::ColorChecker) || chartShot) && subject.kind.rfind("maps:", 0) != 0 &&
      (subject.width < 16 || subject.height < 16))
    fail("subject.size: a ColorChecker needs at least 16 x 16 pixels");
}

Scene Scene::fromJson(const nlohmann::json& j, const std::string& source,
                      const std::filesystem::path& base) {
  Scene s;  // absent keys keep the defaults of a default-constructed scene
  const SceneReader r(j, source, base);
  if (!j.is_object()) fail(source, ": a scene is a JSON object");
  static const std::set<std::string> known = {"version",  "subject",    "rig",
                                              "lighting", "camera",     "effects",
                                              "render",   "noise_seed", "chart_shot"};
  for (const auto& [k, v] : j.items())
    if (!known.count(k)) fail(r.where(k), " is not a scene key");
  if (j.contains("version") && j.at("version") != 1)
    fail(r.where("version"), " = ", j.at("version").dump(), ": this build reads version 1");
  readSubject(r, s.subject);
  if (j.contains("rig")) {
    if (j.at("rig").is_string())
      s.rig = RigProfile::load(r.resolve(j.at("rig").get<std::string>()));
    else
      s.rig = RigProfile::fromJson(j.at("rig"), source + " rig");
  }
  s.lighting = r.text(j, "lighting", s.lighting, "");
  if (s.lighting.find('=') == std::string::npos && std::filesystem::exists(r.resolve(s.lighting)) &&
      !std::filesystem::exists(s.lighting))
    s.lighting = r.resolve(s.lighting);  // a spectrum file beside the scene
  readCamera(r, s.camera);
  readEffects(r, s.effects);
  readRender(r, s);
  s.noiseSeed = static_cast<std::uint64_t>(
      r.integer(j, "noise_seed", kSeed, static_cast<long>(s.noiseSeed), ""));
  s.chartShot = r.flag(j, "chart_shot", "");
  if ((s.has(Effect::ColorChecker) || s.chartShot) && s.subject.kind.rfind("maps:", 0) != 0 &&
      (s.subject.width < 16 || s.subject.height < 16))
    fail(r.where("subject.size"), ": a ColorChecker needs at least 16 x 16 pixels");
  try {
    s.check();  // every value was read within its range: a failure here is a reader's bug
  } catch (const Error& e) {
    fail(source, ": ", e.what());
  }
  return s;
}

Scene Scene::load(const std::filesystem::path& path) {
  // The whole file must be one JSON value: text after it (a second object) is an error.
  const nlohmann::json j = readJsonFile(path);
  return interpretJson(path.string(),
                       [&] { return fromJson(j, path.string(), path.parent_path()); });
}

}  // namespace skin
