#pragma once
// The render workflow (paper §7.1, docs/rendering.md), once for the CLI's `render` and the GUI's
// Render workspace: parameter maps + geometry + lights → one render per illuminant (side by side
// when several), with the provenance record a written image carries.
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/io/image_io.h"
#include "core/io/map_bundle.h"
#include "core/jobs/job.h"
#include "core/render/render.h"
#include "core/rig/rig_profile.h"
#include "core/skin/skin_model.h"

namespace skin::workflows {

struct RenderWorkflowOptions {
  // The maps: in memory (the GUI's session), else read from `mapsPath`; a non-empty mapsPath is
  // recorded with its SHA-256 either way.
  std::shared_ptr<const MapBundle> maps;
  std::string mapsPath;
  // The model: given, else the one the bundle records (the defaults when it records none).
  const SkinModel* model = nullptr;
  // Geometry, at most one: a height map (mm, first channel, the maps' size) or an OBJ mesh with
  // UVs over the maps, rendered through a camera that frames it.
  std::string heightPath, meshPath;
  double meshUnitMm = 1;  // the mesh file's unit in mm
  double viewYawDeg = 0, viewPitchDeg = 0;
  int viewWidth = 1024, viewHeight = 1024;
  // The lights' colours, one render each; {"leds"}: the sphere's six LEDs (kLedNames), the
  // paper's Fig. 1 row.
  std::vector<std::string> illuminants = {RenderOptions{}.illuminant};
  RenderOptions render;  // everything else; render.illuminant is set per render
  // Per illuminant (parallel to `illuminants` after "leds" expands; empty: none), an earlier
  // render's diffuse layer to reuse (RenderOptions::reuseDiffuse): each light has its own.
  // A null entry renders that light's diffuse. render.reuseDiffuse: for a single light only.
  std::vector<std::shared_ptr<const std::vector<float>>> reuseDiffuse;

  // Throws skin::Error naming the field and its value: no illuminant, both geometries, a mesh
  // unit that is not a positive number, view angles that are not finite, a view size outside
  // 16..8192, no maps, a reuseDiffuse list that is neither empty nor one per illuminant,
  // render.reuseDiffuse with several illuminants or beside reuseDiffuse, and
  // RenderOptions::check().
  void check() const;
};

struct RenderedLight {
  std::string illuminant;
  Image image;          // linear sRGB (+ layers)
  nlohmann::json info;  // RenderResult::info with its counters
  // RenderResult::diffuseLayer: for a later render of this light that changes only specular.
  std::shared_ptr<const std::vector<float>> diffuseLayer;
};

struct RenderWorkflowResult {
  std::vector<RenderedLight> renders;
  Image image;  // the one render, or the renders side by side (a 4-pixel black gap)
  // What a written image records: format, version, inputs_sha256, model_config, rig, and
  // reproducibleRendersJson() as renders.
  nlohmann::json metadata;
  double seconds = 0;                  // the renders' own time
  nlohmann::json rendersJson() const;  // [info, ...]
  // rendersJson() without times, profile sources and built-node counts: the same for the same
  // inputs in every run.
  nlohmann::json reproducibleRendersJson() const;
};

// Throws skin::Error naming the file or value at fault; skin::Cancelled when ctx is cancelled.
RenderWorkflowResult renderWorkflow(const RigProfile& rig, const RenderWorkflowOptions& options,
                                    const JobContext& ctx = {});

// Images of the same height side by side with a `gap` of black pixels.
Image montage(const std::vector<Image>& images, int gap = 4);

}  // namespace skin::workflows
