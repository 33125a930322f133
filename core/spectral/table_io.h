#pragma once
// Readers for user spectral files: CSV (`wavelength_nm,<columns>`) and the CGATS.17 text
// files (.sp, .cmf, .ti3) that Argyll CMS and colord write.
#include <filesystem>
#include <string>
#include <string_view>

#include "core/spectral/spectrum.h"
#include "core/util/file_read.h"

namespace skin {

// Every error names `source` and, where it applies, the line.
SpectralTable parseCsvTable(std::string_view text, const std::string& source);
SpectralTable parseCgatsTable(std::string_view text, const std::string& source);

// Chooses the parser from the content (a CGATS file starts with a keyword line such as SPECT or
// CMF; anything else is read as CSV). Throws skin::Error naming the file.
SpectralTable readSpectralFile(const std::filesystem::path& path);

}  // namespace skin
