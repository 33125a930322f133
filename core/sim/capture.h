#pragma once
// The rig's two shots of known parameter maps, rendered spectrally per pixel (reflectance ×
// LED-mix spectrum × camera sensitivity, on the working grid): ground truth for the fitting
// tests and bench, and the core of the capture simulator. No effect (noise, blur, ...) is applied.
#include "core/io/image_io.h"
#include "core/io/map_bundle.h"
#include "core/jobs/job.h"
#include "core/rig/rig_profile.h"
#include "core/skin/skin_model.h"

namespace skin {

struct CapturePair {
  Image broadband;  // linear camera RGB, perfect white's green = whiteLevel
  Image blueMix;    // δ × broadband + blue LED, same normalisation
};

// Masked-out pixels (mask < 0.5) are rendered black.
CapturePair renderCapturePair(const SkinModel& model, const RigProfile& rig, const MapBundle& maps,
                              double whiteLevel = 0.8, const JobContext& ctx = {});

}  // namespace skin
