#pragma once
// Files from resources/ compiled into the binary (see resources/embed.cmake).
#include <span>
#include <string_view>

namespace skin::resources {

struct EmbeddedFile {
  std::string_view
      path;  // relative to the project root, e.g. "resources/spectra/cie_illuminants_5nm.csv"
  const char* data;
  std::size_t size;
  std::string_view text() const { return {data, size}; }
};

std::span<const EmbeddedFile> embeddedFiles();
// nullptr when no such file was embedded.
const EmbeddedFile* findEmbedded(std::string_view path);

}  // namespace skin::resources
