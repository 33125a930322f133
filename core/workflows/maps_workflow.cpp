#include "core/workflows/maps_workflow.h"

#include <filesystem>

#include "core/util/error.h"
#include "core/util/sha256.h"
#include "core/workflows/inputs.h"

namespace skin::workflows {

SkinModelConfig bundleModelConfig(const MapBundle& maps, const std::string& path) {
  return maps.metadata.contains("model_config")
             ? SkinModelConfig::fromJson(maps.metadata["model_config"], path + " (model_config)")
             : SkinModelConfig{};
}

void EditMapsOptions::check() const {
  if (input.empty()) fail("edit: no input bundle");
  if (output.empty()) fail("edit: no output file");
  strengths.check();
}

void writeEditedMaps(MapBundle maps, const std::string& source, const std::string& output) {
  std::error_code ec;
  if (!source.empty() && std::filesystem::is_regular_file(source, ec))
    maps.metadata["edited_from"] = {{source, sha256File(source)}};
  writeMapBundle(output, maps);
}

MapBundle editMapBundle(const EditMapsOptions& o) {
  o.check();
  const MapBundle maps = readMapBundle(o.input);
  MapBundle out = editMaps(maps, o.strengths, bundleModelConfig(maps, o.input));
  writeEditedMaps(out, o.input, o.output);
  return out;
}

void ReconstructOptions::check() const {
  if (light.empty()) fail("reconstruct: no light given");
  if (!maps && mapsFile.empty()) fail("reconstruct: no map bundle given");
}

Reconstruction reconstruct(const ReconstructOptions& o, const JobContext& ctx) {
  o.check();
  std::optional<MapBundle> read;
  if (!o.maps) read = readMapBundle(o.mapsFile);
  const MapBundle& maps = o.maps ? *o.maps : *read;
  std::optional<SkinModel> ownModel;
  if (!o.model) ownModel.emplace(bundleModelConfig(maps, o.mapsFile));
  const SkinModel& model = o.model ? *o.model : *ownModel;
  std::optional<RigProfile> ownRig;
  const RigProfile& rig = rigFor(o.rig, o.rigFile, ownRig);
  const Spectrum light = resolveLight(o.light, rig, model.grid());
  Reconstruction r;
  r.linear = reconstructAlbedo(model, maps, light, rig.cat, ctx);
  r.light = light.name;
  r.metadata = {{"format", "skinstudio-reconstruction"}, {"version", 1}, {"light", light.name}};
  if (!o.mapsFile.empty()) r.metadata["maps_sha256"] = sha256File(o.mapsFile);
  return r;
}

void CompareOptions::check() const {
  if (a.empty() || b.empty()) fail("compare: two images are needed");
}

namespace {

InputEncoding encodingOf(const std::optional<InputEncoding>& e, const std::string& path) {
  if (e) return *e;
  std::string ext = std::filesystem::path(path).extension().string();
  for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return ext == ".exr" ? InputEncoding::Linear : InputEncoding::Srgb;
}

}  // namespace

Comparison compareFiles(const CompareOptions& o) {
  o.check();
  const Image ia = readImage(o.a), ib = readImage(o.b);
  std::optional<Image> mask;
  if (o.mask) mask = readImage(*o.mask);
  Comparison c;
  c.stats = compareImages(ia, encodingOf(o.encodingA, o.a), ib, encodingOf(o.encodingB, o.b),
                          mask ? &*mask : nullptr, o.deltaEOutput ? &c.deltaE : nullptr);
  if (o.deltaEOutput) {
    Image out;
    out.width = ia.width;
    out.height = ia.height;
    out.channels = 1;
    out.channelNames = {"dE00"};
    out.pixels = c.deltaE;
    writeImage(*o.deltaEOutput, out);
  }
  return c;
}

}  // namespace skin::workflows
