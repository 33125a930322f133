#pragma once
// Named spectral data: the tables shipped in resources/spectra (compiled in) and user files.
//   NAME            a builtin, e.g. D65, LED-B3, cie1931-2, colorchecker-ohta, canon-eos-200d
//   NAME:column     one column of a builtin, e.g. colorchecker-ohta:light_skin
//   FILE[:column]   a CSV or CGATS (.sp/.cmf) file
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "core/spectral/spectrum.h"

namespace skin {

enum class SpectralKind { Observer, Illuminant, Reflectance, Camera, Absorber, Basis };
std::string_view spectralKindName(SpectralKind);

struct BuiltinSpectrum {
  std::string_view name;
  SpectralKind kind;
  std::string_view resource;  // path under resources/
  std::vector<std::string_view> sourceColumns;
  std::vector<std::string_view> columns;  // names shown to users (same order)
  OutsideRange outside;
  std::string_view description;
  std::string_view attribution;  // the NOTICE line
};

std::span<const BuiltinSpectrum> builtinSpectra();
const BuiltinSpectrum* findBuiltin(std::string_view name);  // case-sensitive; nullptr if none

SpectralTable loadBuiltin(std::string_view name);

struct LoadedSpectral {
  SpectralTable table;
  const BuiltinSpectrum* builtin = nullptr;  // null for files
  std::string sha256;                        // of the source bytes (embedded table or file)
};

// Resolves NAME, NAME:column, FILE or FILE:column. Files without an outside-range policy get
// `fileOutside`. Throws skin::Error naming the spec.
LoadedSpectral loadSpectral(std::string_view spec, OutsideRange fileOutside = OutsideRange::Error);

// X-Rite's reference CIELAB (D50, 2°) of the ColorChecker Classic, patches 1..24 in the
// standard order (resources/spectra/colorchecker_xrite_lab_d50.csv).
struct ReferenceLab {
  std::string name;
  double lab[3];
};
std::vector<ReferenceLab> colorCheckerXriteLabD50(bool after2014 = false);

}  // namespace skin
