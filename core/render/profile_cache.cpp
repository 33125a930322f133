// The caches of profile tables (in this process and on disk) and the XYZ weights they are built
// for. A table depends on the model, the wavelength grid, its options and the light's weights;
// its spectral profiles on all but the light and the Gaussian widths.
#include <chrono>
#include <mutex>

#include "core/maps/maps_ops.h"
#include "core/maps/pixels.h"
#include "core/render/profile_store.h"
#include "core/render/render.h"
#include "core/render/spectral_profiles.h"
#include "core/util/json_io.h"
#include "core/util/sha256.h"

namespace skin {

namespace {

// A few recent entries of one kind, shared by every render in the process.
template <class T>
class RecentCache {
 public:
  explicit RecentCache(std::size_t capacity) : capacity_(capacity) {}
  std::shared_ptr<const T> find(const std::string& key) {
    std::lock_guard lock(mutex_);
    for (const auto& [k, v] : entries_)
      if (k == key) return v;
    return nullptr;
  }
  void put(const std::string& key, std::shared_ptr<const T> value) {
    std::lock_guard lock(mutex_);
    entries_.emplace_back(key, std::move(value));
    if (entries_.size() > capacity_) entries_.erase(entries_.begin());
  }

 private:
  std::size_t capacity_;
  std::mutex mutex_;
  std::vector<std::pair<std::string, std::shared_ptr<const T>>> entries_;
};

std::string spectralKey(const SkinModel& model, const ProfileTableOptions& o) {
  ProfileTableOptions s = o;
  s.gaussianSigmasMm = {1};  // the widths only matter to the per-light fit
  return sha256Hex(jsonText({{"model", model.config().hash()},
                             {"grid", model.grid().toString()},
                             {"options", s.key()},
                             {"version", kProfileCacheVersion}}));
}

std::string tableKey(const SkinModel& model, const Eigen::Matrix<double, 3, Eigen::Dynamic>& w,
                     const ProfileTableOptions& o) {
  const std::string bytes(reinterpret_cast<const char*>(w.data()),
                          static_cast<std::size_t>(w.size()) * sizeof(double));
  return sha256Hex(jsonText({{"model", model.config().hash()},
                             {"grid", model.grid().toString()},
                             {"options", o.key()},
                             {"weights", sha256Hex(bytes)},
                             {"version", kProfileCacheVersion}}));
}

std::filesystem::path cacheFile(const std::string& kind, const std::string& key) {
  return profileCacheDirectory() / (kind + "-" + key.substr(0, 24) + ".skinprof");
}

// A cache file that cannot be written (a read-only cache folder) costs the next run the build,
// nothing else: the render goes on.
void storeQuietly(const std::string& kind, const std::string& key,
                  const std::vector<std::span<const double>>& arrays) {
  try {
    std::error_code ec;
    std::filesystem::create_directories(profileCacheDirectory(), ec);
    writeProfileCache(cacheFile(kind, key), kind, key, arrays);
  } catch (const Error&) {
  }
}

std::shared_ptr<const SpectralProfiles> loadSpectral(const SkinModel& model,
                                                     const ProfileTableOptions& o,
                                                     const std::string& key) {
  const std::size_t nodes = LutAxes::uniform(model.config(), o.bins).entries();
  const std::size_t n = model.grid().size(), shells = static_cast<std::size_t>(o.shells);
  try {
    auto a = readProfileCache(cacheFile("spectral", key), "spectral", key,
                              {nodes * n * shells, nodes * n});
    return std::make_shared<const SpectralProfiles>(
        SpectralProfiles::fromData(nodes, n, shells, std::move(a[0]), std::move(a[1])));
  } catch (const Error&) {
    return nullptr;  // absent, stale or corrupt: computed again and rewritten
  }
}

std::shared_ptr<const ProfileTable> loadTable(const SkinModel& model, const ProfileTableOptions& o,
                                              const std::string& key) {
  const std::size_t nodes = LutAxes::uniform(model.config(), o.bins).entries();
  const std::size_t shells = static_cast<std::size_t>(o.shells), gs = o.gaussianSigmasMm.size();
  try {
    auto a = readProfileCache(cacheFile("table", key), "table", key,
                              {nodes * 3 * shells, nodes * 3 * gs, nodes * 9});
    std::vector<ProfileTable::NodeStats> stats(nodes);
    for (std::size_t i = 0; i < nodes; ++i)
      for (std::size_t c = 0; c < 3; ++c) {
        stats[i].integrated[c] = a[2][i * 9 + c];
        stats[i].albedo[c] = a[2][i * 9 + 3 + c];
        stats[i].fitError[c] = a[2][i * 9 + 6 + c];
      }
    return std::make_shared<const ProfileTable>(
        ProfileTable::fromData(model, o, std::vector<float>(a[0].begin(), a[0].end()),
                               std::vector<float>(a[1].begin(), a[1].end()), std::move(stats)));
  } catch (const Error&) {
    return nullptr;
  }
}

void storeTable(const ProfileTable& t, const std::string& key) {
  const std::vector<double> shapes(t.shapeData().begin(), t.shapeData().end());
  const std::vector<double> gaussians(t.gaussianData().begin(), t.gaussianData().end());
  std::vector<double> stats;
  for (const auto& s : t.stats()) {
    stats.insert(stats.end(), s.integrated.begin(), s.integrated.end());
    stats.insert(stats.end(), s.albedo.begin(), s.albedo.end());
    stats.insert(stats.end(), s.fitError.begin(), s.fitError.end());
  }
  storeQuietly("table", key, {shapes, gaussians, stats});
}

RecentCache<ProfileTable>& tables() {
  static RecentCache<ProfileTable> cache(16);
  return cache;
}

RecentCache<SpectralProfiles>& spectra() {
  static RecentCache<SpectralProfiles> cache(4);
  return cache;
}

}  // namespace

std::string_view profileSourceName(ProfileSource s) {
  switch (s) {
    case ProfileSource::Memory:
      return "memory";
    case ProfileSource::Disk:
      return "disk";
    case ProfileSource::Weighted:
      return "weighted";
    case ProfileSource::Built:
      return "built";
  }
  return "built";
}

std::shared_ptr<const ProfileTable> profileTableFor(
    const SkinModel& model, const Eigen::Matrix<double, 3, Eigen::Dynamic>& weights,
    const ProfileTableOptions& o, const JobContext& ctx, bool* built, ProfileLookup* lookup) {
  o.check();
  const ProfileCaching& caching = o.caching;
  const auto start = std::chrono::steady_clock::now();
  ProfileLookup info;
  auto finish = [&](std::shared_ptr<const ProfileTable> t, ProfileSource source) {
    info.source = source;
    info.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    if (built) *built = source == ProfileSource::Weighted || source == ProfileSource::Built;
    if (lookup) *lookup = info;
    return t;
  };
  const std::string key = tableKey(model, weights, o);
  if (caching.memory)
    if (auto t = tables().find(key)) return finish(t, ProfileSource::Memory);
  if (caching.disk)
    if (auto t = loadTable(model, o, key)) {
      if (caching.memory) tables().put(key, t);
      return finish(t, ProfileSource::Disk);
    }
  std::shared_ptr<const ProfileTable> table;
  ProfileSource source = ProfileSource::Built;
  if (o.method == ProfileMethod::Reference) {
    table = std::make_shared<const ProfileTable>(ProfileTable::build(model, weights, o, ctx));
    info.nodesComputed = table->nodes();
  } else {
    const std::string sKey = spectralKey(model, o);
    std::shared_ptr<const SpectralProfiles> spectral;
    if (caching.memory) spectral = spectra().find(sKey);
    const bool inMemory = spectral != nullptr;
    if (!spectral && caching.disk) spectral = loadSpectral(model, o, sKey);
    if (spectral) {
      source = ProfileSource::Weighted;
    } else {
      spectral = std::make_shared<const SpectralProfiles>(
          SpectralProfiles::build(model, LutAxes::uniform(model.config(), o.bins),
                                  ProfileTable::shellEdges(o), o.hankelSpacing, ctx));
      info.nodesComputed = spectral->nodes();
      if (caching.disk)
        storeQuietly("spectral", sKey, {spectral->energyData(), spectral->albedoData()});
    }
    if (caching.memory && !inMemory) spectra().put(sKey, spectral);
    table = std::make_shared<const ProfileTable>(
        ProfileTable::fromSpectral(*spectral, model, weights, o));
  }
  if (caching.disk) storeTable(*table, key);
  if (caching.memory) tables().put(key, table);
  return finish(table, source);
}

Eigen::Matrix<double, 3, Eigen::Dynamic> renderWeights(const SkinModel& model,
                                                       const RigProfile& rig,
                                                       const RenderOptions& o,
                                                       const std::string& spectrum) {
  return xyzWeights(model,
                    resolveLight(spectrum.empty() ? o.illuminant : spectrum, rig, model.grid()));
}

}  // namespace skin
