#include "core/workflows/inputs.h"

#include "core/util/sha256.h"

namespace skin::workflows {

nlohmann::json hashedInputs(const std::vector<std::optional<std::string>>& paths) {
  nlohmann::json inputs = nlohmann::json::object();
  for (const auto& p : paths)
    if (p && !p->empty()) inputs[*p] = sha256File(*p);
  return inputs;
}

}  // namespace skin::workflows
