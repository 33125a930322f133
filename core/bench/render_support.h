#pragma once
// What the render bench cases share (render_cases.cpp, profile_cases.cpp).
#include <nlohmann/json.hpp>
#include <vector>

#include "core/io/image_io.h"
#include "core/io/map_bundle.h"
#include "core/render/render.h"

namespace skin::bench {

// ΔE00 median, p95 and max of `test` against `reference` (both linear sRGB) over the maps' skin.
nlohmann::json renderDeltaE(const Image& reference, const Image& test, const MapBundle& maps);

// The six LEDs' profile tables as a process makes them from nothing: the spectral profiles once,
// weighted for each LED (what profileTableFor does on a cold cache). `render` gives the white
// balance; its illuminant is ignored.
std::vector<ProfileTable> ledTablesFromNothing(const SkinModel& model, const RigProfile& rig,
                                               const RenderOptions& render);

}  // namespace skin::bench
