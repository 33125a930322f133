// The in-process cache of profile tables and the XYZ weights they are built for.
#include <mutex>

#include "core/maps/maps_ops.h"
#include "core/maps/pixels.h"
#include "core/render/render.h"
#include "core/util/json_io.h"
#include "core/util/sha256.h"

namespace skin {

std::shared_ptr<const ProfileTable> profileTableFor(
    const SkinModel& model, const Eigen::Matrix<double, 3, Eigen::Dynamic>& weights,
    const ProfileTableOptions& o, const JobContext& ctx, bool* built) {
  // Keyed by everything the table depends on: the model, the weights and the options.
  nlohmann::json key = {{"model", model.config().hash()},
                        {"bins", o.bins},
                        {"shells", o.shells},
                        {"inner", o.innerMm},
                        {"reach", o.reachMm},
                        {"q", o.qSamples},
                        {"sigmas", o.gaussianSigmasMm}};
  std::string bytes(reinterpret_cast<const char*>(weights.data()),
                    static_cast<std::size_t>(weights.size()) * sizeof(double));
  const std::string id = sha256Hex(jsonText(key) + bytes);
  static std::mutex mutex;
  static std::vector<std::pair<std::string, std::shared_ptr<const ProfileTable>>> cache;
  {
    std::lock_guard lock(mutex);
    for (const auto& [k, t] : cache)
      if (k == id) {
        if (built) *built = false;
        return t;
      }
  }
  auto table = std::make_shared<const ProfileTable>(ProfileTable::build(model, weights, o, ctx));
  std::lock_guard lock(mutex);
  cache.emplace_back(id, table);
  if (cache.size() > 8) cache.erase(cache.begin());
  if (built) *built = true;
  return table;
}

Eigen::Matrix<double, 3, Eigen::Dynamic> renderWeights(const SkinModel& model,
                                                       const RigProfile& rig,
                                                       const RenderOptions& o,
                                                       const std::string& spectrum) {
  return xyzWeights(model,
                    resolveLight(spectrum.empty() ? o.illuminant : spectrum, rig, model.grid()));
}

}  // namespace skin
