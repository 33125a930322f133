#pragma once
// Spectral tables as read from files, and spectra sampled on the working wavelength grid.
#include <cstddef>
#include <string>
#include <string_view>
#include <vector>

namespace skin {

// A regular wavelength grid [start, end] in nm with a fixed step; the default is the working
// grid of skinstudio, 380-780 nm at 5 nm (the range of the shipped CIE tables).
struct WavelengthGrid {
  double start = 380.0;
  double end = 780.0;
  double step = 5.0;

  std::size_t size() const;
  double at(std::size_t i) const { return start + step * static_cast<double>(i); }
  std::vector<double> wavelengths() const;
  bool operator==(const WavelengthGrid&) const = default;
  // Throws skin::Error unless start < end, step > 0 and (end - start) is a multiple of step.
  void validate() const;
  // "380:780:5" (start:end:step); throws skin::Error naming the text on malformed input.
  static WavelengthGrid parse(std::string_view text);
  std::string toString() const;
};

// What a table's values are outside its tabulated range. Every table states one; nothing is
// ever extrapolated silently.
enum class OutsideRange { Zero, Clamp, Error };
std::string_view outsideRangeName(OutsideRange);
OutsideRange parseOutsideRange(std::string_view);  // "zero" | "clamp" | "error"

enum class ResampleMethod {
  Auto,    // Box when the table is sampled more finely than the grid step, else Linear
  Linear,  // piecewise-linear interpolation at each grid wavelength
  Box,     // mean of the piecewise-linear function over [λ - step/2, λ + step/2]
};
std::string_view resampleMethodName(ResampleMethod);

// A table with one wavelength column and one or more value columns, at the source's own
// (possibly irregular) wavelengths.
struct SpectralTable {
  std::string source;  // builtin name or file path, for messages
  std::vector<double> wavelengths;
  std::vector<std::string> columns;
  std::vector<std::vector<double>> values;  // values[column][row]
  OutsideRange outside = OutsideRange::Error;

  std::size_t rows() const { return wavelengths.size(); }
  // Throws skin::Error naming the table and listing the columns when `name` is absent.
  std::size_t columnIndex(std::string_view name) const;
  SpectralTable selectColumn(std::string_view name) const;
  // Structural checks: ≥ 2 rows, strictly increasing finite wavelengths, finite values, one
  // value per row in every column. Throws skin::Error naming the source.
  void validate() const;
  double smallestSpacing() const;
  bool isRegular(double* step = nullptr) const;
};

// One function sampled on a grid.
struct Spectrum {
  std::string name;
  WavelengthGrid grid;
  std::vector<double> values;
};

std::vector<double> resampleLinear(const std::vector<double>& wavelengths,
                                   const std::vector<double>& values, const WavelengthGrid& grid,
                                   OutsideRange outside, std::string_view source);
std::vector<double> resampleBox(const std::vector<double>& wavelengths,
                                const std::vector<double>& values, const WavelengthGrid& grid,
                                OutsideRange outside, std::string_view source);

Spectrum resampleColumn(const SpectralTable& table, std::size_t column, const WavelengthGrid& grid,
                        ResampleMethod method = ResampleMethod::Auto);
std::vector<Spectrum> resampleAll(const SpectralTable& table, const WavelengthGrid& grid,
                                  ResampleMethod method = ResampleMethod::Auto);

}  // namespace skin
