#pragma once
// What the fitting bench cases share: the smooth synthetic subject and the accuracy measures.
#include <nlohmann/json.hpp>

#include "core/io/map_bundle.h"
#include "core/skin/skin_model.h"
#include "core/spectral/spectrum.h"

namespace skin::bench {

// A smooth w × w subject over the whole parameter box (Cm 0.002–0.3, βm 0.1–0.9, Ch 0.003–0.25,
// Che 0.05–0.55), deterministic.
MapBundle subject(int w);
// Mean absolute error per parameter: {"Cm_mae", "betam_mae", "Ch_mae", "Che_mae"}.
nlohmann::json parameterErrors(const MapBundle& fit, const MapBundle& truth);
// CIEDE2000 between the albedo reconstructed from the fitted and the true maps under `light`.
nlohmann::json reconstructionError(const SkinModel& model, const MapBundle& fit,
                                   const MapBundle& truth, const Spectrum& light);

}  // namespace skin::bench
