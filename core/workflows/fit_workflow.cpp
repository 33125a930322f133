#include "core/workflows/fit_workflow.h"

#include <chrono>
#include <cmath>

#include "core/io/image_io.h"
#include "core/util/error.h"
#include "core/util/sha256.h"
#include "core/workflows/inputs.h"

namespace skin::workflows {

void FitPhotographsOptions::check() const {
  fit.check();
  if (broadband.empty()) fail("fit: no broadband shot given");
  if (fit.mode == FitMode::Joint && (!blueMix || blueMix->empty()))
    fail("fit: mode joint needs the broadband+blue shot (blue-mix), or use mode broadband");
  const bool hasNetwork = network && !network->empty();
  if (fit.method == FitMethod::Nn && !hasNetwork && !fit.network)
    fail("fit: method nn needs a trained model (skinstudio nn train)");
  if (fit.method != FitMethod::Nn && hasNetwork)
    fail("fit: the model ", *network, " is for method nn, not ", fitMethodName(fit.method));
}

LutWithSource lutForCondition(const std::optional<std::string>& file, const SkinModel& model,
                              const RigProfile& rig, const std::string& condition,
                              const JobContext& ctx,
                              const std::function<void(const std::string&)>& log,
                              const std::array<int, 4>& bins) {
  if (file) {
    auto lut = std::make_shared<Lut>(Lut::load(*file));
    if (lut->condition != condition)
      fail(*file, ": LUT condition is '", lut->condition, "', this needs '", condition, "'");
    if (lut->hashes.value("model_config", "") != model.config().hash())
      fail(*file, ": the LUT was built for another model configuration");
    return {lut, {{"file", *file}, {"sha256", sha256File(*file)}}};
  }
  std::filesystem::path cached;
  LutBuildOptions build;
  build.bins = bins;
  auto lut = std::make_shared<Lut>(
      cachedLut(model, makeLutCondition(condition, rig, model.grid()), build, ctx, log, &cached));
  return {lut, {{"file", cached.string()}, {"cached", true}}};
}

namespace {

std::unique_ptr<Image> imageIf(const std::optional<std::string>& path) {
  if (path && !path->empty()) return std::make_unique<Image>(readImage(*path));
  return nullptr;
}

nlohmann::json setting(nlohmann::json value, const std::string& source) {
  return {{"value", std::move(value)}, {"source", source}};
}

nlohmann::json rigValue(const RigProfile& rig, const std::optional<std::string>& file) {
  nlohmann::json v = {{"name", rig.name},
                      {"sha256", rig.hash()},
                      {"gamma", {rig.gamma[0], rig.gamma[1], rig.gamma[2]}}};
  if (file) v["file"] = *file;
  return v;
}

// The fit's settings as they are settled: each the caller's choice, else the shots' metadata's,
// else the default; contradictions and the metadata's notes told once, before the fit runs.
struct Settling {
  const FitPhotographsOptions& o;
  FitPhotographsResult& r;

  void warn(const std::string& message) {
    r.warnings.push_back(message);
    if (o.warn) o.warn(message);
  }
  void conflict(const char* option, const std::string& chosen, const std::string& metadata,
                const std::string& source) {
    warn(SettingConflict{option, chosen, metadata, source}.message(o.optionPrefix));
  }

  // The rig: a chosen one (rigFile, or `rig` when chosen), else the metadata's, else `rig` or the
  // shipped default. Returns whether it is the metadata's and not the one the caller's providers
  // serve (`rig`, or the shipped default).
  bool rig(const ShotMetadata& meta, const RigProfile*& used, std::optional<RigProfile>& own) {
    const bool chosen = o.chosen.rig || (o.rigFile && !o.rigFile->empty());
    if (chosen || !meta.rig) {
      used = &rigFor(o.rig, o.rigFile, own);
      const std::string source = chosen ? o.chosenSource : "default";
      r.settings["rig"] = setting(rigValue(*used, o.rig ? std::nullopt : o.rigFile), source);
      if (chosen && meta.rig && meta.rig->value.hash() != used->hash())
        conflict("rig", o.rigFile ? *o.rigFile : concat("'", used->name, "'"),
                 concat("rig '", meta.rig->value.name, "' (sha256 ",
                        meta.rig->value.hash().substr(0, 12), ")"),
                 meta.rig->source);
      return false;
    }
    r.settings["rig"] = setting(rigValue(meta.rig->value, std::nullopt), meta.rig->source);
    if (meta.rig->value.hash() == (o.rig ? *o.rig : RigProfile{}).hash()) {
      used =
          &rigFor(o.rig, std::nullopt, own);  // the same profile: the caller's providers serve it
      return false;
    }
    own = meta.rig->value;
    used = &*own;
    return true;
  }

  void pixels(const ShotMetadata& meta, PixelOptions& p) {
    const bool whiteChosen = o.chosen.whiteLevel, encodingChosen = o.chosen.encoding;
    if (meta.whiteLevel && !whiteChosen) p.whiteLevel = meta.whiteLevel->value;
    if (meta.encoding && !encodingChosen) p.encoding = meta.encoding->value;
    r.settings["white_level"] = setting(p.whiteLevel, whiteChosen       ? o.chosenSource
                                                      : meta.whiteLevel ? meta.whiteLevel->source
                                                                        : std::string("default"));
    r.settings["input_encoding"] = setting(std::string(inputEncodingName(p.encoding)),
                                           encodingChosen  ? o.chosenSource
                                           : meta.encoding ? meta.encoding->source
                                                           : std::string("default"));
    if (whiteChosen && meta.whiteLevel) {
      const double a = p.whiteLevel, b = meta.whiteLevel->value;
      if (std::abs(a - b) > 1e-9 * std::max(std::abs(a), std::abs(b)))
        conflict("white-level", concat(a), concat(b), meta.whiteLevel->source);
    }
    if (encodingChosen && meta.encoding && meta.encoding->value != p.encoding)
      conflict("input-encoding", std::string(inputEncodingName(p.encoding)),
               std::string(inputEncodingName(meta.encoding->value)), meta.encoding->source);
    for (const std::string& note : meta.notes) warn(note);
  }
};

}  // namespace

FitPhotographsResult fitPhotographs(const FitPhotographsOptions& o, const JobContext& ctx) {
  o.check();  // before images are read and a LUT is built for nothing
  FitPhotographsResult r;
  Settling settle{o, r};
  ShotMetadata meta = o.useShotMetadata ? readShotMetadata(o.broadband) : ShotMetadata{};
  std::optional<SkinModel> ownModel;
  const SkinModel& model = modelFor(o.model, o.config, ownModel);
  std::optional<RigProfile> ownRig;
  const RigProfile* rigUsed = nullptr;
  const bool metadataRig = settle.rig(meta, rigUsed, ownRig);
  const RigProfile& rig = *rigUsed;

  FitOptions fo = o.fit;
  const bool joint = fo.mode == FitMode::Joint;
  if (fo.method == FitMethod::Nn) {
    if (!fo.network) fo.network = std::make_shared<const NnCascade>(NnCascade::load(*o.network));
    requireNetworkFor(fo, model, rig);  // before a LUT is built for nothing
  }
  const Image broadband = readImage(o.broadband);
  const auto blueMix = joint ? imageIf(o.blueMix) : nullptr;
  const auto mask = imageIf(o.mask);
  if (o.useShotMetadata && (!meta.whiteLevel || !meta.encoding)) {
    const ShotMetadata header = headerShotMetadata(broadband, o.broadband);
    if (!meta.whiteLevel) meta.whiteLevel = header.whiteLevel;
    if (!meta.encoding) meta.encoding = header.encoding;
  }
  settle.pixels(meta, fo.pixels);

  const std::string condition = requiredLutCondition(fo);
  const JobContext lutCtx = ctx.sub(0.0, 0.3, "LUT");
  // The caller's providers serve its rig, not the one the shots' metadata named.
  const LutWithSource lut = !o.lutFile && o.lutProvider && !metadataRig
                                ? o.lutProvider(condition, lutCtx)
                                : lutForCondition(o.lutFile, model, rig, condition, lutCtx, o.log,
                                                  defaultLutBins(fo.method));
  r.lutSource = lut.source;

  const auto searchStart = std::chrono::steady_clock::now();
  const JobContext searchCtx = ctx.sub(0.3, 0.4, "search tree");
  if (!fo.prepared)
    fo.prepared = o.searchProvider && !metadataRig
                      ? o.searchProvider(lut.lut, fo, searchCtx)
                      : cachedLutSearch(*lut.lut, fo, searchCtx, o.log);
  r.searchSeconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - searchStart).count();
  r.searchTree = fo.prepared->search && fo.search == SearchMethod::KdTree;
  r.searchTreeFromCache = fo.prepared->treeFromCache;

  FitResult fit = fitImages(model, rig, *lut.lut, broadband, blueMix.get(), mask.get(), fo,
                            ctx.sub(0.4, 1.0, "fitting"));
  fit.maps.metadata["inputs_sha256"] =
      hashedInputs({o.broadband, joint ? o.blueMix : std::nullopt, o.mask,
                    fo.method == FitMethod::Nn ? o.network : std::nullopt});
  if (!lut.source.is_null()) fit.maps.metadata["lut"]["source"] = lut.source;
  if (!o.preset.empty()) fit.maps.metadata["preset"] = o.preset;
  fit.maps.metadata["settings"] = r.settings;
  if (o.output) writeMapBundle(*o.output, fit.maps);
  r.maps = std::move(fit.maps);
  r.stats = fit.stats;
  r.pixels = broadband.pixelCount();
  return r;
}

}  // namespace skin::workflows
