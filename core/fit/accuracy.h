#pragma once
// How well a fit recovers known maps: a smooth synthetic subject over the whole parameter box and
// the error measures that the bench and the Fit workspace's preset measurement both report.
#include <nlohmann/json.hpp>

#include "core/io/map_bundle.h"
#include "core/skin/skin_model.h"
#include "core/spectral/spectrum.h"

namespace skin {

// A smooth w × w subject over the whole parameter box (Cm 0.002–0.3, βm 0.1–0.9, Ch 0.003–0.25,
// Che 0.05–0.55), deterministic.
MapBundle syntheticFitSubject(int w);
// Mean absolute error per parameter: {"Cm_mae", "betam_mae", "Ch_mae", "Che_mae"}.
nlohmann::json parameterErrors(const MapBundle& fit, const MapBundle& truth);
// CIEDE2000 between the albedo reconstructed from the fitted and the true maps under `light`:
// {"median", "p95", "max"}.
nlohmann::json reconstructionError(const SkinModel& model, const MapBundle& fit,
                                   const MapBundle& truth, const Spectrum& light);

}  // namespace skin
