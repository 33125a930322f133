#pragma once
// What every workflow records about the files it read, so that a result names exactly what it
// was computed from (docs/formats.md, "Provenance").
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

namespace skin::workflows {

// {"path": "sha256", ...} for every named input; empty and absent paths are skipped, so optional
// inputs can be passed as they are. The files are hashed as they are now: call it right after
// reading them.
nlohmann::json hashedInputs(const std::vector<std::optional<std::string>>& paths);

}  // namespace skin::workflows
