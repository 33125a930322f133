#include "core/workflows/fit_workflow.h"

#include <chrono>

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
                              const std::function<void(const std::string&)>& log) {
  if (file) {
    auto lut = std::make_shared<Lut>(Lut::load(*file));
    if (lut->condition != condition)
      fail(*file, ": LUT condition is '", lut->condition, "', this needs '", condition, "'");
    if (lut->hashes.value("model_config", "") != model.config().hash())
      fail(*file, ": the LUT was built for another model configuration");
    return {lut, {{"file", *file}, {"sha256", sha256File(*file)}}};
  }
  std::filesystem::path cached;
  auto lut = std::make_shared<Lut>(
      cachedLut(model, makeLutCondition(condition, rig, model.grid()), {}, ctx, log, &cached));
  return {lut, {{"file", cached.string()}, {"cached", true}}};
}

namespace {

std::unique_ptr<Image> imageIf(const std::optional<std::string>& path) {
  if (path && !path->empty()) return std::make_unique<Image>(readImage(*path));
  return nullptr;
}

}  // namespace

FitPhotographsResult fitPhotographs(const FitPhotographsOptions& o, const JobContext& ctx) {
  o.check();  // before images are read and a LUT is built for nothing
  std::optional<SkinModel> ownModel;
  const SkinModel& model = modelFor(o.model, o.config, ownModel);
  std::optional<RigProfile> ownRig;
  const RigProfile& rig = rigFor(o.rig, o.rigFile, ownRig);

  FitOptions fo = o.fit;
  const bool joint = fo.mode == FitMode::Joint;
  if (fo.method == FitMethod::Nn) {
    if (!fo.network) fo.network = std::make_shared<const NnCascade>(NnCascade::load(*o.network));
    requireNetworkFor(fo, model, rig);  // before a LUT is built for nothing
  }
  const Image broadband = readImage(o.broadband);
  const auto blueMix = joint ? imageIf(o.blueMix) : nullptr;
  const auto mask = imageIf(o.mask);

  FitPhotographsResult r;
  const std::string condition = requiredLutCondition(fo);
  const JobContext lutCtx = ctx.sub(0.0, 0.3, "LUT");
  const LutWithSource lut = !o.lutFile && o.lutProvider
                                ? o.lutProvider(condition, lutCtx)
                                : lutForCondition(o.lutFile, model, rig, condition, lutCtx, o.log);
  r.lutSource = lut.source;

  const auto searchStart = std::chrono::steady_clock::now();
  const JobContext searchCtx = ctx.sub(0.3, 0.4, "search tree");
  if (!fo.prepared)
    fo.prepared = o.searchProvider ? o.searchProvider(lut.lut, fo, searchCtx)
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
  if (o.output) writeMapBundle(*o.output, fit.maps);
  r.maps = std::move(fit.maps);
  r.stats = fit.stats;
  r.pixels = broadband.pixelCount();
  return r;
}

}  // namespace skin::workflows
