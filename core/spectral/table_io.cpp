#include "core/spectral/table_io.h"

#include <cctype>
#include <charconv>
#include <cmath>
#include <fstream>
#include <map>
#include <sstream>

#include "core/util/error.h"

namespace skin {
namespace {

std::string_view trim(std::string_view s) {
  while (!s.empty() && std::isspace(static_cast<unsigned char>(s.front()))) s.remove_prefix(1);
  while (!s.empty() && std::isspace(static_cast<unsigned char>(s.back()))) s.remove_suffix(1);
  return s;
}

std::string_view unquote(std::string_view s) {
  s = trim(s);
  if (s.size() >= 2 && s.front() == '"' && s.back() == '"') s = s.substr(1, s.size() - 2);
  return s;
}

bool parseDouble(std::string_view s, double& out) {
  s = unquote(s);
  if (s.empty()) return false;
  if (s.front() == '+') s.remove_prefix(1);
  const auto [ptr, ec] = std::from_chars(s.data(), s.data() + s.size(), out);
  return ec == std::errc() && ptr == s.data() + s.size();
}

std::vector<std::string_view> splitLines(std::string_view text) {
  std::vector<std::string_view> lines;
  std::size_t pos = 0;
  while (pos <= text.size()) {
    std::size_t nl = text.find('\n', pos);
    if (nl == std::string_view::npos) nl = text.size();
    std::string_view line = text.substr(pos, nl - pos);
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    lines.push_back(line);
    if (nl == text.size()) break;
    pos = nl + 1;
  }
  return lines;
}

std::vector<std::string_view> splitFields(std::string_view line, char sep) {
  std::vector<std::string_view> out;
  std::size_t pos = 0;
  for (;;) {
    const std::size_t next = line.find(sep, pos);
    out.push_back(trim(line.substr(pos, next == std::string_view::npos ? next : next - pos)));
    if (next == std::string_view::npos) break;
    pos = next + 1;
  }
  return out;
}

// Whitespace-separated tokens; a double-quoted token may contain spaces.
std::vector<std::string_view> splitTokens(std::string_view line) {
  std::vector<std::string_view> out;
  std::size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && std::isspace(static_cast<unsigned char>(line[i]))) ++i;
    if (i >= line.size()) break;
    std::size_t j = i;
    if (line[i] == '"') {
      j = line.find('"', i + 1);
      j = j == std::string_view::npos ? line.size() : j + 1;
    } else {
      while (j < line.size() && !std::isspace(static_cast<unsigned char>(line[j]))) ++j;
    }
    out.push_back(line.substr(i, j - i));
    i = j;
  }
  return out;
}

}  // namespace

SpectralTable parseCsvTable(std::string_view text, const std::string& source) {
  SpectralTable table;
  table.source = source;
  const auto lines = splitLines(text);
  std::size_t lineNo = 0;
  bool haveHeader = false;
  for (std::string_view raw : lines) {
    ++lineNo;
    std::string_view line = trim(raw);
    if (line.empty() || line.front() == '#') continue;
    const char sep = line.find(',') != std::string_view::npos
                         ? ','
                         : (line.find(';') != std::string_view::npos ? ';' : '\t');
    const auto fields = splitFields(line, sep);
    if (!haveHeader) {
      if (fields.size() < 2)
        fail(source, ":", lineNo,
             ": header needs a wavelength column and at least one value column");
      double probe;
      if (parseDouble(fields[0], probe))
        fail(source, ":", lineNo,
             ": expected a header line 'wavelength_nm,<columns>', found numbers");
      for (std::size_t c = 1; c < fields.size(); ++c) {
        const std::string name(unquote(fields[c]));
        if (name.empty()) fail(source, ":", lineNo, ": column ", c + 1, " has an empty name");
        table.columns.push_back(name);
      }
      table.values.resize(table.columns.size());
      haveHeader = true;
      continue;
    }
    if (fields.size() != table.columns.size() + 1)
      fail(source, ":", lineNo, ": expected ", table.columns.size() + 1, " fields, found ",
           fields.size());
    double wl;
    if (!parseDouble(fields[0], wl))
      fail(source, ":", lineNo, ": wavelength '", fields[0], "' is not a number");
    if (!std::isfinite(wl) || wl <= 0)
      fail(source, ":", lineNo, ": wavelength ", fields[0], " must be positive and finite");
    if (!table.wavelengths.empty() && wl <= table.wavelengths.back())
      fail(source, ":", lineNo, ": wavelength ", wl, " nm does not increase (previous ",
           table.wavelengths.back(), " nm)");
    table.wavelengths.push_back(wl);
    for (std::size_t c = 0; c < table.columns.size(); ++c) {
      double v;
      if (!parseDouble(fields[c + 1], v))
        fail(source, ":", lineNo, ": value '", fields[c + 1], "' in column '", table.columns[c],
             "' is not a number");
      if (!std::isfinite(v))
        fail(source, ":", lineNo, ": value in column '", table.columns[c], "' is not finite");
      table.values[c].push_back(v);
    }
  }
  if (!haveHeader) fail(source, ": empty table (no header line)");
  if (table.rows() < 2)
    fail(source, ": a spectral table needs at least two rows, found ", table.rows());
  table.validate();
  return table;
}

SpectralTable parseCgatsTable(std::string_view text, const std::string& source) {
  const auto lines = splitLines(text);
  std::map<std::string, std::string, std::less<>> keywords;
  std::vector<std::string> fields;
  std::vector<std::vector<std::string_view>> sets;
  std::vector<std::size_t> setLines;
  enum class State { Header, Format, Data, Done } state = State::Header;
  std::size_t lineNo = 0, formatLine = 0;
  for (std::string_view raw : lines) {
    ++lineNo;
    const std::string_view line = trim(raw);
    if (line.empty() || line.front() == '#') continue;
    if (state == State::Header) {
      if (line == "BEGIN_DATA_FORMAT") {
        state = State::Format;
        formatLine = lineNo;
        continue;
      }
      if (line == "BEGIN_DATA") {
        if (fields.empty()) fail(source, ":", lineNo, ": BEGIN_DATA before BEGIN_DATA_FORMAT");
        state = State::Data;
        continue;
      }
      const auto tokens = splitTokens(line);
      if (tokens.size() >= 2) keywords[std::string(tokens[0])] = std::string(unquote(tokens[1]));
    } else if (state == State::Format) {
      if (line == "END_DATA_FORMAT") {
        state = State::Header;
        if (fields.empty()) fail(source, ":", lineNo, ": empty data format");
        continue;
      }
      for (auto t : splitTokens(line)) fields.emplace_back(t);
    } else if (state == State::Data) {
      if (line == "END_DATA") {
        state = State::Done;
        continue;
      }
      auto tokens = splitTokens(line);
      if (tokens.size() != fields.size())
        fail(source, ":", lineNo, ": expected ", fields.size(), " values, found ", tokens.size());
      sets.push_back(std::move(tokens));
      setLines.push_back(lineNo);
    }
  }
  if (formatLine == 0) fail(source, ": not a CGATS file (no BEGIN_DATA_FORMAT)");
  if (state == State::Data) fail(source, ": unterminated data section (no END_DATA)");
  if (sets.empty()) fail(source, ": no data sets");

  // Spectral fields are SPEC_<nm>; others (SAMPLE_ID, SAMPLE_NAME, ...) name the sets.
  std::vector<std::size_t> specFields;
  SpectralTable table;
  table.source = source;
  std::size_t nameField = fields.size();
  for (std::size_t f = 0; f < fields.size(); ++f) {
    if (fields[f].rfind("SPEC_", 0) == 0) {
      double wl;
      if (!parseDouble(std::string_view(fields[f]).substr(5), wl))
        fail(source, ":", formatLine, ": field '", fields[f], "' has no wavelength");
      specFields.push_back(f);
      table.wavelengths.push_back(wl);
    } else if ((fields[f] == "SAMPLE_NAME" || fields[f] == "SAMPLE_ID") &&
               nameField == fields.size()) {
      nameField = f;
    }
  }
  if (specFields.empty()) fail(source, ": no SPEC_<nm> fields in the data format");
  if (auto it = keywords.find("SPECTRAL_BANDS"); it != keywords.end()) {
    // Compared as a double: casting 1e300, NaN or -3 to size_t is undefined behaviour.
    double bands;
    if (parseDouble(it->second, bands) && !(bands == static_cast<double>(specFields.size())))
      fail(source, ": SPECTRAL_BANDS says ", it->second, " but the format has ", specFields.size(),
           " SPEC fields");
  }
  const bool isCmf = !lines.empty() && trim(lines.front()).rfind("CMF", 0) == 0;
  double norm = 1.0;
  if (auto it = keywords.find("SPECTRAL_NORM");
      it != keywords.end() && !parseDouble(it->second, norm))
    fail(source, ": SPECTRAL_NORM '", it->second, "' is not a number");
  if (!(norm > 0) || !std::isfinite(norm)) fail(source, ": SPECTRAL_NORM must be positive");
  for (std::size_t s = 0; s < sets.size(); ++s) {
    std::string name;
    if (isCmf && sets.size() == 3)
      name = std::string(1, "xyz"[s]) + "_bar";
    else if (nameField < fields.size())
      name = std::string(unquote(sets[s][nameField]));
    else
      name = sets.size() == 1 ? std::string("value") : std::to_string(s + 1);
    table.columns.push_back(name);
    std::vector<double> column;
    for (std::size_t f : specFields) {
      double v;
      if (!parseDouble(sets[s][f], v))
        fail(source, ":", setLines[s], ": value '", sets[s][f], "' for ", fields[f],
             " is not a number");
      if (!std::isfinite(v))
        fail(source, ":", setLines[s], ": value for ", fields[f], " is not finite");
      column.push_back(v / norm);
    }
    table.values.push_back(std::move(column));
  }
  table.validate();
  return table;
}

SpectralTable readSpectralFile(const std::filesystem::path& path) {
  const std::string text = readTextFile(path);
  std::string_view firstLine = text;
  firstLine = trim(firstLine.substr(0, firstLine.find('\n')));
  const bool cgats = text.find("BEGIN_DATA_FORMAT") != std::string::npos &&
                     firstLine.find(',') == std::string_view::npos;
  return cgats ? parseCgatsTable(text, path.string()) : parseCsvTable(text, path.string());
}

}  // namespace skin
