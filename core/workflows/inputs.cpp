#include "core/workflows/inputs.h"

#include "core/util/sha256.h"

namespace skin::workflows {

nlohmann::json hashedInputs(const std::vector<std::optional<std::string>>& paths) {
  nlohmann::json inputs = nlohmann::json::object();
  for (const auto& p : paths)
    if (p && !p->empty()) inputs[*p] = sha256File(*p);
  return inputs;
}

const SkinModel& modelFor(const SkinModel* given, const std::optional<std::string>& config,
                          std::optional<SkinModel>& own) {
  if (given) return *given;
  own.emplace(config ? SkinModelConfig::load(*config) : SkinModelConfig{});
  return *own;
}

const RigProfile& rigFor(const RigProfile* given, const std::optional<std::string>& file,
                         std::optional<RigProfile>& own) {
  if (given) return *given;
  own.emplace(file ? RigProfile::load(*file) : RigProfile{});
  return *own;
}

}  // namespace skin::workflows
