#pragma once
// What every workflow records about the files it read, so that a result names exactly what it
// was computed from (docs/formats.md, "Provenance").
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "core/rig/rig_profile.h"
#include "core/skin/skin_model.h"

namespace skin::workflows {

// {"path": "sha256", ...} for every named input; empty and absent paths are skipped, so optional
// inputs can be passed as they are. The files are hashed as they are now: call it right after
// reading them.
nlohmann::json hashedInputs(const std::vector<std::optional<std::string>>& paths);

// The model and rig a workflow runs with: the caller's already-loaded one (the GUI's session),
// else the one its file names, else the shipped default. `own` keeps a loaded one alive.
const SkinModel& modelFor(const SkinModel* given, const std::optional<std::string>& config,
                          std::optional<SkinModel>& own);
const RigProfile& rigFor(const RigProfile* given, const std::optional<std::string>& file,
                         std::optional<RigProfile>& own);

}  // namespace skin::workflows
