#pragma once
// The workflows on parameter-map bundles (paper §7 and Fig. 7/18): physiological edits,
// reconstruction of the albedo under a light, and the CIEDE2000 comparison of two images; the
// CLI's edit, reconstruct and compare and the Compare workspace run them.
#include <optional>
#include <string>
#include <vector>

#include "core/io/image_io.h"
#include "core/io/map_bundle.h"
#include "core/jobs/job.h"
#include "core/maps/maps_ops.h"
#include "core/rig/rig_profile.h"
#include "core/skin/skin_model.h"

namespace skin::workflows {

// The model configuration a bundle was computed with (the defaults when it records none); `path`
// names the bundle in errors.
SkinModelConfig bundleModelConfig(const MapBundle& maps, const std::string& path);

struct EditMapsOptions {
  std::string input;   // the bundle to edit
  std::string output;  // the edited bundle (never the input: the front ends check)
  EditStrengths strengths;
  void check() const;  // input and output named, strengths.check()
};
// Reads the bundle, edits it with the model configuration it records, and writes it with its
// source (writeEditedMaps).
MapBundle editMapBundle(const EditMapsOptions& options);
// Writes edited maps with where they came from: edited_from {source: sha256} when `source` is a
// file (the bundle the first edit was applied to).
void writeEditedMaps(MapBundle maps, const std::string& source, const std::string& output);

struct ReconstructOptions {
  std::string light;     // W27 … Blue, d65-metamer, or an illuminant name or file (resolveLight)
  std::string mapsFile;  // the bundle, read unless `maps` is given
  const MapBundle* maps = nullptr;     // already loaded (owned by the caller)
  std::optional<std::string> rigFile;  // rig profile; none: the shipped default
  const RigProfile* rig = nullptr;     // already loaded, instead of rigFile
  const SkinModel* model = nullptr;    // the model; none: the bundle's model configuration
  void check() const;                  // a light, and a bundle
};
struct Reconstruction {
  Image linear;  // linear sRGB, D65-referred (reconstructAlbedo)
  std::string light;
  // What a written reconstruction records: format, version, light, maps_sha256 (of mapsFile).
  nlohmann::json metadata;
};
Reconstruction reconstruct(const ReconstructOptions& options, const JobContext& ctx = {});

struct CompareOptions {
  std::string a, b;
  // The images' encodings; none: linear for EXR, sRGB for other files.
  std::optional<InputEncoding> encodingA, encodingB;
  std::optional<std::string> mask;          // pixels below 0.5 are excluded
  std::optional<std::string> deltaEOutput;  // the per-pixel ΔE00 map (EXR) to write
  void check() const;                       // two images named
};
struct Comparison {
  CompareStats stats;
  std::vector<float> deltaE;  // per pixel, when deltaEOutput was asked for
};
Comparison compareFiles(const CompareOptions& options);

}  // namespace skin::workflows
