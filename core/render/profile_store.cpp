#include "core/render/profile_store.h"

#include <cstring>
#include <nlohmann/json.hpp>

#include "core/lut/lut.h"
#include "core/util/atomic_file.h"
#include "core/util/bytes.h"
#include "core/util/error.h"
#include "core/util/file_read.h"
#include "core/util/json_io.h"
#include "core/util/sha256.h"

namespace skin {

namespace {

constexpr char kMagic[8] = {'S', 'K', 'I', 'N', 'P', 'R', 'O', 'F'};
constexpr std::size_t kPrefix = 16;                 // magic, version, header size
constexpr std::size_t kMaxHeaderBytes = 64 * 1024;  // a key and a few array sizes

// The checksum covers the header without its own field, then the payload.
std::string contentHash(nlohmann::json header, std::string_view payload) {
  header.erase("content_sha256");
  Sha256 h;
  h.update(jsonText(header));
  h.update(payload.data(), payload.size());
  return h.hexDigest();
}

}  // namespace

std::filesystem::path profileCacheDirectory() {
  return lutCacheDirectory().parent_path() / "profiles";
}

void writeProfileCache(const std::filesystem::path& path, const std::string& kind,
                       const std::string& key, const std::vector<std::span<const double>>& arrays) {
  std::string payload;
  nlohmann::json counts = nlohmann::json::array();
  for (const auto& a : arrays) {
    counts.push_back(a.size());
    payload.append(reinterpret_cast<const char*>(a.data()), a.size() * sizeof(double));
  }
  nlohmann::json header = {{"format", "skinstudio-profile-cache"},
                           {"version", kProfileCacheVersion},
                           {"kind", kind},
                           {"key", key},
                           {"arrays", counts}};
  header["content_sha256"] = contentHash(header, payload);
  const std::string headerText = jsonText(header);
  std::string bytes(kMagic, sizeof(kMagic));
  appendU32(bytes, kProfileCacheVersion);
  appendU32(bytes, static_cast<std::uint32_t>(headerText.size()));
  bytes += headerText;
  bytes += payload;
  writeFileAtomic(path, bytes);
}

std::vector<std::vector<double>> readProfileCache(const std::filesystem::path& path,
                                                  const std::string& kind, const std::string& key,
                                                  const std::vector<std::size_t>& counts) {
  const std::string file = path.string();
  std::size_t expected = 0;
  for (std::size_t c : counts) {
    if (c > kMaxBinaryFileBytes / sizeof(double) - expected)
      fail(file, ": the expected profile arrays exceed the binary file cap");
    expected += c;
  }
  const std::string bytes =
      readTextFile(path, kPrefix + kMaxHeaderBytes + expected * sizeof(double));
  if (bytes.size() < kPrefix || std::memcmp(bytes.data(), kMagic, sizeof(kMagic)) != 0)
    fail(file, ": not a skinstudio profile cache (bad magic)");
  const std::uint32_t version = readU32(bytes.data() + 8);
  if (version != static_cast<std::uint32_t>(kProfileCacheVersion))
    fail(file, ": profile cache version ", version, " is not ", kProfileCacheVersion);
  const std::uint32_t headerSize = readU32(bytes.data() + 12);
  if (headerSize > kMaxHeaderBytes || kPrefix + headerSize > bytes.size())
    fail(file, ": truncated or oversized profile cache header (", headerSize, " bytes)");
  const nlohmann::json h = parseJson(std::string_view(bytes).substr(kPrefix, headerSize), file);
  const std::string_view payload = std::string_view(bytes).substr(kPrefix + headerSize);
  interpretJson(file, [&] {
    if (h.at("format").get<std::string>() != "skinstudio-profile-cache")
      fail(file, ": format is not skinstudio-profile-cache");
    if (h.at("kind").get<std::string>() != kind)
      fail(file, ": holds ", h.at("kind").get<std::string>(), " profiles, not ", kind);
    if (h.at("key").get<std::string>() != key) fail(file, ": was computed for another key");
    if (h.at("arrays").get<std::vector<std::size_t>>() != counts)
      fail(file, ": array sizes ", h.at("arrays").dump(), " differ from the expected ",
           nlohmann::json(counts).dump());
    if (payload.size() != expected * sizeof(double))
      fail(file, ": payload of ", payload.size(), " bytes, expected ", expected * sizeof(double));
    if (contentHash(h, payload) != h.at("content_sha256").get<std::string>())
      fail(file, ": profile cache checksum mismatch (the file is corrupt or was edited)");
    return 0;
  });
  std::vector<std::vector<double>> out;
  std::size_t offset = 0;
  for (std::size_t c : counts) {
    out.emplace_back(c);
    std::memcpy(out.back().data(), payload.data() + offset, c * sizeof(double));
    offset += c * sizeof(double);
  }
  return out;
}

}  // namespace skin
