#include "core/lut/lut.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <fstream>

#include "core/color/camera.h"
#include "core/spectral/registry.h"
#include "core/spectral/table_io.h"
#include "core/util/atomic_file.h"
#include "core/util/bytes.h"
#include "core/util/error.h"
#include "core/util/json_io.h"
#include "core/util/memory.h"
#include "core/util/parse.h"
#include "core/util/sha256.h"

namespace skin {
namespace {

constexpr char kMagic[8] = {'S', 'K', 'I', 'N', 'L', 'U', 'T', '\0'};
static_assert(std::endian::native == std::endian::little,
              "the LUT payload is written little-endian");

std::vector<double> linspace(double a, double b, int n) {
  std::vector<double> v(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i)
    v[static_cast<std::size_t>(i)] = n == 1 ? a : a + (b - a) * i / (n - 1);
  return v;
}

// Position of x on a sorted axis: lower index and fraction, clamped to the ends.
std::pair<std::size_t, double> locate(const std::vector<double>& axis, double x) {
  if (axis.size() == 1 || x <= axis.front()) return {0, 0.0};
  if (x >= axis.back()) return {axis.size() - 2, 1.0};
  const auto it = std::upper_bound(axis.begin(), axis.end(), x);
  const std::size_t k = static_cast<std::size_t>(it - axis.begin()) - 1;
  return {k, (x - axis[k]) / (axis[k + 1] - axis[k])};
}

std::size_t nearest(const std::vector<double>& axis, double x) {
  const auto [k, t] = locate(axis, x);
  if (axis.size() == 1) return 0;
  return t < 0.5 ? k : k + 1;
}

nlohmann::json axesJson(const LutAxes& a) {
  return {{"cube_root_cm", a.cubeRootCm},
          {"betam", a.betam},
          {"cube_root_ch", a.cubeRootCh},
          {"che", a.che}};
}

}  // namespace

std::size_t LutAxes::entries() const {
  return cubeRootCm.size() * betam.size() * cubeRootCh.size() * che.size();
}

LutAxes LutAxes::uniform(const SkinModelConfig& c, std::array<int, 4> bins) {
  for (int b : bins)
    if (b < 1 || b > 4096) fail("LUT bins must be between 1 and 4096, got ", b);
  if (bins[0] < 2 || bins[2] < 2) fail("LUT needs at least 2 bins for Cm and Ch");
  return {linspace(std::cbrt(c.cm.min), std::cbrt(c.cm.max), bins[0]),
          bins[1] == 1 ? std::vector<double>{0.5 * (c.betam.min + c.betam.max)}
                       : linspace(c.betam.min, c.betam.max, bins[1]),
          linspace(std::cbrt(c.ch.min), std::cbrt(c.ch.max), bins[2]),
          bins[3] == 1 ? std::vector<double>{c.che.min} : linspace(c.che.min, c.che.max, bins[3])};
}

std::array<int, 4> LutAxes::parseBins(std::string_view text) {
  const auto v = parseNumberList(text, ',', 4, "LUT bins (CM,BETAM,CH,CHE)");
  std::array<int, 4> out{};
  for (std::size_t i = 0; i < 4; ++i) {
    if (v[i] != std::floor(v[i]) || v[i] < 1 || v[i] > 4096)
      fail("LUT bins '", text, "': ", v[i], " is not a whole number from 1 to 4096");
    out[i] = static_cast<int>(v[i]);
  }
  return out;
}

LutCondition makeLutCondition(const std::string& name, const RigProfile& rig,
                              const WavelengthGrid& grid) {
  LutCondition cond;
  cond.name = name;
  const Observer observer = loadObserver("2", grid);
  auto labCondition = [&](const Spectrum& light) {
    auto colorimeter = std::make_shared<Colorimeter>(observer, light);
    cond.features = {"L", "a", "b"};
    cond.details["illuminant"] = light.name;
    cond.details["white"] = {colorimeter->white()[0], colorimeter->white()[1],
                             colorimeter->white()[2]};
    return colorimeter;
  };
  if (name == "led-sphere") {
    // Camera-referred: the same transform the fit applies to photographs (RigColorimetry).
    auto rc = std::make_shared<RigColorimetry>(rigColorimetry(rig, grid));
    cond.features = {"L", "a", "b", "blue"};
    cond.hashes["rig"] = rig.hash();
    // The rig's hash covers the names; the bytes of every file-backed source are hashed too.
    cond.hashes["camera"] = loadSpectral(rig.camera, OutsideRange::Zero).sha256;
    for (const auto& [led, source] : rig.leds)
      if (source.rfind("ohno:", 0) != 0 && source.rfind("cct-blend:", 0) != 0)
        cond.hashes["led_" + led] = loadSpectral(source, OutsideRange::Zero).sha256;
    cond.details["illuminant"] = rc->broadband.name;
    cond.details["white"] = {rc->white[0], rc->white[1], rc->white[2]};
    cond.details["broadband_weights"] = rig.broadbandWeights(grid);
    cond.details["camera"] = rig.camera;
    cond.details["colour"] =
        "camera RGB under the broadband light -> chart-fitted XYZ matrix -> CIELAB";
    cond.evaluate = [rc](std::span<const double> r, std::span<float> out) {
      const Vec3 lab = rc->lab(r);
      out[0] = static_cast<float>(lab[0]);
      out[1] = static_cast<float>(lab[1]);
      out[2] = static_cast<float>(lab[2]);
      out[3] = static_cast<float>(rc->blueAlbedo(r));
    };
    return cond;
  }
  const std::string illuminant = name == "antera" ? rig.anteraIlluminant : name;
  if (name == "antera") cond.hashes["rig"] = rig.hash();
  const LoadedSpectral loaded = loadSpectral(illuminant);
  cond.hashes["illuminant"] = loaded.sha256;
  auto colorimeter = labCondition(loadIlluminant(illuminant, grid));
  cond.evaluate = [colorimeter](std::span<const double> r, std::span<float> out) {
    const Vec3 lab = xyzToLab(colorimeter->xyz(r), colorimeter->white());
    for (int c = 0; c < 3; ++c) out[static_cast<std::size_t>(c)] = static_cast<float>(lab[c]);
  };
  return cond;
}

std::size_t LutAxes::index(std::size_t cmBin, std::size_t betamBin, std::size_t chBin,
                           std::size_t cheBin) const {
  const auto s = sizes();
  return ((cmBin * s[1] + betamBin) * s[2] + chBin) * s[3] + cheBin;
}

SkinParameters LutAxes::parametersAt(std::size_t entry) const {
  const auto s = sizes();
  const std::size_t cheBin = entry % s[3];
  entry /= s[3];
  const std::size_t chBin = entry % s[2];
  entry /= s[2];
  const std::size_t betamBin = entry % s[1];
  const std::size_t cmBin = entry / s[1];
  const double u = cubeRootCm[cmBin], v = cubeRootCh[chBin];
  return {u * u * u, betam[betamBin], v * v * v, che[cheBin]};
}

void LutAxes::interpolate(const SkinParameters& p, std::span<const float> rows, std::size_t stride,
                          std::span<double> out) const {
  const std::pair<std::size_t, double> loc[4] = {
      locate(cubeRootCm, std::cbrt(p.cm)), locate(betam, p.betam),
      locate(cubeRootCh, std::cbrt(p.ch)), locate(che, p.che)};
  const auto s = sizes();
  std::fill(out.begin(), out.end(), 0.0);
  for (int corner = 0; corner < 16; ++corner) {
    double w = 1;
    std::size_t idx[4];
    bool skip = false;
    for (int a = 0; a < 4; ++a) {
      const bool hi = corner & (1 << a);
      if (s[static_cast<std::size_t>(a)] == 1) {
        if (hi) skip = true;
        idx[a] = 0;
        continue;
      }
      idx[a] = loc[a].first + (hi ? 1 : 0);
      w *= hi ? loc[a].second : 1.0 - loc[a].second;
    }
    if (skip || w == 0.0) continue;
    const std::size_t e = index(idx[0], idx[1], idx[2], idx[3]);
    for (std::size_t f = 0; f < stride; ++f) out[f] += w * rows[e * stride + f];
  }
}

std::size_t Lut::index(std::size_t cm, std::size_t betam, std::size_t ch, std::size_t che) const {
  return axes.index(cm, betam, ch, che);
}

SkinParameters Lut::parametersAt(std::size_t entry) const {
  return axes.parametersAt(entry);
}

std::span<const float> Lut::featuresAt(std::size_t entry) const {
  return std::span<const float>(features).subspan(entry * featureCount(), featureCount());
}

std::vector<double> Lut::interpolateRows(const SkinParameters& p, const std::vector<float>& data,
                                         std::size_t stride) const {
  std::vector<double> out(stride, 0.0);
  axes.interpolate(p, data, stride, out);
  return out;
}

std::vector<double> Lut::interpolate(const SkinParameters& p) const {
  return interpolateRows(p, features, featureCount());
}

std::vector<double> Lut::interpolateSpectrum(const SkinParameters& p) const {
  if (spectra.empty()) fail("this LUT was built without spectra (lut build --spectra)");
  return interpolateRows(p, spectra, grid.size());
}

std::size_t Lut::nearestEntry(const SkinParameters& p) const {
  return index(nearest(axes.cubeRootCm, std::cbrt(p.cm)), nearest(axes.betam, p.betam),
               nearest(axes.cubeRootCh, std::cbrt(p.ch)), nearest(axes.che, p.che));
}

Lut Lut::slice2d(std::size_t betamBin, std::size_t cheBin) const {
  if (betamBin >= axes.betam.size() || cheBin >= axes.che.size())
    fail("LUT slice: bin out of range");
  Lut out = *this;
  out.axes.betam = {axes.betam[betamBin]};
  out.axes.che = {axes.che[cheBin]};
  out.features.clear();
  out.spectra.clear();
  for (std::size_t i = 0; i < axes.cubeRootCm.size(); ++i)
    for (std::size_t k = 0; k < axes.cubeRootCh.size(); ++k) {
      const std::size_t e = index(i, betamBin, k, cheBin);
      const auto f = featuresAt(e);
      out.features.insert(out.features.end(), f.begin(), f.end());
      if (!spectra.empty())
        out.spectra.insert(out.spectra.end(), spectra.begin() + static_cast<long>(e * grid.size()),
                           spectra.begin() + static_cast<long>((e + 1) * grid.size()));
    }
  out.details["slice"] = {{"betam", axes.betam[betamBin]}, {"che", axes.che[cheBin]}};
  return out;
}

nlohmann::json Lut::info() const {
  const auto s = axes.sizes();
  return {{"format_version", kFormatVersion},
          {"condition", condition},
          {"features", featureNames},
          {"bins", {s[0], s[1], s[2], s[3]}},
          {"entries", entries()},
          {"axes", axesJson(axes)},
          {"ranges",
           {{"cm", {std::pow(axes.cubeRootCm.front(), 3), std::pow(axes.cubeRootCm.back(), 3)}},
            {"betam", {axes.betam.front(), axes.betam.back()}},
            {"ch", {std::pow(axes.cubeRootCh.front(), 3), std::pow(axes.cubeRootCh.back(), 3)}},
            {"che", {axes.che.front(), axes.che.back()}}}},
          {"grid", grid.toString()},
          {"spectra", !spectra.empty()},
          {"hashes", hashes},
          {"details", details},
          {"payload_bytes", payloadBytes()}};
}

namespace {

// Format 2: `content_sha256` covers the header (as JSON without that key) and the payload, so
// that an edited axis or condition is caught like a flipped payload byte.
std::string lutContentHash(nlohmann::json header, std::string_view payload) {
  header.erase("content_sha256");
  Sha256 hash;
  hash.update(jsonText(header));
  hash.update(payload);
  return hash.hexDigest();
}

// Each axis strictly increasing and finite: interpolation and the nearest-bin lookups rely on it.
void requireValidAxes(const LutAxes& axes, const std::string& file) {
  const std::pair<const char*, const std::vector<double>*> named[] = {
      {"cube_root_cm", &axes.cubeRootCm},
      {"betam", &axes.betam},
      {"cube_root_ch", &axes.cubeRootCh},
      {"che", &axes.che}};
  for (const auto& [name, axis] : named) {
    if (axis->empty()) fail(file, ": axes.", name, " is empty");
    for (std::size_t i = 0; i < axis->size(); ++i) {
      if (!std::isfinite((*axis)[i]) || (*axis)[i] < 0)
        fail(file, ": axes.", name, "[", i, "] = ", (*axis)[i], " is not a finite value >= 0");
      if (i > 0 && (*axis)[i] <= (*axis)[i - 1])
        fail(file, ": axes.", name, " is not strictly increasing at index ", i);
    }
  }
}

// a × b, or a failure naming `what` when the product does not fit in size_t.
std::size_t checkedProduct(std::size_t a, std::size_t b, const std::string& what) {
  std::size_t out;
  if (__builtin_mul_overflow(a, b, &out)) fail(what, ": sizes overflow");
  return out;
}

}  // namespace

void Lut::save(const std::filesystem::path& path) const {
  std::string payload(payloadBytes(), '\0');
  std::memcpy(payload.data(), features.data(), features.size() * sizeof(float));
  if (!spectra.empty())
    std::memcpy(payload.data() + features.size() * sizeof(float), spectra.data(),
                spectra.size() * sizeof(float));
  nlohmann::json header = info();
  header["format"] = "skinstudio-lut";
  header["software_version"] = SKIN_VERSION;
  header["content_sha256"] = lutContentHash(header, payload);
  const std::string headerText = jsonText(header);
  std::string bytes(kMagic, sizeof(kMagic));
  appendU32(bytes, kFormatVersion);
  appendU32(bytes, static_cast<std::uint32_t>(headerText.size()));
  bytes += headerText;
  bytes += payload;
  writeFileAtomic(path, bytes);
}

Lut Lut::load(const std::filesystem::path& path) {
  const std::string file = path.string();
  const std::string bytes = readTextFile(path, kMaxBinaryFileBytes);
  if (bytes.size() < 16 || std::memcmp(bytes.data(), kMagic, sizeof(kMagic)) != 0)
    fail(file, ": not a skinstudio LUT (bad magic)");
  const std::uint32_t version = readU32(bytes.data() + 8);
  if (version != kFormatVersion)
    fail(file, ": LUT format version ", version, " is not supported (expected ", kFormatVersion,
         "; rebuild it with 'skinstudio lut build')");
  const std::uint32_t headerSize = readU32(bytes.data() + 12);
  if (16 + static_cast<std::size_t>(headerSize) > bytes.size())
    fail(file, ": truncated LUT header");
  const nlohmann::json h = parseJson(std::string_view(bytes).substr(16, headerSize), file);
  Lut lut;
  const std::string_view payload = interpretJson(file, [&] {
    const auto& a = h.at("axes");
    lut.axes = {
        a.at("cube_root_cm").get<std::vector<double>>(), a.at("betam").get<std::vector<double>>(),
        a.at("cube_root_ch").get<std::vector<double>>(), a.at("che").get<std::vector<double>>()};
    requireValidAxes(lut.axes, file);
    lut.condition = h.at("condition").get<std::string>();
    lut.featureNames = h.at("features").get<std::vector<std::string>>();
    lut.hashes = h.at("hashes");
    if (!lut.hashes.is_object()) fail(file, ": hashes must be an object");
    lut.details = h.value("details", nlohmann::json::object());
    lut.grid = WavelengthGrid::parse(h.at("grid").get<std::string>());
    const bool hasSpectra = h.at("spectra").get<bool>();
    const std::size_t entries =
        checkedProduct(checkedProduct(lut.axes.cubeRootCm.size(), lut.axes.betam.size(), file),
                       checkedProduct(lut.axes.cubeRootCh.size(), lut.axes.che.size(), file), file);
    if (lut.featureNames.empty()) fail(file, ": LUT header describes no features");
    const std::size_t perEntry = lut.featureCount() + (hasSpectra ? lut.grid.size() : 0);
    const std::size_t expected =
        checkedProduct(checkedProduct(entries, perEntry, file), sizeof(float), file);
    const std::size_t have = bytes.size() - 16 - headerSize;
    if (have < expected) fail(file, ": truncated LUT (", have, " of ", expected, " payload bytes)");
    if (have > expected) fail(file, ": LUT has ", have - expected, " unexpected trailing bytes");
    const std::string_view body(bytes.data() + 16 + headerSize, expected);
    if (lutContentHash(h, body) != h.at("content_sha256").get<std::string>())
      fail(file, ": LUT checksum mismatch (the file is corrupt or was edited)");
    resizeLarge(lut.features, entries * lut.featureCount());  // huge pages: see memory.h
    if (hasSpectra) resizeLarge(lut.spectra, entries * lut.grid.size());
    return body;
  });
  std::memcpy(lut.features.data(), payload.data(), lut.features.size() * sizeof(float));
  if (!lut.spectra.empty())
    std::memcpy(lut.spectra.data(), payload.data() + lut.features.size() * sizeof(float),
                lut.spectra.size() * sizeof(float));
  // A non-finite feature would never be the nearest entry and compares unequal to itself.
  for (std::size_t i = 0; i < lut.features.size(); ++i)
    if (!std::isfinite(lut.features[i]))
      fail(file, ": feature ", lut.featureNames[i % lut.featureCount()], " of entry ",
           i / lut.featureCount(), " is not finite");
  return lut;
}

void LutBuildOptions::check() const {
  for (int b : bins)
    if (b < 1 || b > 4096) fail("LUT bins must be between 1 and 4096, got ", b);
  if (bins[0] < 2 || bins[2] < 2)
    fail("LUT needs at least 2 bins for Cm and Ch, got bins = ", bins[0], ",", bins[1], ",",
         bins[2], ",", bins[3]);
  if (epidermisTableSamples < 0 || epidermisTableSamples == 1)
    fail("LUT epidermisTableSamples = ", epidermisTableSamples,
         ": expected 0 (exact) or at least 2 samples per wavelength");
}

Lut buildLut(const SkinModel& model, const LutCondition& condition, const LutBuildOptions& options,
             const JobContext& ctx) {
  options.check();
  if (!condition.evaluate) fail("LUT condition '", condition.name, "' has no evaluator");
  Lut lut;
  lut.axes = LutAxes::uniform(model.config(), options.bins);
  lut.condition = condition.name;
  lut.featureNames = condition.features;
  lut.hashes = condition.hashes;
  lut.hashes["model_config"] = model.config().hash();
  lut.details = condition.details;
  lut.details["epidermis_table_samples"] = options.epidermisTableSamples;
  lut.grid = model.grid();
  const auto s = lut.axes.sizes();
  const std::size_t nf = lut.featureCount(), nl = lut.grid.size();
  assignLarge(lut.features, lut.entries() * nf, 0.0f);
  if (options.spectra) assignLarge(lut.spectra, lut.entries() * nl, 0.0f);

  std::optional<TabulatedSkinModel> table;
  if (options.epidermisTableSamples > 0) table.emplace(model, options.epidermisTableSamples);
  // The dermis depends on Ch alone: one dipole spectrum per Ch bin.
  std::vector<std::vector<double>> dermis(s[2]);
  for (std::size_t k = 0; k < s[2]; ++k) {
    const double v = lut.axes.cubeRootCh[k];
    dermis[k].resize(nl);
    for (std::size_t i = 0; i < nl; ++i)
      dermis[k][i] = model.dermisTotal(model.dermisAbsorption(v * v * v, i), i);
  }
  const JobContext work = ctx.sub(0, 1, ctx.stage.empty() ? "building LUT " + condition.name : "");
  // One task per (Cm, Ch) pair: every βm and Che of it share the dermis spectrum.
  parallelFor(
      s[0] * s[2],
      [&](std::size_t begin, std::size_t end) {
        std::vector<double> r(nl);
        for (std::size_t t = begin; t < end; ++t) {
          if (ctx.cancelled()) return;
          const std::size_t i = t / s[2], k = t % s[2];
          for (std::size_t j = 0; j < s[1]; ++j)
            for (std::size_t l = 0; l < s[3]; ++l) {
              const std::size_t e = lut.index(i, j, k, l);
              const SkinParameters p = lut.parametersAt(e);
              if (table) {
                table->reflectanceWithDermis(p, dermis[k], r);
              } else {
                for (std::size_t w = 0; w < nl; ++w)
                  r[w] = model.combine(model.epidermisTotals(model.epidermisAbsorption(p, w), w),
                                       dermis[k][w]);
              }
              condition.evaluate(r, std::span<float>(lut.features).subspan(e * nf, nf));
              if (options.spectra)
                for (std::size_t w = 0; w < nl; ++w)
                  lut.spectra[e * nl + w] = static_cast<float>(r[w]);
            }
        }
      },
      work);
  return lut;
}

std::filesystem::path lutCacheDirectory() {
  if (const char* xdg = std::getenv("XDG_CACHE_HOME"); xdg && *xdg)
    return std::filesystem::path(xdg) / "skinstudio" / "lut";
  if (const char* home = std::getenv("HOME"); home && *home)
    return std::filesystem::path(home) / ".cache" / "skinstudio" / "lut";
  fail("no cache folder: neither XDG_CACHE_HOME nor HOME is set");
}

std::string cacheSafeName(std::string_view condition) {
  std::string name(condition);
  for (char& c : name)
    if (!std::isalnum(static_cast<unsigned char>(c)) && c != '-') c = '_';
  return name;
}

Lut cachedLut(const SkinModel& model, const LutCondition& condition, const LutBuildOptions& options,
              const JobContext& ctx, const std::function<void(const std::string&)>& log,
              std::filesystem::path* cacheFile) {
  options.check();
  nlohmann::json key = {{"condition", condition.name},
                        {"hashes", condition.hashes},
                        {"model_config", model.config().hash()},
                        {"grid", model.grid().toString()},
                        {"bins", options.bins},
                        {"spectra", options.spectra},
                        {"table", options.epidermisTableSamples},
                        {"version", Lut::kFormatVersion}};
  const std::string digest = sha256Hex(jsonText(key)).substr(0, 16);
  const std::filesystem::path dir = lutCacheDirectory();
  const std::filesystem::path file =
      dir / (cacheSafeName(condition.name) + "-" + digest + ".skinlut");
  if (cacheFile) *cacheFile = file;
  std::error_code ec;
  if (std::filesystem::exists(file, ec)) {
    try {
      Lut lut = Lut::load(file);
      nlohmann::json expected = condition.hashes;
      expected["model_config"] = model.config().hash();
      const LutAxes axes = LutAxes::uniform(model.config(), options.bins);
      if (lut.hashes == expected && lut.axes.cubeRootCm == axes.cubeRootCm &&
          lut.axes.betam == axes.betam && lut.axes.cubeRootCh == axes.cubeRootCh &&
          lut.axes.che == axes.che && lut.grid == model.grid() &&
          lut.spectra.empty() == !options.spectra)
        return lut;
      if (log) log(file.string() + ": cached LUT does not match (hashes differ); rebuilding");
    } catch (const Error& e) {
      if (log) log(std::string(e.what()) + "; rebuilding");
    }
  }
  Lut lut = buildLut(model, condition, options, ctx);
  std::filesystem::create_directories(dir, ec);
  if (ec) fail(dir.string(), ": cannot create the LUT cache folder (", ec.message(), ")");
  lut.save(file);
  return lut;
}

}  // namespace skin
