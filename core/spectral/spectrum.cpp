#include "core/spectral/spectrum.h"

#include <algorithm>
#include <cmath>

#include "core/util/error.h"
#include "core/util/parse.h"

namespace skin {

std::size_t WavelengthGrid::size() const {
  return static_cast<std::size_t>(std::llround((end - start) / step)) + 1;
}

std::vector<double> WavelengthGrid::wavelengths() const {
  std::vector<double> out(size());
  for (std::size_t i = 0; i < out.size(); ++i) out[i] = at(i);
  return out;
}

void WavelengthGrid::validate() const {
  if (!std::isfinite(start) || !std::isfinite(end) || !std::isfinite(step))
    fail("wavelength grid ", toString(), ": values must be finite");
  if (step <= 0) fail("wavelength grid ", toString(), ": step must be positive");
  if (start <= 0 || end <= start) fail("wavelength grid ", toString(), ": need 0 < start < end");
  const double n = (end - start) / step;
  if (std::abs(n - std::round(n)) > 1e-9 * std::max(1.0, n))
    fail("wavelength grid ", toString(), ": end - start must be a whole number of steps");
}

WavelengthGrid WavelengthGrid::parse(std::string_view text) {
  const auto v = parseNumberList(text, ':', 3, "wavelength grid (START:END:STEP)");
  WavelengthGrid grid{v[0], v[1], v[2]};
  grid.validate();
  return grid;
}

std::string WavelengthGrid::toString() const {
  return concat(start, ":", end, ":", step);
}

std::string_view outsideRangeName(OutsideRange o) {
  switch (o) {
    case OutsideRange::Zero:
      return "zero";
    case OutsideRange::Clamp:
      return "clamp";
    case OutsideRange::Error:
      return "error";
  }
  return "error";
}

OutsideRange parseOutsideRange(std::string_view s) {
  if (s == "zero") return OutsideRange::Zero;
  if (s == "clamp") return OutsideRange::Clamp;
  if (s == "error") return OutsideRange::Error;
  fail("outside-range policy '", s, "': expected zero, clamp or error");
}

std::string_view resampleMethodName(ResampleMethod m) {
  switch (m) {
    case ResampleMethod::Auto:
      return "auto";
    case ResampleMethod::Linear:
      return "linear";
    case ResampleMethod::Box:
      return "box";
  }
  return "auto";
}

std::size_t SpectralTable::columnIndex(std::string_view name) const {
  for (std::size_t c = 0; c < columns.size(); ++c)
    if (columns[c] == name) return c;
  std::string list;
  for (const auto& c : columns) list += (list.empty() ? "" : ", ") + c;
  fail(source, ": no column '", name, "' (columns: ", list, ")");
}

SpectralTable SpectralTable::selectColumn(std::string_view name) const {
  const std::size_t c = columnIndex(name);
  SpectralTable out;
  out.source = concat(source, ":", name);
  out.wavelengths = wavelengths;
  out.columns = {columns[c]};
  out.values = {values[c]};
  out.outside = outside;
  return out;
}

void SpectralTable::validate() const {
  if (columns.empty()) fail(source, ": table has no value columns");
  if (columns.size() != values.size()) fail(source, ": column names and data disagree");
  if (rows() < 2) fail(source, ": a spectral table needs at least two rows, found ", rows());
  for (std::size_t i = 0; i < rows(); ++i) {
    if (!std::isfinite(wavelengths[i]))
      fail(source, ": wavelength in row ", i + 1, " is not finite");
    if (wavelengths[i] <= 0) fail(source, ": wavelength ", wavelengths[i], " nm is not positive");
    if (i > 0 && wavelengths[i] <= wavelengths[i - 1])
      fail(source, ": wavelengths must increase strictly (", wavelengths[i - 1], " then ",
           wavelengths[i], " nm)");
  }
  for (std::size_t c = 0; c < values.size(); ++c) {
    if (values[c].size() != rows())
      fail(source, ": column '", columns[c], "' has ", values[c].size(), " values for ", rows(),
           " wavelengths");
    for (std::size_t i = 0; i < rows(); ++i)
      if (!std::isfinite(values[c][i]))
        fail(source, ": column '", columns[c], "' at ", wavelengths[i], " nm is not finite");
  }
}

double SpectralTable::smallestSpacing() const {
  double d = INFINITY;
  for (std::size_t i = 1; i < rows(); ++i) d = std::min(d, wavelengths[i] - wavelengths[i - 1]);
  return d;
}

bool SpectralTable::isRegular(double* step) const {
  if (rows() < 2) return false;
  const double s = wavelengths[1] - wavelengths[0];
  for (std::size_t i = 2; i < rows(); ++i)
    if (std::abs(wavelengths[i] - wavelengths[i - 1] - s) > 1e-9 * s) return false;
  if (step) *step = s;
  return true;
}

namespace {

// Value of the table's piecewise-linear function at wavelength x, with the outside policy.
double sampleAt(const std::vector<double>& wl, const std::vector<double>& v, double x,
                OutsideRange outside, std::string_view source) {
  const double lo = wl.front(), hi = wl.back();
  const double tol = 1e-9 * std::max(1.0, hi);
  if (x < lo - tol || x > hi + tol) {
    switch (outside) {
      case OutsideRange::Zero:
        return 0.0;
      case OutsideRange::Clamp:
        return x < lo ? v.front() : v.back();
      case OutsideRange::Error:
        fail(source, ": no data at ", x, " nm (the table covers ", lo, "-", hi,
             " nm and does not extrapolate)");
    }
  }
  x = std::clamp(x, lo, hi);
  const auto it = std::upper_bound(wl.begin(), wl.end(), x);
  if (it == wl.end()) return v.back();
  const std::size_t j = static_cast<std::size_t>(it - wl.begin());
  if (j == 0) return v.front();
  const double t = (x - wl[j - 1]) / (wl[j] - wl[j - 1]);
  return v[j - 1] + t * (v[j] - v[j - 1]);
}

// Integral of the piecewise-linear function over [a, b] inside the table's range.
double integrateInside(const std::vector<double>& wl, const std::vector<double>& v, double a,
                       double b) {
  a = std::max(a, wl.front());
  b = std::min(b, wl.back());
  if (b <= a) return 0.0;
  double sum = 0.0;
  double x0 = a;
  double y0 = sampleAt(wl, v, a, OutsideRange::Clamp, "");
  auto it = std::upper_bound(wl.begin(), wl.end(), a);
  for (; it != wl.end() && *it < b; ++it) {
    const double x1 = *it;
    const double y1 = v[static_cast<std::size_t>(it - wl.begin())];
    sum += 0.5 * (y0 + y1) * (x1 - x0);
    x0 = x1;
    y0 = y1;
  }
  const double yb = sampleAt(wl, v, b, OutsideRange::Clamp, "");
  sum += 0.5 * (y0 + yb) * (b - x0);
  return sum;
}

}  // namespace

std::vector<double> resampleLinear(const std::vector<double>& wavelengths,
                                   const std::vector<double>& values, const WavelengthGrid& grid,
                                   OutsideRange outside, std::string_view source) {
  grid.validate();
  std::vector<double> out(grid.size());
  for (std::size_t i = 0; i < out.size(); ++i)
    out[i] = sampleAt(wavelengths, values, grid.at(i), outside, source);
  return out;
}

std::vector<double> resampleBox(const std::vector<double>& wavelengths,
                                const std::vector<double>& values, const WavelengthGrid& grid,
                                OutsideRange outside, std::string_view source) {
  grid.validate();
  const double lo = wavelengths.front(), hi = wavelengths.back();
  std::vector<double> out(grid.size());
  for (std::size_t i = 0; i < out.size(); ++i) {
    const double a = grid.at(i) - 0.5 * grid.step, b = grid.at(i) + 0.5 * grid.step;
    // The part of the box outside the table follows the outside policy; an Error table only
    // fails when the bin centre itself lies outside (bins at the range ends overhang by half).
    double sum = integrateInside(wavelengths, values, a, b);
    const double below = std::max(0.0, std::min(b, lo) - a);
    const double above = std::max(0.0, b - std::max(a, hi));
    if (below > 0 || above > 0) {
      sampleAt(wavelengths, values, grid.at(i), outside, source);  // throws for Error tables
      if (outside == OutsideRange::Clamp)
        sum += below * values.front() + above * values.back();
      else if (outside == OutsideRange::Error) {
        // Bin centre inside: average over the covered part only.
        const double covered = grid.step - below - above;
        out[i] = covered > 0 ? sum / covered
                             : sampleAt(wavelengths, values, grid.at(i), outside, source);
        continue;
      }
    }
    out[i] = sum / grid.step;
  }
  return out;
}

Spectrum resampleColumn(const SpectralTable& table, std::size_t column, const WavelengthGrid& grid,
                        ResampleMethod method) {
  if (column >= table.columns.size()) fail(table.source, ": column index out of range");
  if (method == ResampleMethod::Auto)
    method =
        table.smallestSpacing() < grid.step - 1e-9 ? ResampleMethod::Box : ResampleMethod::Linear;
  Spectrum s;
  s.name =
      table.columns.size() == 1 ? table.source : concat(table.source, ":", table.columns[column]);
  s.grid = grid;
  s.values = method == ResampleMethod::Box ? resampleBox(table.wavelengths, table.values[column],
                                                         grid, table.outside, table.source)
                                           : resampleLinear(table.wavelengths, table.values[column],
                                                            grid, table.outside, table.source);
  return s;
}

std::vector<Spectrum> resampleAll(const SpectralTable& table, const WavelengthGrid& grid,
                                  ResampleMethod method) {
  std::vector<Spectrum> out;
  for (std::size_t c = 0; c < table.columns.size(); ++c)
    out.push_back(resampleColumn(table, c, grid, method));
  return out;
}

}  // namespace skin
